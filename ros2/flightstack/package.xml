<?xml version="1.0"?>
<!-- Generated from ipc-types by `launcher ros2-package`: do not edit. -->
<package format="3">
  <name>flightstack</name>
  <version>0.1.0</version>
  <description>The wire types of flightstack's topics: what its runs publish, its recordings and ROS 2 bags hold.</description>
  <maintainer email="flightstack@example.org">flightstack</maintainer>
  <license>Apache-2.0 OR MIT</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
