<?xml version="1.0"?>
<package format="2">
  <name>kobuki_msgs</name>
  <version>0.7.0</version>
  <description>
    A minimal kobuki_msgs shipped with turtlescout for building TurtleBot 2 contest
    nodes (MIE 443's contest1.cpp) against the simulator where the real kobuki_msgs
    is not packaged. It holds only kobuki_msgs/BumperEvent, with the upstream
    definition word for word, so its md5sum (ffe360cd50f14f9251d9844083e72ac5) and
    wire format match the real Kobuki driver's. No other Kobuki message is included.
  </description>
  <maintainer email="turtlescout@example.invalid">turtlescout</maintainer>
  <license>BSD</license>
  <url type="website">http://wiki.ros.org/kobuki_msgs</url>

  <buildtool_depend>catkin</buildtool_depend>

  <build_depend>message_generation</build_depend>
  <build_depend>std_msgs</build_depend>

  <exec_depend>message_runtime</exec_depend>
  <exec_depend>std_msgs</exec_depend>
</package>
