"""ROS-shaped messages: the only thing the robot stack ever sees.

Frozen dataclasses mirroring ``sensor_msgs/LaserScan``, ``kobuki_msgs/BumperEvent``,
``nav_msgs/Odometry``, ``nav_msgs/OccupancyGrid`` and ``geometry_msgs/Twist``, flattened
to the fields a planar robot uses. Angles are radians, lengths metres, times seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from functools import lru_cache

import numpy as np

from turtlescout.geometry import Pose2D


@dataclass(frozen=True)
class LaserScan:
    """A planar range scan; ``ranges[0]`` is the rightmost beam (``angle_min``).

    Invalid beams (too near or too far) are NaN, never inf.
    """

    stamp: float
    angle_min: float
    angle_max: float
    angle_increment: float
    range_min: float
    range_max: float
    ranges: np.ndarray
    frame_id: str = "camera_depth_frame"

    @property
    def angles(self) -> np.ndarray:
        """Bearing of every beam in the sensor frame (read-only, shared between scans)."""
        return _beam_angles(self.angle_min, self.angle_increment, len(self.ranges))


@lru_cache(maxsize=16)
def _beam_angles(angle_min: float, increment: float, n: int) -> np.ndarray:
    angles = angle_min + increment * np.arange(n)
    angles.flags.writeable = False
    return angles


class Bumper(IntEnum):
    """Kobuki bumper ids, as in ``kobuki_msgs/BumperEvent``."""

    LEFT = 0
    CENTER = 1
    RIGHT = 2


class BumperState(IntEnum):
    """Bumper states, as in ``kobuki_msgs/BumperEvent``."""

    RELEASED = 0
    PRESSED = 1


@dataclass(frozen=True)
class BumperEvent:
    """One bumper changed state."""

    stamp: float
    bumper: Bumper
    state: BumperState


@dataclass(frozen=True)
class BumperStates:
    """The current state of all three bumpers plus the events since the last step."""

    left: bool = False
    center: bool = False
    right: bool = False
    events: tuple[BumperEvent, ...] = ()

    @property
    def any(self) -> bool:
        return self.left or self.center or self.right


@dataclass(frozen=True)
class Odometry:
    """Pose of ``base_footprint`` in ``odom`` (starts at 0, 0, 0) and body-frame velocity.

    ``pose_covariance`` is ``nav_msgs/Odometry``'s ``pose.covariance``: the row-major
    6x6 covariance of ``(x, y, z, roll, pitch, yaw)`` (m², rad²), 36 floats, or
    ``None`` when the source does not know it (the default, as for hand-made
    messages). It is the uncertainty of the pose relative to the ``odom`` origin,
    accumulated by dead reckoning from independent per-step errors, so it only
    grows. In particular the yaw variance (element 35, :attr:`yaw_variance`) is a
    sum over the steps: for two messages ``a`` and ``b`` of one source,
    ``b.yaw_variance - a.yaw_variance`` is the variance of the yaw increment
    ``b.yaw - a.yaw``. The unmeasured ``z``, roll and pitch carry
    :data:`UNMEASURED_VARIANCE`, as the Kobuki driver does (which publishes constant
    variances; the simulator's grow as they would).
    """

    stamp: float
    x: float
    y: float
    yaw: float
    linear_x: float = 0.0
    angular_z: float = 0.0
    frame_id: str = "odom"
    child_frame_id: str = "base_footprint"
    pose_covariance: tuple[float, ...] | None = None

    UNMEASURED_VARIANCE = 1e6

    def __post_init__(self):
        if self.pose_covariance is not None and len(self.pose_covariance) != 36:
            raise ValueError(
                f"pose_covariance: 36 values expected, got {len(self.pose_covariance)}"
            )

    @property
    def yaw_variance(self) -> float | None:
        """The yaw variance (rad², accumulated since the start), or ``None`` if unknown."""
        return None if self.pose_covariance is None else self.pose_covariance[35]

    @staticmethod
    def planar_covariance(cov_xy_yaw) -> tuple[float, ...]:
        """The 36-value ``pose_covariance`` of a 3x3 ``(x, y, yaw)`` covariance."""
        (xx, xy, xt), (yx, yy, yt), (tx, ty, tt) = (
            (float(v) for v in row) for row in cov_xy_yaw)
        u = Odometry.UNMEASURED_VARIANCE
        return (xx, xy, 0.0, 0.0, 0.0, xt,
                yx, yy, 0.0, 0.0, 0.0, yt,
                0.0, 0.0, u, 0.0, 0.0, 0.0,
                0.0, 0.0, 0.0, u, 0.0, 0.0,
                0.0, 0.0, 0.0, 0.0, u, 0.0,
                tx, ty, 0.0, 0.0, 0.0, tt)


@dataclass(frozen=True)
class Twist:
    """A velocity command: forward speed (m/s) and turn rate (rad/s, left positive)."""

    linear_x: float = 0.0
    angular_z: float = 0.0


@dataclass(frozen=True)
class OccupancyGrid:
    """An occupancy map like ``nav_msgs/OccupancyGrid``.

    ``data[i, j]`` is -1 (unknown), 0 (free) or 100 (occupied); row ``i`` runs along
    y and column ``j`` along x. Cell ``[0, 0]`` has its corner at
    ``(origin_x, origin_y)`` in ``frame_id``.
    """

    stamp: float
    resolution: float
    origin_x: float
    origin_y: float
    data: np.ndarray
    frame_id: str = "odom"

    UNKNOWN = -1
    FREE = 0
    OCCUPIED = 100

    @property
    def known(self) -> np.ndarray:
        return self.data != self.UNKNOWN

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """Row and column of the cell containing point ``(x, y)`` of ``frame_id``."""
        return (
            int(math.floor((y - self.origin_y) / self.resolution)),
            int(math.floor((x - self.origin_x) / self.resolution)),
        )


@dataclass(frozen=True)
class Observation:
    """Everything a controller gets each control step (10 Hz). Never ground truth."""

    time: float
    scan: LaserScan | None
    bumpers: BumperStates
    odom: Odometry
    map: OccupancyGrid | None = None
    pose: Pose2D | None = None  # the robot's own best pose estimate in the map frame

    def best_pose(self) -> Pose2D:
        """The pose estimate if there is one, else the odometry pose."""
        if self.pose is not None:
            return self.pose
        return Pose2D(self.odom.x, self.odom.y, self.odom.yaw)
