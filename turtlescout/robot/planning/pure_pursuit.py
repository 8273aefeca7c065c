"""Pure pursuit path following for a differential drive."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from turtlescout.geometry import wrap_angle
from turtlescout.msgs import Twist


def pursue(
    path: np.ndarray,
    x: float,
    y: float,
    yaw: float,
    lookahead: float = 0.35,
    speed: float = 0.25,
    turn_rate: float = 0.9,
    rotate_above: float = 0.9,
    segment_clear: Callable[[float, float, float, float], bool] | None = None,
) -> tuple[Twist, int]:
    """Velocity to follow ``path`` (N, 2) from pose (x, y, yaw).

    Returns the command and the index of the path point nearest the robot. The robot
    turns in place while the lookahead point is more than ``rotate_above`` rad off its
    heading; otherwise it drives the circular arc through the lookahead point. With
    ``segment_clear``, the lookahead point is pulled back along the path until the
    straight line to it is clear, so the robot never cuts a corner into an obstacle.
    """
    d = np.hypot(path[:, 0] - x, path[:, 1] - y)
    nearest = int(np.argmin(d))
    ahead = np.flatnonzero(d[nearest:] >= lookahead)
    k = nearest + ahead[0] if len(ahead) else len(path) - 1
    if segment_clear is not None:
        while k > nearest + 1 and not segment_clear(x, y, path[k, 0], path[k, 1]):
            k -= 1
    target = path[k]
    alpha = wrap_angle(math.atan2(target[1] - y, target[0] - x) - yaw)
    if abs(alpha) > rotate_above:
        return Twist(0.0, math.copysign(turn_rate, alpha)), nearest
    dist = max(math.hypot(target[0] - x, target[1] - y), 1e-6)
    v = speed * max(0.3, math.cos(alpha))
    omega = float(np.clip(2.0 * v * math.sin(alpha) / dist, -turn_rate, turn_rate))
    return Twist(v, omega), nearest
