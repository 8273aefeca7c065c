"""Bumper semantics: which bumper a contact presses."""

from __future__ import annotations

from turtlescout.descriptions import BumperSpec
from turtlescout.geometry import wrap_angle
from turtlescout.msgs import Bumper


def bumper_for_bearing(bearing: float, spec: BumperSpec) -> Bumper | None:
    """The bumper pressed by a contact at ``bearing`` (rad, robot frame, left positive).

    LEFT for (edge, limit], CENTER for [-edge, edge], RIGHT for [-limit, -edge)
    (the Kobuki's: 30° and 90°); contacts behind the robot press nothing.
    """
    b = wrap_angle(bearing)
    edge, limit = spec.sector_edge, spec.sector_limit
    if -edge <= b <= edge:
        return Bumper.CENTER
    if edge < b <= limit:
        return Bumper.LEFT
    if -limit <= b < -edge:
        return Bumper.RIGHT
    return None
