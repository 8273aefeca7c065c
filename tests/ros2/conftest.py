"""ROS 2 tests: collected only where rclpy imports (a venv with ``turtlescout[ros2]``);
elsewhere ``tests/test_ros2.py`` runs them in such a venv."""

import os

import pytest


@pytest.fixture
def ros_env(monkeypatch, tmp_path):
    """A domain of this test process's own, discovery kept on this machine, logs in tmp."""
    monkeypatch.setenv("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.delenv("ROS_LOCALHOST_ONLY", raising=False)
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path / "ros_log"))
    return tmp_path
