"""The TurtleBot 2 base as the robot stack models it: where a pressed bumper touched.

The Kobuki reports which of its three bumpers is pressed, not where the contact is.
The stack places a press on the bearing of the middle of that bumper's sector
(:data:`BUMPER_BEARING`: 60° left, straight ahead, 60° right), a little beyond the
body edge; how far beyond is the caller's choice (:func:`bump_point`).
"""

from __future__ import annotations

import math

import numpy as np

from turtlescout import turtlebot2 as tb
from turtlescout.msgs import Bumper, BumperStates

# Bearing of the middle of each bumper's sector in the base frame (rad, left positive).
BUMPER_BEARING = {
    Bumper.LEFT: 0.5 * (tb.BUMPER_SECTOR_EDGE + tb.BUMPER_SECTOR_LIMIT),
    Bumper.CENTER: 0.0,
    Bumper.RIGHT: -0.5 * (tb.BUMPER_SECTOR_EDGE + tb.BUMPER_SECTOR_LIMIT),
}


def pressed_bumpers(bumpers: BumperStates) -> list[Bumper]:
    """The pressed bumpers, in the order left, centre, right."""
    return [b for b, on in ((Bumper.LEFT, bumpers.left), (Bumper.CENTER, bumpers.center),
                            (Bumper.RIGHT, bumpers.right)) if on]


def bump_point(x, y, heading, radius):
    """Where a bumper press is placed: ``radius`` from the base centre along ``heading``.

    Parameters
    ----------
    x, y : float
        The base centre (map frame, m).
    heading : float or numpy.ndarray
        Map-frame direction of the contact (rad): the base's yaw plus the bumper's
        :data:`BUMPER_BEARING`.
    radius : float or numpy.ndarray
        Distance from the base centre (m), ``tb.BASE_RADIUS`` plus how far beyond the
        body edge the caller puts the contact; arrays broadcast with ``heading``.

    Returns
    -------
    (px, py)
        Floats, or arrays when ``heading`` or ``radius`` is one.
    """
    if isinstance(heading, np.ndarray) or isinstance(radius, np.ndarray):
        return x + radius * np.cos(heading), y + radius * np.sin(heading)
    return x + radius * math.cos(heading), y + radius * math.sin(heading)
