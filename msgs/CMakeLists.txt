cmake_minimum_required(VERSION 3.21)
project(phyre_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(sensor_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Frames.msg"
  "msg/ObjectStates.msg"
  "msg/RolloutRecord.msg"
  "srv/Simulate.srv"
  "srv/Rollout.srv"
  "srv/Score.srv"
  "srv/Load.srv"
  "action/Evaluate.action"
  DEPENDENCIES std_msgs sensor_msgs action_msgs)

ament_export_dependencies(rosidl_default_runtime)

# The ROS wheels carry include paths of the machine that built them; see the cmake file.
include(cmake/fix_ros_wheel_imported_includes.cmake)
fix_ros_wheel_imported_includes()

ament_package()
