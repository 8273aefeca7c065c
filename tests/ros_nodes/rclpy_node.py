"""A contest-style rclpy node (used by the ROS 2 tests): the rospy node's twin.

Drives forward at ``speed``, turns left when the front is near and backs off after
a bump; prints ``BUMPER <id> <state>`` per bumper event (``std_msgs/UInt8MultiArray``
``[bumper, state]`` on ``/events/bumper``). Stops after ``duration`` seconds of its
clock: run it with ``--ros-args -p use_sim_time:=true`` to follow ``/clock``.
"""

import contextlib
import math
import sys

import rclpy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import LaserScan
from std_msgs.msg import UInt8MultiArray

PRESSED = 1


class ContestNode(Node):
    """Subscribes scan, odom and bumper; publishes ``/cmd_vel`` at 10 Hz."""

    def __init__(self):
        super().__init__("contest_node")
        self.duration = self.declare_parameter("duration", 60.0).value
        self.speed = self.declare_parameter("speed", 0.2).value
        self.front = math.inf
        self.backing_until = -1.0
        self.start = None
        self.create_subscription(LaserScan, "/scan", self.on_scan, qos_profile_sensor_data)
        self.create_subscription(Odometry, "/odom", lambda msg: None, 10)
        self.create_subscription(UInt8MultiArray, "/events/bumper", self.on_bumper, 10)
        self.pub = self.create_publisher(Twist, "/cmd_vel", 10)
        self.create_timer(0.1, self.tick)

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def on_scan(self, msg):
        mid = len(msg.ranges) // 2
        window = [r for r in msg.ranges[mid - 100:mid + 100] if math.isfinite(r)]
        self.front = min(window) if window else math.inf

    def on_bumper(self, msg):
        bumper, state = msg.data
        print(f"BUMPER {bumper} {state}", flush=True)
        if state == PRESSED:
            self.backing_until = self.now() + 1.0

    def tick(self):
        now = self.now()
        if now <= 0:
            return  # no /clock yet
        if self.start is None:
            self.start = now
        cmd = Twist()
        if now - self.start > self.duration:
            self.pub.publish(cmd)
            print("DONE", flush=True)
            raise SystemExit(0)
        if now < self.backing_until:
            cmd.linear.x = -0.1
        elif self.front < 0.7:
            cmd.angular.z = 0.5
        else:
            cmd.linear.x = self.speed
        self.pub.publish(cmd)


def main():
    rclpy.init()
    node = ContestNode()
    with contextlib.suppress(SystemExit):  # tick() ends the node after its duration
        rclpy.spin(node)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
