"""What a ROS transport is: :class:`RosGraph`, the message kinds, and
:class:`RosUnavailable`. Each generation's transport (:mod:`.ros1`, :mod:`.ros2`)
implements it; :func:`turtlescout.ros.graph.connect` picks one.

A graph publishes and subscribes turtlescout's own messages
(:mod:`turtlescout.msgs`); each transport converts them to its generation's
message classes. ``kind`` names the message type of a topic:

=============  ==============================  ===================================
kind           turtlescout value               ROS 1 / ROS 2 type
=============  ==============================  ===================================
scan           LaserScan                       sensor_msgs/LaserScan
odom           Odometry                        nav_msgs/Odometry
bumper         BumperEvent                     kobuki_msgs/BumperEvent (ROS 1);
                                               std_msgs/UInt8MultiArray [bumper,
                                               state] (ROS 2, see README "Your ROS
                                               node")
twist          Twist                           geometry_msgs/Twist
twist_stamped  Twist                           geometry_msgs/TwistStamped (ROS 2
                                               only: the TurtleBot 4's /cmd_vel)
hazards        HazardVector                    irobot_create_msgs/HazardDetectionVector
                                               (ROS 2 only; ``turtlescout ros
                                               build-msgs``)
map            OccupancyGrid                   nav_msgs/OccupancyGrid
tf             list of topics.Transform        tf2_msgs/TFMessage (ROS 2: ``turtlescout
                                               ros build-msgs``; without it, not
                                               published, said in one line)
clock          float (sim seconds)             rosgraph_msgs/Clock
=============  ==============================  ===================================
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from turtlescout.errors import InputError
from turtlescout.msgs import HazardDetection

KINDS = ("scan", "odom", "bumper", "twist", "map", "tf", "clock", "twist_stamped", "hazards")
ROS2_ONLY_KINDS = ("twist_stamped", "hazards")


@dataclass(frozen=True)
class HazardVector:
    """One ``irobot_create_msgs/HazardDetectionVector``: the hazards detected at
    ``stamp`` (for the TurtleBot 4's bumper, a ``BUMP`` per pressed zone, each with the
    zone's frame id), in ``frame_id``."""

    stamp: float
    detections: tuple[HazardDetection, ...] = ()
    frame_id: str = "base_link"


class RosUnavailable(InputError):
    """ROS (or its master) is not there: one line saying what to install or start."""


class RosGraph(Protocol):
    """A node's connection to a ROS graph (one process, one node)."""

    def advertise(self, topic: str, kind: str, latch: bool = False,
                  best_effort: bool = False) -> Callable[[Any], None]:
        """A function that publishes a turtlescout value of ``kind`` on ``topic``
        (``best_effort``: with sensor-data QoS, on ROS 2)."""
        ...

    def subscribe(self, topic: str, kind: str, callback: Callable[[Any], None]) -> None:
        """Call ``callback(value)`` (a turtlescout value, in a transport thread) per message."""
        ...

    def peers(self, topic: str) -> int:
        """How many other nodes are connected to our publisher or subscriber of ``topic``."""
        ...

    def other_types(self, topic: str) -> tuple[str, ...]:
        """The message types other nodes publish on ``topic``, ours apart (ROS 2 matches
        publishers by type: a node sending another type never reaches us)."""
        ...

    def ok(self) -> bool:
        """False once the graph was shut down (or, ROS 1, the master went away)."""
        ...

    def close(self) -> None:
        """Leave the graph."""
        ...
