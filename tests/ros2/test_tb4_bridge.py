"""The TurtleBot 4's ROS 2 bridge for real: ``turtlescout ros sim --robot turtlebot4
--ros 2 -- python tb4_node.py``, a node of the 2026 template's shape
(``irobot_create_msgs``, ``TwistStamped``, ``SensorDataQoS``), in the sandbox; and its
``/tf`` (``tf2_msgs``), as that node receives it."""

import json
import math
import os
import sys
from pathlib import Path

import pytest
from ros_fixtures import drive_against_sim, skip_or_fail

from turtlescout.descriptions import TURTLEBOT4
from turtlescout.ros import create_msgs

TB4_NODE = Path(__file__).parent / "tb4_node.py"
ZONES = {"bump_left", "bump_front_left", "bump_front_center", "bump_front_right",
         "bump_right"}
pytestmark = pytest.mark.filterwarnings("ignore:module 'sre_:DeprecationWarning")


def turtlescout(*args):
    return [sys.executable, "-m", "turtlescout.cli", *map(str, args)]


def printed(stderr: str, prefix: str) -> list[dict]:
    """The node's ``PREFIX <json>`` lines (its prints reach ros sim's stderr)."""
    return [json.loads(line[len(prefix):]) for line in stderr.splitlines()
            if line.startswith(prefix)]


