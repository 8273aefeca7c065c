"""Kobuki bumper semantics: which bumper a contact presses."""

from __future__ import annotations

from turtlescout import turtlebot2 as tb
from turtlescout.geometry import wrap_angle
from turtlescout.msgs import Bumper


def bumper_for_bearing(bearing: float) -> Bumper | None:
    """The bumper pressed by a contact at ``bearing`` (rad, robot frame, left positive).

    LEFT for (30°, 90°], CENTER for [-30°, 30°], RIGHT for [-90°, -30°);
    contacts behind the robot press nothing.
    """
    b = wrap_angle(bearing)
    if -tb.BUMPER_SECTOR_EDGE <= b <= tb.BUMPER_SECTOR_EDGE:
        return Bumper.CENTER
    if tb.BUMPER_SECTOR_EDGE < b <= tb.BUMPER_SECTOR_LIMIT:
        return Bumper.LEFT
    if -tb.BUMPER_SECTOR_LIMIT <= b < -tb.BUMPER_SECTOR_EDGE:
        return Bumper.RIGHT
    return None
