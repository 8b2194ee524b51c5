<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS transports for a phyre-ros graph spread over hosts (`phyre-ros launch` and `serve`
     with `network: subnet`, set together with ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET).

     As configs/fastdds.xml, with UDP on every interface instead of loopback only: processes on one
     host still pass whole batches through the large shared-memory segment, and reach other hosts
     of the subnet (or those named in ROS_STATIC_PEERS) over UDP. Anyone on that network with the
     graph's ROS_DOMAIN_ID can then see its topics and call its services (docs/node_graph.md). -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>shm_batches</transport_id>
      <type>SHM</type>
      <segment_size>134217728</segment_size>
      <maxMessageSize>67108864</maxMessageSize>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>udp_all</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="phyre_ros_subnet" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>shm_batches</transport_id>
        <transport_id>udp_all</transport_id>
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