def test_a_template_tb4_node_drives_ros_sim_and_feels_a_bump(ros_env, brick_world, tmp_path,
                                                             outputs):
    import subprocess

    if not create_msgs.create_msgs_available():
        skip_or_fail(create_msgs.MISSING_HINT)
    out = tmp_path / "run"
    done = subprocess.run(
        turtlescout("ros", "sim", "--robot", "turtlebot4", "--ros", "2", "--world",
                    brick_world, "--time-limit", 60, "--rate", "max", "--out", out,
                    "--quiet", "--", sys.executable, TB4_NODE, "--ros-args",
                    "-p", "use_sim_time:=true", "-p", "speed:=0.25"),
        capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    m = outputs(out)
    assert m["status"] == "completed" and m["sim_time_s"] == pytest.approx(60, abs=0.2)
    assert m["path_length_m"] > 0.5 and m["controller"].startswith("ros2 node")
    # What the node got: the RPLIDAR's scan in rplidar_link, odometry of base_link ...
    (scan,) = printed(done.stderr, "SCAN ")
    assert scan["frame_id"] == "rplidar_link" and scan["beams"] == 640
    (odom,) = printed(done.stderr, "ODOM ")
    assert odom == {"frame_id": "odom", "child_frame_id": "base_link"}
    # ... and the brick wall ahead, below the lidar, as BUMP detections of the front zones.
    hazards = printed(done.stderr, "HAZARDS ")
    bumps = [d for h in hazards for d in h["detections"]]
    assert bumps, done.stderr[-3000:]
    assert all(h["frame_id"] == "base_link" for h in hazards)
    assert all(d["type"] == 1 for d in bumps)  # HazardDetection.BUMP
    assert {d["frame_id"] for d in bumps} <= ZONES
    assert "bump_front_center" in {d["frame_id"] for d in bumps}  # the wall is dead ahead
    assert m["invisible_bumps"] >= 1


def test_a_tb4_node_gets_tf_from_odom_to_the_lidar_as_odom_has_it(ros_env, brick_world,
                                                                  tmp_path):
    import subprocess

    for package in create_msgs.PACKAGES:
        if not package.available():
            skip_or_fail(package.missing_hint)
    done = subprocess.run(
        turtlescout("ros", "sim", "--robot", "turtlebot4", "--ros", "2", "--world",
                    brick_world, "--time-limit", 20, "--rate", "max", "--out",
                    tmp_path / "run", "--quiet", "--", sys.executable, TB4_NODE,
                    "--ros-args", "-p", "use_sim_time:=true", "-p", "speed:=0.25",
                    "-p", "print_tf:=true"),
        capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "/tf is off" not in done.stderr
    poses = {tuple(p["stamp"]): p for p in printed(done.stderr, "POSE ")}
    tfs = printed(done.stderr, "TF ")
    assert len(tfs) > 100, done.stderr[-3000:]  # 10 Hz, ~20 s (the first may be missed)
    base, lidar = TURTLEBOT4.base, TURTLEBOT4.scan
    half = lidar.offset_yaw / 2
    matched = corrected = 0
    for tree in tfs:  # the whole tree a message: the mapper's map -> odom once it maps
        if len(tree) == 3:
            map_to_odom = tree.pop(0)
            assert (map_to_odom["parent"], map_to_odom["child"]) == ("map", "odom")
            assert map_to_odom["stamp"] == tree[0]["stamp"]
            # slam_toolbox's correction of the odometry: small on a 20 s drive
            assert math.hypot(*map_to_odom["translation"][:2]) < 0.2
            corrected += 1
        odom_to_base, base_to_lidar = tree
        assert (odom_to_base["parent"], odom_to_base["child"]) == ("odom", "base_link")
        assert (base_to_lidar["parent"], base_to_lidar["child"]) == ("base_link",
                                                                     "rplidar_link")
        assert odom_to_base["stamp"] == base_to_lidar["stamp"]
        # The lidar's mounting: 0.04 m behind base_link, 0.193 m up, turned by pi/2.
        assert base_to_lidar["translation"] == pytest.approx(
            [lidar.offset_x, 0.0, lidar.height - base.base_link_z], abs=1e-12)
        assert base_to_lidar["rotation"] == pytest.approx(
            [0.0, 0.0, math.sin(half), math.cos(half)], abs=1e-12)
        # odom -> base_link is /odom's pose of the same stamp.
        pose = poses.get(tuple(odom_to_base["stamp"]))
        if pose is not None:
            matched += 1
            assert (pose["frame_id"], pose["child_frame_id"]) == ("odom", "base_link")
            assert odom_to_base["translation"][:2] == pytest.approx(pose["position"][:2],
                                                                    abs=1e-12)
            assert odom_to_base["translation"][2] == pytest.approx(base.base_link_z)
            assert odom_to_base["rotation"] == pytest.approx(pose["orientation"], abs=1e-12)
    assert matched >= 0.9 * len(tfs)
    assert corrected >= 0.9 * len(tfs)  # the 2026 mapper, graph, maps from the first scan
    assert max(p["position"][0] for p in poses.values()) > 0.5  # it drove: not all zeros


def test_without_tf2_msgs_ros_sim_runs_and_says_tf_is_off_in_one_line(ros_env, brick_world,
                                                                      tmp_path):
    import subprocess

    from turtlescout.ros.ros2 import NO_TF

    if not create_msgs.create_msgs_available():
        skip_or_fail(create_msgs.MISSING_HINT)
    shadow = tmp_path / "shadow" / "tf2_msgs"  # hides the built tf2_msgs, as if not built
    shadow.mkdir(parents=True)
    (shadow / "__init__.py").write_text("raise ImportError('no tf2_msgs here')\n")
    path = os.pathsep.join(p for p in (str(shadow.parent), os.environ.get("PYTHONPATH"))
                           if p)
    done = subprocess.run(
        turtlescout("ros", "sim", "--robot", "turtlebot4", "--ros", "2", "--world",
                    brick_world, "--time-limit", 5, "--rate", "max", "--out",
                    tmp_path / "run", "--quiet", "--", sys.executable, TB4_NODE,
                    "--ros-args", "-p", "use_sim_time:=true"),
        capture_output=True, text=True, timeout=300, env={**os.environ, "PYTHONPATH": path})
    assert done.returncode == 0, done.stderr[-3000:]
    assert [line for line in done.stderr.splitlines() if "/tf" in line] == [NO_TF]
    assert "turtlescout ros build-msgs" in NO_TF and "Traceback" not in done.stderr


def test_ros_sim_refuses_the_turtlebot_4_on_ros_1(brick_world):
    import subprocess

    done = subprocess.run(turtlescout("ros", "sim", "--robot", "turtlebot4", "--ros", "1",
                                      "--world", brick_world, "--quiet"),
                          capture_output=True, text=True, timeout=120)
    assert done.returncode != 0
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "ROS 2 only" in lines[0], done.stderr


def test_ros_drive_drives_a_tb4_ros_sim(ros_env):
    if not create_msgs.create_msgs_available():
        skip_or_fail(create_msgs.MISSING_HINT)
    m, drive_err = drive_against_sim("2", dict(os.environ), seconds=60, robot="turtlebot4")
    assert "/scan -> /cmd_vel" in drive_err  # TwistStamped, the only kind /cmd_vel takes
    assert m["sim_time_s"] == pytest.approx(60, abs=0.2)
    assert m["path_length_m"] > 0.5 and m["coverage"] > 0.2
