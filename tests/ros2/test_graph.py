"""Ros2Graph across two processes: every kind goes out, comes back, and converts losslessly.

The test process publishes each kind on ``/ts_ping/<kind>``; a child process (another
``sys.executable``) converts what it receives to turtlescout values and publishes them
again on ``/ts_pong/<kind>``, so every value crosses the ROS 2 graph both ways and
through both conversions of both processes. Runs in a ROS 2 venv (see
``tests/test_ros2.py``).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time

import numpy as np
import pytest
from ros_fixtures import skip_or_fail, wait_for

from turtlescout.descriptions import TURTLEBOT2, TURTLEBOT4
from turtlescout.msgs import (
    Bumper,
    BumperEvent,
    BumperState,
    LaserScan,
    OccupancyGrid,
    Odometry,
    Twist,
)
from turtlescout.ros import ros2
from turtlescout.ros.create_msgs import TF2_MSGS
from turtlescout.ros.graph import RosUnavailable
from turtlescout.ros.topics import BASE_LINK, Transform, robot_transforms

# lark-parser 0.12 (a dependency of the rosidl wheels) imports the deprecated sre_parse.
pytestmark = pytest.mark.filterwarnings("ignore:module 'sre_:DeprecationWarning")

ECHOED = ("scan", "odom", "bumper", "twist", "map", "clock", "tf")
SIM_TIME = 42.5

CHILD = r"""
import json, os, sys
from turtlescout.ros import ros2
graph = ros2.Ros2Graph("ts_echo", False)
for kind in json.loads(sys.argv[1]):
    pub = graph.advertise("/ts_pong/" + kind, kind, latch=kind == "map")
    graph.subscribe("/ts_ping/" + kind, kind, lambda value, pub=pub: pub(value))
