"""Joining a ROS graph: :func:`connect` picks the transport of a generation (see
:mod:`turtlescout.ros.transport` for what a transport is)."""

from __future__ import annotations

from turtlescout.errors import InputError
from turtlescout.ros.transport import KINDS, RosGraph, RosUnavailable

__all__ = ["KINDS", "RosGraph", "RosUnavailable", "connect"]


def connect(generation: str, node_name: str, use_sim_time: bool = False) -> RosGraph:
    """Join the ROS ``generation`` (``"1"`` or ``"2"``) graph as ``node_name``.

    Raises
    ------
    RosUnavailable
        That ROS is not installed for this Python, or (ROS 1) no master runs.
    """
    if generation == "1":
        from turtlescout.ros.ros1 import Ros1Graph

        return Ros1Graph(node_name, use_sim_time)
    if generation == "2":
        from turtlescout.ros.ros2 import Ros2Graph

        return Ros2Graph(node_name, use_sim_time)
    raise InputError(f"--ros: expected 1 or 2, got {generation!r}")
