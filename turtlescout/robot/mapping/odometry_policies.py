"""How the GMapping filter uses the odometry: when a scan is due, when the motion is
drawn, and whether the odometry's heading variance is a prior.

* :class:`UpdateSchedule`: a scan is processed once the robot has driven
  ``linear_update`` or turned ``angular_update`` since the last one (path length and
  accumulated turning, as GMapping), or ``temporal_update`` s have passed.
* :class:`MotionTiming`, chosen once from ``GMappingParams.motion_per_update``:
  :class:`EveryReading` (GMapping: every particle's pose is drawn from the motion
  model at every scan) or :class:`EveryUpdate` (once per processed scan, for the
  whole increment since the last one).
* :class:`HeadingPrior`, chosen once from ``GMappingParams.odometry_yaw_prior``:
  :class:`NoHeadingPrior` (GMapping) or :class:`OdometryYawPrior`: when the odometry
  messages carry a covariance, the variance of the increment's yaw centres and
  weighs the scan matcher's heading prior (see ``docs/gmapping.md``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol

import numpy as np

from turtlescout.geometry import wrap_angle
from turtlescout.msgs import Odometry
from turtlescout.robot.mapping.motion_model import relative

Pose = tuple[float, float, float]
# Draws every particle's pose from the odometry since the poses' reference; the yaw
# variance (rad², or None) caps the heading noise.
Move = Callable[[Odometry, float | None], None]


class UpdateSchedule:
    """When the next scan is processed: after enough driving, turning or time.

    Parameters
    ----------
    linear_update, angular_update : float
        Path length (m) and accumulated turning (rad) since the last processed scan.
    temporal_update : float
        Time (s) since the last processed scan; negative: never.
    """

    def __init__(self, linear_update: float, angular_update: float, temporal_update: float):
        self.linear_update, self.angular_update = linear_update, angular_update
        self.temporal_update = temporal_update
        self._prev: Pose | None = None  # the previous odometry message's pose
        self._travel = self._turn = 0.0  # since the last processed scan
        self._last_stamp = -math.inf

    def accumulate(self, odom: Odometry) -> None:
        """Add the motion since the previous odometry message."""
        cur = (odom.x, odom.y, odom.yaw)
        if self._prev is not None:
            d = relative(self._prev, cur)
            self._travel += math.hypot(d[0], d[1])
            self._turn += abs(d[2])
        self._prev = cur

    def due(self, stamp: float) -> bool:
        """Whether a scan stamped ``stamp`` is to be processed."""
        return (
            self._travel >= self.linear_update
            or self._turn >= self.angular_update
            or (self.temporal_update >= 0 and stamp - self._last_stamp >= self.temporal_update)
        )

    def processed(self, stamp: float) -> None:
        """A scan stamped ``stamp`` was processed: start counting again."""
        self._travel = self._turn = 0.0
        self._last_stamp = stamp


class MotionTiming(Protocol):
    """When the particles' motion is drawn from the odometry."""

    def at_reading(self, move: Move, odom: Odometry) -> None:
        """At every scan (once the filter has started)."""
        ...

    def at_update(self, move: Move, odom: Odometry, yaw_variance: float | None) -> None:
        """At a processed scan, before matching; ``yaw_variance`` is the heading
        prior's (rad²), if known."""
        ...


class EveryReading:
    """GMapping: the motion noise is drawn at every scan, without a heading cap."""

    def at_reading(self, move: Move, odom: Odometry) -> None:
        """Draw the motion since the last scan."""
        move(odom, None)

    def at_update(self, move: Move, odom: Odometry, yaw_variance: float | None) -> None:
        """Nothing more: the poses are at this scan already."""


class EveryUpdate:
    """Once per processed scan, for the whole increment (the ``motion-per-update`` option)."""

    def at_reading(self, move: Move, odom: Odometry) -> None:
        """Nothing: the increment waits for the next processed scan."""

    def at_update(self, move: Move, odom: Odometry, yaw_variance: float | None) -> None:
        """Draw the increment since the last processed scan, its heading noise capped
        by the prior's variance."""
        move(odom, yaw_variance)


class HeadingPrior(Protocol):
    """The odometry's heading prior for the scan matcher.

    Attributes
    ----------
    ref_variance : float or None
        The odometry's yaw variance (rad²) at the last processed scan, if known.
    """

    ref_variance: float | None

    def increment_variance(self, odom: Odometry) -> float | None:
        """The variance (rad²) of the yaw increment since the last processed scan;
        ``None`` when unknown (or the prior is off)."""
        ...

    def headings(self, odom: Pose) -> np.ndarray | None:
        """``(n,)``: every particle's heading at the last processed scan plus the
        odometry's turn since then, ``odom`` the odometry's pose now (None: no prior)."""
        ...

    def remember(self, odom: Odometry, poses: np.ndarray) -> None:
        """A scan was processed with the particles now at ``poses`` ``(n, 3)``."""
        ...


class NoHeadingPrior:
    """GMapping: no heading prior (the variance is never known)."""

    ref_variance: float | None = None

    def increment_variance(self, odom: Odometry) -> float | None:
        """None."""
        return None

    def headings(self, odom: Pose) -> None:
        """None."""
        return None

    def remember(self, odom: Odometry, poses: np.ndarray) -> None:
        """Nothing to remember."""


class OdometryYawPrior:
    """The odometry's heading prior (the ``odometry-yaw-prior`` option).

    Parameters
    ----------
    variance_min, variance_max : float
        Clamp of the increment's yaw variance (rad²).
    """

    def __init__(self, variance_min: float, variance_max: float):
        self.variance_min, self.variance_max = variance_min, variance_max
        self.ref_variance: float | None = None
        self._ref_odom: Pose = (0.0, 0.0, 0.0)  # the odometry at the last processed scan
        self._ref_yaws: np.ndarray | None = None  # the particles' headings then

    def increment_variance(self, odom: Odometry) -> float | None:
        """The difference of the two messages' yaw variances, clamped to
        ``variance_min``-``variance_max``; None when either is unknown, or for a
        reset odometry (a negative difference)."""
        var = odom.yaw_variance
        if var is None or self.ref_variance is None:
            return None
        inc = var - self.ref_variance
        if not math.isfinite(inc) or inc < 0.0:  # a reset odometry: no use
            return None
        return min(max(inc, self.variance_min), self.variance_max)

    def headings(self, odom: Pose) -> np.ndarray:
        """The particles' headings at the last processed scan, turned as the odometry."""
        turn = relative(self._ref_odom, odom)[2]
        return wrap_angle(self._ref_yaws + turn)

    def remember(self, odom: Odometry, poses: np.ndarray) -> None:
        """The odometry's pose and yaw variance, and the particles' headings."""
        self._ref_odom = (odom.x, odom.y, odom.yaw)
        self._ref_yaws = poses[:, 2].copy()
        self.ref_variance = odom.yaw_variance
