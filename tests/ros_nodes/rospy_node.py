"""A contest-style rospy node, as a team would write one (used by the ROS 1 tests).

Drives forward at ``~speed``, turns left when the front is near and backs off after
a bump; prints ``BUMPER <id> <state>`` per bumper event and ``SCAN <n>`` every 50
scans. Stops after ``~duration`` seconds of ROS time (sim time under use_sim_time);
with ``~crash_after`` it exits with code 3 after that many seconds instead.
"""

import math
import sys

import rospy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from sensor_msgs.msg import LaserScan

from turtlescout.ros.kobuki import bumper_event_class

BumperEvent = bumper_event_class()


class ContestNode:
    """Subscribes scan, odom and bumper; publishes teleop commands at 10 Hz."""

    def __init__(self):
        self.front = math.inf
        self.scans = 0
        self.backing_until = -1.0
        self.odom = None
        rospy.Subscriber("scan", LaserScan, self.on_scan)
        rospy.Subscriber("odom", Odometry, self.on_odom)
        rospy.Subscriber("mobile_base/events/bumper", BumperEvent, self.on_bumper)
        self.pub = rospy.Publisher("cmd_vel_mux/input/teleop", Twist, queue_size=1)

    def on_scan(self, msg):
        mid = len(msg.ranges) // 2
        window = [r for r in msg.ranges[mid - 100:mid + 100] if math.isfinite(r)]
        self.front = min(window) if window else math.inf
        self.scans += 1
        if self.scans % 50 == 0:
            print(f"SCAN {self.scans}", flush=True)

    def on_odom(self, msg):
        self.odom = msg

    def on_bumper(self, msg):
        print(f"BUMPER {msg.bumper} {msg.state}", flush=True)
        if msg.state == BumperEvent.PRESSED:
            self.backing_until = rospy.get_time() + 1.0

    def run(self, duration, speed, crash_after):
        rate = rospy.Rate(10)
        while not rospy.is_shutdown() and rospy.get_time() <= 0:
            rospy.sleep(0.01)  # wait for the first /clock
        start = rospy.get_time()
        while not rospy.is_shutdown() and rospy.get_time() - start < duration:
            if rospy.get_time() - start > crash_after:
                sys.exit(3)
            cmd = Twist()
            if rospy.get_time() < self.backing_until:
                cmd.linear.x = -0.1
            elif self.front < 0.7:
                cmd.angular.z = 0.5
            else:
                cmd.linear.x = speed
            self.pub.publish(cmd)
            rate.sleep()
        self.pub.publish(Twist())
        print(f"DONE {self.scans}", flush=True)


def main():
    rospy.init_node("contest_node")
    node = ContestNode()
    node.run(float(rospy.get_param("~duration", 60.0)), float(rospy.get_param("~speed", 0.2)),
             float(rospy.get_param("~crash_after", float("inf"))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
