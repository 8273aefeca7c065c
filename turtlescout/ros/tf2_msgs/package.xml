<?xml version="1.0"?>
<package format="3">
  <name>tf2_msgs</name>
  <version>0.1.0</version>
  <description>
    A subset of ROS geometry2's tf2_msgs shipped with turtlescout, for ROS 2 Jazzy's PyPI
    wheels, where the real package is not packaged: `turtlescout ros build-msgs` generates
    it with rosidl. It holds only tf2_msgs/msg/TFMessage (the type of /tf and /tf_static),
    with the upstream definition word for word, so its type hash and wire format match
    those of Jazzy's tf2_msgs. No other tf2_msgs interface is included.
  </description>
  <maintainer email="turtlescout@example.invalid">turtlescout</maintainer>
  <license file="LICENSE">BSD-3-Clause</license>
  <url type="repository">https://github.com/ros2/geometry2</url>
  <author>Eitan Marder-Eppstein (the message definition)</author>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>geometry_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
