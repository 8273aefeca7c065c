"""A TurtleBot 4 contest node in the 2026 template's shape (used by test_create_msgs.py
and test_tb4_bridge.py).

Subscribes ``/scan`` (``sensor_msgs/LaserScan``) and ``/hazard_detection``
(``irobot_create_msgs/msg/HazardDetectionVector``) with sensor-data QoS, as the robot
publishes them, and ``/odom`` (``nav_msgs/Odometry``); publishes
``geometry_msgs/msg/TwistStamped`` on ``/cmd_vel`` at 10 Hz: forward at ``speed``,
backing off for ``backup`` seconds after a ``BUMP``; stops (a zero command, then exits)
``stop_at`` seconds (480) after its first tick. Prints ``HAZARDS <json>`` per hazard
message that holds a detection (and the first, empty or not), every field of it,
``SCAN <json>`` and ``ODOM <json>`` for the first of each, and exits 0 on Ctrl-C.

With ``print_tf:=true`` it also subscribes ``/tf`` (``tf2_msgs/msg/TFMessage``, with
tf2_ros's listener QoS: reliable, volatile, depth 100) and prints ``TF <json>`` per
message and ``POSE <json>`` per ``/odom`` message, stamped, for a test to match them.
"""

import contextlib
import json
import sys

import rclpy
from geometry_msgs.msg import TwistStamped
from irobot_create_msgs.msg import HazardDetection, HazardDetectionVector
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import LaserScan


def stamp(header):
    return [header.stamp.sec, header.stamp.nanosec]


class Tb4Node(Node):
    """Forward until bumped, then back off."""

    def __init__(self):
        super().__init__("tb4_contest_node")
        self.speed = self.declare_parameter("speed", 0.2).value
        self.backup = self.declare_parameter("backup", 1.0).value
        self.stop_at = self.declare_parameter("stop_at", 480.0).value
        self.backing_until = None
        self.started = None
        self.hazards_seen = 0
        self.scans_seen = self.odoms_seen = 0
        self.create_subscription(LaserScan, "/scan", self.on_scan, qos_profile_sensor_data)
        self.create_subscription(Odometry, "/odom", self.on_odom, 10)
        self.create_subscription(HazardDetectionVector, "/hazard_detection", self.on_hazards,
                                 qos_profile_sensor_data)
        self.print_tf = self.declare_parameter("print_tf", False).value
        if self.print_tf:  # (not the template's: tf2_msgs, from turtlescout ros build-msgs)
            from tf2_msgs.msg import TFMessage

            self.create_subscription(TFMessage, "/tf", self.on_tf, QoSProfile(depth=100))
        self.pub = self.create_publisher(TwistStamped, "/cmd_vel", 10)
        self.create_timer(0.1, self.tick)

    def now(self):
        return self.get_clock().now()

    def on_scan(self, msg):
        self.scans_seen += 1
        if self.scans_seen == 1:
            print("SCAN " + json.dumps({"frame_id": msg.header.frame_id,
                                        "beams": len(msg.ranges),
                                        "angle_min": msg.angle_min}), flush=True)

    def on_odom(self, msg):
        self.odoms_seen += 1
        if self.odoms_seen == 1:
            print("ODOM " + json.dumps({"frame_id": msg.header.frame_id,
                                        "child_frame_id": msg.child_frame_id}), flush=True)
        if self.print_tf:
            p = msg.pose.pose
            print("POSE " + json.dumps({
                "stamp": stamp(msg.header), "frame_id": msg.header.frame_id,
                "child_frame_id": msg.child_frame_id,
                "position": [p.position.x, p.position.y, p.position.z],
                "orientation": [p.orientation.x, p.orientation.y, p.orientation.z,
                                p.orientation.w]}), flush=True)

    def on_tf(self, msg):
        print("TF " + json.dumps([{
            "stamp": stamp(t.header), "parent": t.header.frame_id, "child": t.child_frame_id,
            "translation": [t.transform.translation.x, t.transform.translation.y,
                            t.transform.translation.z],
            "rotation": [t.transform.rotation.x, t.transform.rotation.y,
                         t.transform.rotation.z, t.transform.rotation.w]}
            for t in msg.transforms]), flush=True)

    def on_hazards(self, msg):
        self.hazards_seen += 1
        if not msg.detections and self.hazards_seen > 1:
            return  # the robot sends the vector steadily, empty when nothing is hit
        print("HAZARDS " + json.dumps({
            "frame_id": msg.header.frame_id, "stamp": stamp(msg.header),
            "detections": [{"frame_id": d.header.frame_id, "stamp": stamp(d.header),
                            "type": d.type} for d in msg.detections]}), flush=True)
        if any(d.type == HazardDetection.BUMP for d in msg.detections):
            self.backing_until = self.now().nanoseconds + int(self.backup * 1e9)

    def tick(self):
        now = self.now().nanoseconds
        self.started = now if self.started is None else self.started
        if now - self.started >= self.stop_at * 1e9:  # the contest's end: stand and exit
            self.pub.publish(TwistStamped())
            print("TIME UP", flush=True)
            raise SystemExit(0)
        cmd = TwistStamped()
        cmd.header.stamp = self.now().to_msg()
        cmd.header.frame_id = "base_link"
        backing = self.backing_until is not None and self.now().nanoseconds < self.backing_until
        cmd.twist.linear.x = -0.1 if backing else self.speed
        self.pub.publish(cmd)


def main():
    rclpy.init()
    node = Tb4Node()
    with contextlib.suppress(KeyboardInterrupt, ExternalShutdownException,
                             SystemExit):  # Ctrl-C, or its time is up
        rclpy.spin(node)
    node.destroy_node()
    rclpy.try_shutdown()
    print("STOPPED", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
