"""Runs ``tests/ros2/`` in a ROS 2 venv when this one has no rclpy.

ROS 1 (Debian's rospy) and ROS 2 (rclpy wheels) cannot share one environment: the
wheels' ``sensor_msgs`` and friends hide ROS 1's. ``.ci/run`` makes a second venv with
``turtlescout[ros2]`` and names its Python in ``TURTLESCOUT_ROS2_PYTHON``.
"""

import importlib.util
import os
import subprocess
from pathlib import Path

import pytest
from ros_fixtures import skip_or_fail

ROS2_TESTS = Path(__file__).parent / "ros2"


def test_ros2_suite_in_a_ros2_venv():
    if importlib.util.find_spec("rclpy") is not None:
        pytest.skip("rclpy is importable here: tests/ros2 is collected directly")
    python = os.environ.get("TURTLESCOUT_ROS2_PYTHON")
    if not python:
        skip_or_fail("no ROS 2 here: set TURTLESCOUT_ROS2_PYTHON to the python of a venv "
                     "with 'pip install -e .[ros2,test]'")
    # -n 0: this test is already one of the suite's workers
    done = subprocess.run([python, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-n", "0",
                           str(ROS2_TESTS)], capture_output=True, text=True, timeout=900,
                          cwd=ROS2_TESTS.parents[1])
    summary = done.stdout.strip().splitlines()[-1:]
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-2000:]
    assert "passed" in summary[0] and "skipped" not in summary[0], summary
