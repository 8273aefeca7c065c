"""ROS-shaped messages: the only thing the robot stack ever sees.

Frozen dataclasses mirroring ``sensor_msgs/LaserScan``, ``kobuki_msgs/BumperEvent``,
``nav_msgs/Odometry``, ``nav_msgs/OccupancyGrid`` and ``geometry_msgs/Twist``, flattened
to the fields a planar robot uses. Angles are radians, lengths metres, times seconds.
Every field, with its unit and frame: ``docs/controller-reference.md``.

Reading a ROS field name that is spelled differently here (``grid.header``,
``odom.pose``, ``twist.linear``, ...) raises an :class:`AttributeError` that names the
field to use. ``OccupancyGrid.info`` also gives ROS's layout of the map's metadata,
read-only.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from enum import IntEnum
from functools import lru_cache
from typing import TYPE_CHECKING, ClassVar, NoReturn, SupportsFloat

import numpy as np
import numpy.typing as npt

from turtlescout.geometry import Pose2D

REFERENCE = "docs/controller-reference.md"


class _RosNames:
    """Messages whose ROS field names are spelled differently here.

    ``_ros_names`` maps a ROS name to where turtlescout keeps it; reading that name
    raises an :class:`AttributeError` saying so. It is a class attribute, not a field,
    so equality, pickling and :mod:`dataclasses` see no difference.
    """

    _ros_names: ClassVar[dict[str, str]] = {}

    if not TYPE_CHECKING:  # for a type checker, a misspelt field stays an error

        def __getattr__(self, name: str) -> NoReturn:
            # Only names that normal lookup did not find reach here. Never read the
            # instance: pickle and copy ask for hooks before its fields are set.
            hint = type(self)._ros_names.get(name)
            message = f"'{type(self).__name__}' object has no attribute '{name}'"
            if hint is not None:
                message += f": {hint} (see {REFERENCE})"
            raise AttributeError(message, name=name, obj=self)


@dataclass(frozen=True)
class LaserScan(_RosNames):
    """A planar range scan; ``ranges[0]`` is the beam at ``angle_min`` (the Kinect's
    rightmost, the TurtleBot 4 lidar's backward one).

    Invalid beams (too near or too far) are NaN, never inf. (On ROS they say what the
    robot's driver says: ``ScanSpec.no_return``, +inf for the TurtleBot 4's lidar.)
    """

    stamp: float
    angle_min: float
    angle_max: float
    angle_increment: float
    range_min: float
    range_max: float
    ranges: npt.NDArray[np.float64]
    frame_id: str = "camera_depth_frame"

    _ros_names: ClassVar[dict[str, str]] = {
        "header": "ROS's scan.header.stamp and scan.header.frame_id are scan.stamp and "
                  "scan.frame_id here",
        "intensities": "the depth scan has no intensities; scan.ranges holds the ranges",
        "time_increment": "the depth scan has no time_increment: all its beams are taken "
                          "at scan.stamp",
        "scan_time": "the depth scan has no scan_time: a scan comes every 0.1 s, taken at "
                     "scan.stamp",
    }

    @property
    def angles(self) -> npt.NDArray[np.float64]:
        """Bearing of every beam in the sensor frame (read-only, shared between scans)."""
        return _beam_angles(self.angle_min, self.angle_increment, len(self.ranges))


@lru_cache(maxsize=16)
def _beam_angles(angle_min: float, increment: float, n: int) -> npt.NDArray[np.float64]:
    angles = angle_min + increment * np.arange(n, dtype=np.float64)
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
class BumperEvent(_RosNames):
    """One bumper changed state.

    As in ``kobuki_msgs/BumperEvent``, the constants are on the message too:
    ``BumperEvent.LEFT`` is :attr:`Bumper.LEFT`, ``BumperEvent.PRESSED`` is
    :attr:`BumperState.PRESSED`.
    """

    stamp: float
    bumper: Bumper
    state: BumperState

    LEFT: ClassVar[Bumper] = Bumper.LEFT
    CENTER: ClassVar[Bumper] = Bumper.CENTER
    RIGHT: ClassVar[Bumper] = Bumper.RIGHT
    RELEASED: ClassVar[BumperState] = BumperState.RELEASED
    PRESSED: ClassVar[BumperState] = BumperState.PRESSED

    _ros_names: ClassVar[dict[str, str]] = {
        "header": "kobuki_msgs' BumperEvent has no header; event.stamp is its time here",
    }


class HazardType(IntEnum):
    """Hazard types, as in ``irobot_create_msgs/HazardDetection``."""

    BACKUP_LIMIT = 0
    BUMP = 1
    CLIFF = 2
    STALL = 3
    WHEEL_DROP = 4
    OBJECT_PROXIMITY = 5


@dataclass(frozen=True)
class HazardDetection(_RosNames):
    """One detected hazard, as in ``irobot_create_msgs/HazardDetection``: its ``type``
    and the ``frame_id`` of the sensor that detected it (for a bump, the bumper zone:
    ``bump_left``, ``bump_front_left``, ``bump_front_center``, ``bump_front_right``,
    ``bump_right``). The constants are on the message too: ``HazardDetection.BUMP``."""

    stamp: float
    type: HazardType
    frame_id: str

    BACKUP_LIMIT: ClassVar[HazardType] = HazardType.BACKUP_LIMIT
    BUMP: ClassVar[HazardType] = HazardType.BUMP
    CLIFF: ClassVar[HazardType] = HazardType.CLIFF
    STALL: ClassVar[HazardType] = HazardType.STALL
    WHEEL_DROP: ClassVar[HazardType] = HazardType.WHEEL_DROP
    OBJECT_PROXIMITY: ClassVar[HazardType] = HazardType.OBJECT_PROXIMITY

    _ros_names: ClassVar[dict[str, str]] = {
        "header": "a detection's time is hazard.stamp and its frame hazard.frame_id",
    }


_ONE_BUMPER = ("obs.bumpers holds all three bumpers: .left, .center and .right (True "
               "while pressed), and .events, the BumperEvents (each with .bumper and "
               ".state) since the last step")


@dataclass(frozen=True)
class BumperStates(_RosNames):
    """The current state of all three bumpers plus the events since the last step.

    Every robot reports its bumpers as these three (the Kobuki's own; the Create 3's
    five zones count as left, centre and right). A robot whose bumpers report hazards
    (the TurtleBot 4's Create 3) also gives ``hazards``: its ``BUMP`` detections now,
    one per pressed zone, as ``/hazard_detection``'s ``HazardDetectionVector`` holds
    them (empty for the TurtleBot 2).
    """

    left: bool = False
    center: bool = False
    right: bool = False
    events: tuple[BumperEvent, ...] = ()
    hazards: tuple[HazardDetection, ...] = ()

    _ros_names: ClassVar[dict[str, str]] = {"bumper": _ONE_BUMPER, "state": _ONE_BUMPER}

    @property
    def any(self) -> bool:
        """Whether any bumper is pressed now."""
        return self.left or self.center or self.right


@dataclass(frozen=True)
class Odometry(_RosNames):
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

    _ros_names: ClassVar[dict[str, str]] = {
        "header": "ROS's odom.header.stamp and odom.header.frame_id are odom.stamp and "
                  "odom.frame_id here",
        "pose": "ROS's odom.pose.pose.position.x and .y are odom.x and odom.y here, its "
                "orientation's yaw is odom.yaw, and odom.pose.covariance is "
                "odom.pose_covariance",
        "twist": "ROS's odom.twist.twist.linear.x and odom.twist.twist.angular.z are "
                 "odom.linear_x and odom.angular_z here",
    }

    def __post_init__(self) -> None:
        if self.pose_covariance is not None and len(self.pose_covariance) != 36:
            raise ValueError(
                f"pose_covariance: 36 values expected, got {len(self.pose_covariance)}"
            )

    @property
    def yaw_variance(self) -> float | None:
        """The yaw variance (rad², accumulated since the start), or ``None`` if unknown."""
        return None if self.pose_covariance is None else self.pose_covariance[35]

    @staticmethod
    def planar_covariance(
        cov_xy_yaw: Iterable[Iterable[SupportsFloat]],
    ) -> tuple[float, ...]:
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
class Twist(_RosNames):
    """A velocity command: forward speed (m/s) and turn rate (rad/s, left positive)."""

    linear_x: float = 0.0
    angular_z: float = 0.0

    _ros_names: ClassVar[dict[str, str]] = {
        "linear": "ROS's twist.linear.x is twist.linear_x here: a command is "
                  "Twist(linear_x=..., angular_z=...)",
        "angular": "ROS's twist.angular.z is twist.angular_z here: a command is "
                   "Twist(linear_x=..., angular_z=...)",
    }


@dataclass(frozen=True)
class Point:
    """A point (m), as ``geometry_msgs/Point``: part of :attr:`OccupancyGrid.info`."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0


@dataclass(frozen=True)
class Quaternion:
    """An orientation, as ``geometry_msgs/Quaternion``: part of :attr:`OccupancyGrid.info`."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    w: float = 1.0


@dataclass(frozen=True)
class Pose:
    """A pose, as ``geometry_msgs/Pose``: part of :attr:`OccupancyGrid.info`."""

    position: Point
    orientation: Quaternion


@dataclass(frozen=True)
class MapMetaData:
    """A map's metadata in ROS's layout, as ``nav_msgs/MapMetaData``: a read-only view
    of an :class:`OccupancyGrid`'s own fields, for code written against ROS."""

    resolution: float
    width: int
    height: int
    origin: Pose


@dataclass(frozen=True)
class OccupancyGrid(_RosNames):
    """An occupancy map like ``nav_msgs/OccupancyGrid``.

    ``data[i, j]`` is -1 (unknown), 0 (free) or 100 (occupied); row ``i`` runs along
    y and column ``j`` along x. Cell ``[0, 0]`` has its corner at
    ``(origin_x, origin_y)`` in ``frame_id``.
    """

    stamp: float
    resolution: float
    origin_x: float
    origin_y: float
    data: npt.NDArray[np.int8]
    frame_id: str = "odom"

    UNKNOWN = -1
    FREE = 0
    OCCUPIED = 100

    _ros_names: ClassVar[dict[str, str]] = {
        "header": "ROS's grid.header.stamp and grid.header.frame_id are grid.stamp and "
                  "grid.frame_id here",
        "width": "the width is grid.data.shape[1] (or ROS's grid.info.width)",
        "height": "the height is grid.data.shape[0] (or ROS's grid.info.height)",
    }

    @property
    def known(self) -> npt.NDArray[np.bool_]:
        """The cells that are not unknown, as a boolean array shaped like ``data``."""
        return np.asarray(self.data != self.UNKNOWN)

    @property
    def info(self) -> MapMetaData:
        """ROS's ``info``: resolution, width (columns), height (rows) and the origin's
        pose, read from this grid's own fields (the orientation is always the identity)."""
        height, width = self.data.shape
        origin = Pose(Point(float(self.origin_x), float(self.origin_y), 0.0), Quaternion())
        return MapMetaData(float(self.resolution), int(width), int(height), origin)

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """Row and column of the cell containing point ``(x, y)`` of ``frame_id``."""
        return (
            int(math.floor((y - self.origin_y) / self.resolution)),
            int(math.floor((x - self.origin_x) / self.resolution)),
        )


@dataclass(frozen=True)
class Observation(_RosNames):
    """Everything a controller gets each control step (10 Hz). Never ground truth."""

    time: float
    scan: LaserScan | None
    bumpers: BumperStates
    odom: Odometry
    map: OccupancyGrid | None = None
    pose: Pose2D | None = None  # the robot's own best pose estimate in the map frame

    _ros_names: ClassVar[dict[str, str]] = {
        "header": "the time of an observation is obs.time",
        "stamp": "the time of an observation is obs.time",
        "odometry": "the odometry is obs.odom",
        "bumper": "the bumpers are obs.bumpers",
        "laser": "the scan is obs.scan",
        "grid": "the map is obs.map",
    }

    def best_pose(self) -> Pose2D:
        """The pose estimate if there is one, else the odometry pose."""
        if self.pose is not None:
            return self.pose
        return Pose2D(self.odom.x, self.odom.y, self.odom.yaw)
