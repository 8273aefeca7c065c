"""ROS 1 (rospy) transport: :class:`Ros1Graph`.

rospy comes with Debian's ``python3-rospy`` and is importable only from Debian's own
``/usr/bin/python3`` (or a venv made from it with ``--system-site-packages``).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from turtlescout.errors import InputError
from turtlescout.msgs import Bumper, BumperEvent, BumperState, LaserScan, Odometry, Twist
from turtlescout.ros.convert import (
    fill_odometry,
    fill_transform,
    odometry_from_ros,
    scan_from_ros,
)
from turtlescout.ros.topics import TB4_ROS1, Transform
from turtlescout.ros.transport import ROS2_ONLY_KINDS, RosUnavailable

INSTALL_HINT = (
    "ROS 1 (rospy) not found for this Python: apt-get install python3-rospy "
    "python3-sensor-msgs python3-nav-msgs python3-geometry-msgs python3-tf2-msgs "
    "python3-rosgraph-msgs ros-core-dev, then use a venv made with "
    "'/usr/bin/python3 -m venv --system-site-packages' (README: Your ROS node)"
)

MASTER_WAIT_S = 5.0  # how long to wait for a ROS master to come up


def import_ros1():
    """rospy, rosgraph and the message modules; :class:`RosUnavailable` (saying what to
    install) where they are missing."""
    try:
        import geometry_msgs.msg as geometry_msgs
        import nav_msgs.msg as nav_msgs
        import rosgraph
        import rosgraph_msgs.msg as rosgraph_msgs
        import rospy
        import sensor_msgs.msg as sensor_msgs
        import std_msgs.msg as std_msgs
        import tf2_msgs.msg as tf2_msgs
    except ImportError as exc:
        raise RosUnavailable(f"{INSTALL_HINT} ({exc})") from None
    return rospy, rosgraph, {
        "sensor": sensor_msgs, "nav": nav_msgs, "geometry": geometry_msgs,
        "std": std_msgs, "tf2": tf2_msgs, "rosgraph": rosgraph_msgs,
    }

_FromRos = Callable[[Any], Any]  # a ROS message to its turtlescout value


class Ros1Graph:
    """One rospy node (rospy allows one per process). Signals stay turtlescout's."""

    def __init__(self, node_name: str, use_sim_time: bool = False):
        rospy, rosgraph, self._m = import_ros1()
        self._rospy = rospy
        deadline = time.monotonic() + MASTER_WAIT_S  # a master started just now ('roscore &')
        while not rosgraph.is_master_online() and time.monotonic() < deadline:
            time.sleep(0.2)
        if not rosgraph.is_master_online():
            uri = os.environ.get("ROS_MASTER_URI", "http://localhost:11311")
            raise RosUnavailable(f"no ROS master at {uri}: start one with 'roscore' "
                                 "(or set ROS_MASTER_URI)")
        if use_sim_time:
            rospy.set_param("/use_sim_time", True)
        rospy.init_node(node_name, anonymous=False, disable_signals=True)
        from turtlescout.ros.kobuki import bumper_event_class

        self._bumper_class = bumper_event_class()
        self._pubs: dict[str, Any] = {}
        self._subs: list[Any] = []
        self._kinds: dict[str, tuple[Any, Callable[[Any], Any], _FromRos | None]] = {
            "scan": (self._m["sensor"].LaserScan, self._to_scan, self._from_scan),
            "odom": (self._m["nav"].Odometry, self._to_odom, self._from_odom),
            "bumper": (self._bumper_class, self._to_bumper, self._from_bumper),
            "twist": (self._m["geometry"].Twist, self._to_twist, self._from_twist),
            "map": (self._m["nav"].OccupancyGrid, self._to_map, None),
            "tf": (self._m["tf2"].TFMessage, self._to_tf, None),
            "clock": (self._m["rosgraph"].Clock, self._to_clock, None),
        }

    # RosGraph

    def advertise(self, topic: str, kind: str, latch: bool = False,
                  best_effort: bool = False) -> Callable[[Any], None]:
        """A function publishing a turtlescout value of ``kind`` on ``topic``
        (``best_effort`` means nothing to ROS 1's TCP)."""
        msg_class, to_ros, _ = self._kind(kind)
        pub = self._rospy.Publisher(topic, msg_class, queue_size=100, latch=latch)
        self._pubs[topic] = pub

        def publish(value) -> None:
            pub.publish(to_ros(value))

        return publish

    def subscribe(self, topic: str, kind: str, callback: Callable[[Any], None]) -> None:
        """Call ``callback`` with each message on ``topic`` as a turtlescout value."""
        msg_class, _, from_ros = self._kind(kind)
        if from_ros is None:
            raise ValueError(f"the bridge publishes {kind} messages, never reads them")
        self._subs.append(self._rospy.Subscriber(
            topic, msg_class, lambda msg: callback(from_ros(msg)), queue_size=100,
            tcp_nodelay=True))

    def _kind(self, kind: str) -> tuple[Any, Callable[[Any], Any], _FromRos | None]:
        if kind in ROS2_ONLY_KINDS:
            raise InputError(f"ROS kind {kind!r}: ROS 2 only ({TB4_ROS1})")
        return self._kinds[kind]

    def peers(self, topic: str) -> int:
        """Connections of our publisher or subscribers of ``topic``."""
        if topic in self._pubs:
            return self._pubs[topic].get_num_connections()
        return sum(s.get_num_connections() for s in self._subs if s.name == topic)

    def other_types(self, topic: str) -> tuple[str, ...]:
        """Nothing: ROS 1's master gives a topic one type, and a node whose type differs
        hears of the mismatch itself (rospy and roscpp log it)."""
        return ()

    def ok(self) -> bool:
        """False once shut down."""
        return not self._rospy.is_shutdown()

    def close(self) -> None:
        """Unregister everything and shut the node down."""
        for handle in [*self._pubs.values(), *self._subs]:
            handle.unregister()
        self._pubs.clear()
        self._subs.clear()
        self._rospy.signal_shutdown("turtlescout: done")

    # conversions

    def _time(self, t: float):
        return self._rospy.Time.from_sec(max(0.0, t))

    def _header(self, stamp: float, frame: str):
        return self._m["std"].Header(stamp=self._time(stamp), frame_id=frame)

    def _to_scan(self, scan: LaserScan):
        return self._m["sensor"].LaserScan(
            header=self._header(scan.stamp, scan.frame_id), angle_min=scan.angle_min,
            angle_max=scan.angle_max, angle_increment=scan.angle_increment,
            time_increment=0.0, scan_time=0.0, range_min=scan.range_min,
            range_max=scan.range_max, ranges=np.asarray(scan.ranges, np.float32).tolist(),
            intensities=[])

    def _from_scan(self, msg) -> LaserScan:
        return scan_from_ros(msg, msg.header.stamp.to_sec())

    def _to_odom(self, odom: Odometry):
        m = fill_odometry(self._m["nav"].Odometry(), odom)
        m.header = self._header(odom.stamp, odom.frame_id)
        if odom.pose_covariance is not None:
            m.pose.covariance = list(odom.pose_covariance)
        return m

    def _from_odom(self, msg) -> Odometry:
        return odometry_from_ros(msg, msg.header.stamp.to_sec())

    def _to_bumper(self, event: BumperEvent):
        return self._bumper_class(bumper=int(event.bumper), state=int(event.state))

    def _from_bumper(self, msg) -> BumperEvent:
        return BumperEvent(self._rospy.get_rostime().to_sec(), Bumper(msg.bumper),
                           BumperState(msg.state))

    def _to_twist(self, cmd: Twist):
        m = self._m["geometry"].Twist()
        m.linear.x, m.angular.z = cmd.linear_x, cmd.angular_z
        return m

    @staticmethod
    def _from_twist(msg) -> Twist:
        return Twist(float(msg.linear.x), float(msg.angular.z))

    def _to_map(self, grid):
        m = self._m["nav"].OccupancyGrid()
        m.header = self._header(grid.stamp, grid.frame_id)
        m.info.map_load_time = m.header.stamp
        m.info.resolution = grid.resolution
        m.info.height, m.info.width = grid.data.shape
        m.info.origin.position.x, m.info.origin.position.y = grid.origin_x, grid.origin_y
        m.info.origin.orientation.w = 1.0
        m.data = np.asarray(grid.data, np.int8).ravel().tolist()
        return m

    def _to_tf(self, transforms: list[Transform]):
        stamped = self._m["geometry"].TransformStamped
        return self._m["tf2"].TFMessage(transforms=[
            fill_transform(stamped(header=self._header(t.stamp, t.parent)), t)
            for t in transforms])

    def _to_clock(self, t: float):
        return self._m["rosgraph"].Clock(clock=self._time(t))