print("ready", flush=True)
sys.stdin.readline()
graph.close()
print("closed", flush=True)
"""


def require_ros2() -> None:
    try:
        ros2.import_rclpy()
    except RosUnavailable as exc:
        skip_or_fail(f"ROS 2 is unavailable: {exc}")


# the values sent, and how a value that came back is compared with one sent

SCAN = LaserScan(12.25, -0.5, 0.5, 0.25, 0.45, 10.0,
                 np.array([1.0, np.nan, 2.5, 9.75, np.nan]), "camera_depth_frame")
ODOMS = (
    Odometry(3.000000125, 1.25, -2.5, 2.9, 0.3, -0.7, "odom", "base_footprint",
             Odometry.planar_covariance(np.diag([0.01, 0.02, 0.003]))),
    Odometry(4.5, -0.125, 7.0, -3.1, 0.0, 1.1),
)
BUMPS = (BumperEvent(0.0, Bumper.RIGHT, BumperState.PRESSED),
         BumperEvent(0.0, Bumper.LEFT, BumperState.RELEASED))
TWISTS = (Twist(0.2, -1.5), Twist(-0.05, 0.0))
MAP = OccupancyGrid(5.5, 0.05, -1.0, -2.0,
                    np.array([[-1, 0, 100, 0], [0, 0, -1, 100], [100, -1, 0, 0]], np.int8),
                    "map")
CLOCKS = (7.25, 1_000_000.000_5)
TFS = (robot_transforms(1.0, 0.5, 0.25, 0.1, TURTLEBOT2),  # three frames
       robot_transforms(2.5, -1.0, 3.0, -3.0, TURTLEBOT4, BASE_LINK))  # two


def same_scan(a: LaserScan, b: LaserScan) -> bool:
    return (a.stamp == pytest.approx(b.stamp, abs=1e-9) and a.frame_id == b.frame_id
            and (a.angle_min, a.angle_max, a.angle_increment)
            == (b.angle_min, b.angle_max, b.angle_increment)
            and a.range_min == pytest.approx(b.range_min, rel=1e-6)
            and a.range_max == pytest.approx(b.range_max, rel=1e-6)
            and np.array_equal(a.ranges, b.ranges, equal_nan=True))


def same_odom(a: Odometry, b: Odometry) -> bool:
    return (a.stamp == pytest.approx(b.stamp, abs=1e-9) and (a.x, a.y) == (b.x, b.y)
            and abs(math.remainder(a.yaw - b.yaw, math.tau)) < 1e-12
            and (a.linear_x, a.angular_z) == (b.linear_x, b.angular_z)
            and (a.frame_id, a.child_frame_id) == (b.frame_id, b.child_frame_id)
            and a.pose_covariance == b.pose_covariance)


def same_tf(a: list[Transform], b: list[Transform]) -> bool:
    return len(a) == len(b) and all(
        (s.parent, s.child, s.x, s.y, s.z) == (t.parent, t.child, t.x, t.y, t.z)
        and s.stamp == pytest.approx(t.stamp, abs=1e-9)
        and abs(math.remainder(s.yaw - t.yaw, math.tau)) < 1e-12 for s, t in zip(a, b, strict=True))


def same_map(a: OccupancyGrid, b: OccupancyGrid) -> bool:
    return (a.stamp == b.stamp and a.resolution == pytest.approx(b.resolution, rel=1e-6)
            and (a.origin_x, a.origin_y, a.frame_id) == (b.origin_x, b.origin_y, b.frame_id)
            and a.data.shape == b.data.shape and np.array_equal(a.data, b.data))


SENT = {
    "scan": ((SCAN,), same_scan),
    "odom": (ODOMS, same_odom),
    # The message has no stamp: a received event is stamped on arrival, by the node's
    # clock, here the simulated one.
    "bumper": (BUMPS, lambda a, b: (a.bumper, a.state, a.stamp)
               == (b.bumper, b.state, SIM_TIME)),
    "twist": (TWISTS, lambda a, b: a == b),
    "map": ((MAP,), same_map),
    "clock": (CLOCKS, lambda a, b: a == pytest.approx(b, abs=1e-9)),
    "tf": (TFS, same_tf),
}


# tests


def test_missing_rclpy_is_one_line_with_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "rclpy", None)  # as if not installed
    with pytest.raises(RosUnavailable) as info:
        ros2.Ros2Graph("ts_missing", False)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(ros2.INSTALL_HINT)
    assert "pip install 'turtlescout[ros2]'" in message


def test_a_foreign_rmw_is_refused_not_fatal(monkeypatch):
    # rcl itself would exit(102) the whole process on a mismatched RMW_IMPLEMENTATION.
    monkeypatch.setenv("RMW_IMPLEMENTATION", "rmw_cyclonedds_cpp")
    with pytest.raises(RosUnavailable, match="RMW_IMPLEMENTATION=rmw_cyclonedds_cpp"):
        ros2.Ros2Graph("ts_rmw", False)


def test_every_kind_round_trips_between_two_processes(ros_env):
    require_ros2()
    graph = ros2.Ros2Graph("ts_test", True)
    child = None
    try:
        assert graph.node.get_parameter("use_sim_time").value is True
        got: dict[str, list] = {kind: [] for kind in ECHOED}
        pub = {}
        for kind in ECHOED:
            graph.subscribe(f"/ts_pong/{kind}", kind, got[kind].append)
            pub[kind] = graph.advertise(f"/ts_ping/{kind}", kind, latch=kind == "map")
        # Latched: published once, before the other process even exists.
        pub["map"](MAP)

        # Our own /clock drives our node's clock (use_sim_time).
        clock = graph.advertise("/clock", "clock")

        def sim_now() -> float:
            clock(SIM_TIME)
            return graph.node.get_clock().now().nanoseconds * 1e-9

        wait_for(lambda: sim_now() == SIM_TIME, 10, "the node's clock to follow /clock")

        child = subprocess.Popen(
            [sys.executable, "-c", CHILD, json.dumps(ECHOED)], env=os.environ,
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            text=True)
        wait_for(lambda: all(graph.peers(f"/ts_ping/{k}") and graph.peers(f"/ts_pong/{k}")
                             for k in ECHOED) or child.poll() is not None,
                 20, "the child's publishers and subscriptions")
        assert child.poll() is None, child.communicate()
        assert child.stdout.readline().strip() == "ready"

        def missing() -> list[str]:
            out = []
            for kind, (values, same) in SENT.items():
                for value in values:
                    if not any(same(back, value) for back in list(got[kind])):
                        out.append(f"{kind} {value!r}")
            return out

        deadline = time.monotonic() + 15
        while missing() and time.monotonic() < deadline:
            for kind, (values, _) in SENT.items():
                if kind != "map":  # the map went once, latched
                    for value in values:
                        pub[kind](value)
            time.sleep(0.1)
        last = {kind: (len(values), values[-1:]) for kind, values in got.items()}
        assert not missing(), f"not echoed back: {missing()}; got (count, last): {last}"
        assert all(np.isnan(back.ranges[[1, 4]]).all() for back in got["scan"])

        out, err = child.communicate("quit\n", timeout=10)
        assert child.returncode == 0, err
        assert "closed" in out and "Traceback" not in err, err
        wait_for(lambda: graph.peers("/ts_ping/scan") == 0, 10,
                 "the child to leave the graph")
    finally:
        if child is not None and child.poll() is None:
            child.kill()
            child.communicate()
        graph.close()
    assert not graph.ok()
    assert graph.peers("/ts_ping/scan") == 0
    graph.close()  # twice is fine


def test_tf_has_tf2_ros_qos(ros_env):
    require_ros2()
    if not TF2_MSGS.available():
        skip_or_fail(TF2_MSGS.missing_hint)
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    graph = ros2.Ros2Graph("ts_tf_qos", False)
    try:
        graph.advertise("/tf", "tf")
        graph.advertise("/tf_static", "tf", latch=True)
        for topic, depth, durability in (("/tf", 100, DurabilityPolicy.VOLATILE),
                                         ("/tf_static", 1, DurabilityPolicy.TRANSIENT_LOCAL)):
            [info] = graph.node.get_publishers_info_by_topic(topic)
            assert info.topic_type == "tf2_msgs/msg/TFMessage"
            assert info.qos_profile.reliability == ReliabilityPolicy.RELIABLE
            assert info.qos_profile.durability == durability
            assert graph._pubs[topic].qos_profile.depth == depth  # (discovery has no depth)
    finally:
        graph.close()


def test_without_tf2_msgs_tf_is_off_in_one_warning(ros_env, monkeypatch, caplog):
    require_ros2()
    monkeypatch.setitem(sys.modules, "tf2_msgs", None)  # as if never built
    monkeypatch.setitem(sys.modules, "tf2_msgs.msg", None)
    graph = ros2.Ros2Graph("ts_no_tf", False)
    try:
        with caplog.at_level("WARNING", logger=ros2.__name__):
            publish = graph.advertise("/tf", "tf")
            publish(robot_transforms(1.0, 0.5, 0.25, 0.1, TURTLEBOT2))  # dropped
            graph.advertise("/tf_static", "tf", latch=True)
            graph.subscribe("/tf", "tf", print)
        assert graph.peers("/tf") == 0
        assert graph.node.get_publishers_info_by_topic("/tf") == []
    finally:
        graph.close()
    [record] = caplog.records
    assert record.getMessage() == ros2.NO_TF
    assert "\n" not in ros2.NO_TF and ros2.NO_TF.startswith("/tf is off: ")
    assert "turtlescout ros build-msgs" in ros2.NO_TF


def test_a_process_that_never_closes_exits_cleanly(ros_env):
    require_ros2()
    code = ("from turtlescout.ros import ros2\n"
            "g = ros2.Ros2Graph('ts_leaver', True)\n"
            "g.advertise('/ts_leave', 'twist')(__import__('turtlescout.msgs').msgs.Twist())\n"
            "g.subscribe('/ts_leave', 'twist', print)\n")
    start = time.monotonic()
    done = subprocess.run([sys.executable, "-c", code], env=os.environ,
                          capture_output=True, text=True, timeout=20)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr, done.stderr
    assert time.monotonic() - start < 10
