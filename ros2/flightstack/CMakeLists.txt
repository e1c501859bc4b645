# Generated from ipc-types by `launcher ros2-package`: do not edit.
cmake_minimum_required(VERSION 3.8)
project(flightstack)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Actuators.msg"
  "msg/Battery.msg"
  "msg/Check.msg"
  "msg/Decision.msg"
  "msg/Esc.msg"
  "msg/EstimatedState.msg"
  "msg/Event.msg"
  "msg/Header.msg"
  "msg/Health.msg"
  "msg/Hops.msg"
  "msg/Imu.msg"
  "msg/LoadCell.msg"
  "msg/MavlinkFrame.msg"
  "msg/Mocap.msg"
  "msg/Param.msg"
  "msg/Plan.msg"
  "msg/Range.msg"
  "msg/Reference.msg"
  "msg/Request.msg"
  "msg/RunControl.msg"
  "msg/Setpoint.msg"
  "msg/Target.msg"
  "msg/Truth.msg"
  "msg/Wrench.msg"
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
