<?xml version="1.0"?>
<package format="2">
  <name>contest_node</name>
  <version>0.1.0</version>
  <description>
    turtlescout's test stand-in for an MIE 443 contest1.cpp: a TurtleBot 2 node that
    drives forward, turns away from what the laser sees close ahead, backs up off a
    bumper press, and reports the bumper events and scans it receives on stdout.
  </description>
  <maintainer email="turtlescout@example.invalid">turtlescout</maintainer>
  <license>MIT</license>

  <buildtool_depend>catkin</buildtool_depend>

  <depend>roscpp</depend>
  <depend>geometry_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>kobuki_msgs</depend>
</package>
