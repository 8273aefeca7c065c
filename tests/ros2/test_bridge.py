"""The ROS 2 bridge for real: ``turtlescout ros sim --ros 2`` and an rclpy node, or
``ros drive --ros 2``, in two processes."""

import os
import subprocess
import sys
from pathlib import Path

import pytest
from ros_fixtures import drive_against_sim

RCLPY_NODE = Path(__file__).parents[1] / "ros_nodes" / "rclpy_node.py"
pytestmark = pytest.mark.filterwarnings("ignore:module 'sre_:DeprecationWarning")


def turtlescout(*args):
    return [sys.executable, "-m", "turtlescout.cli", *map(str, args)]


def test_rclpy_node_drives_the_sim_and_feels_the_bumper(ros_env, brick_world, tmp_path,
                                                        outputs):
    out = tmp_path / "run"
    done = subprocess.run(
        turtlescout("ros", "sim", "--ros", "2", "--world", brick_world, "--time-limit", 60,
                    "--rate", "max", "--out", out, "--quiet", "--", sys.executable,
                    RCLPY_NODE, "--ros-args", "-p", "use_sim_time:=true",
                    "-p", "duration:=70.0", "-p", "speed:=0.3"),
        capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr
    assert "BUMPER 1 1" in done.stderr  # the bumper reached the node (its prints: stderr)
    m = outputs(out)
    assert m["status"] == "completed" and m["sim_time_s"] == pytest.approx(60, abs=0.2)
    assert m["path_length_m"] > 1.0 and m["invisible_bumps"] >= 1
    assert m["max_speed_mps"] > 0.26  # as the node wrote it: no governor unless asked
    assert m["controller"].startswith("ros2 node")


def test_ros_drive_explores_against_ros_sim(ros_env):
    m, _ = drive_against_sim("2", dict(os.environ))
    assert m["sim_time_s"] == pytest.approx(120, abs=0.2)
    assert m["coverage"] > 0.5  # it explored: the start sees ~10% of the arena
