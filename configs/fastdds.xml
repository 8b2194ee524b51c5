<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS transports for the phyre-ros graph on one host (`phyre-ros launch` uses this file
     unless FASTRTPS_DEFAULT_PROFILES_FILE names another).

     A batch of Dec[Joint] latents is ~10 MB. Through the default transports (a 0.5 MB shared-memory
     segment, then UDP fragments) two such messages in flight at once collapse to a third of the
     rate (bench/rank_speed.py); a shared-memory segment that holds whole batches keeps them whole.
     UDP stays for discovery and for anything the segment cannot take, on the loopback interface
     only, so the graph stays on this host as ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST intends. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>shm_batches</transport_id>
      <type>SHM</type>
      <segment_size>134217728</segment_size>
      <maxMessageSize>67108864</maxMessageSize>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="phyre_ros_local" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>shm_batches</transport_id>
        <transport_id>udp_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
  <!-- A service answers a client only once it has matched the client's reply reader, and
       rmw_fastrtps waits for that match only as long as the reply writer's max_blocking_time
       (Fast DDS: 100 ms). On a busy machine a new client's first request could come sooner, and
       its answer was dropped: one first call lost in 3 of 8 runs of bench/service_load.py
       (16 clients, 400 calls), none in 5 runs with 5 s. -->
  <data_writer profile_name="phyre_ros_writers" is_default_profile="true">
    <qos>
      <reliability>
        <max_blocking_time>
          <sec>5</sec>
        </max_blocking_time>
      </reliability>
    </qos>
  </data_writer>
</profiles>
