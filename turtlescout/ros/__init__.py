"""The ROS bridge: the simulator as a ROS robot, and a turtlescout controller as a ROS node.

``sim_node`` plays a contest whose controller is a ROS node in another process (a
team's ``contest1.cpp``); ``drive_node`` runs the robot stack on a ROS robot's
topics. ``ros1`` (rospy) and ``ros2`` (rclpy) are the two transports, both behind
:class:`~turtlescout.ros.graph.RosGraph`, sharing ``convert``; ``topics`` holds the
names and frames, ``kobuki`` the shipped ``kobuki_msgs`` package. Like the robot
stack, the bridge sees only messages.
"""
