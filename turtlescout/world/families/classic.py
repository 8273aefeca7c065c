"""``classic``: the original contest arena, a 6 x 6 m room with 0.15 m walls.

6-14 tall obstacles (0.16 m thick walls, cylinders, blocks) and 0-2 low bricks at
random positions and yaws, apart from each other. The random draws are exactly those
of the generator before families existed, so a seed gives the same world as ever.
"""

from __future__ import annotations

import math

import numpy as np

from turtlescout.world.families.common import (
    TALL_KINDS,
    Draft,
    Family,
    centred,
    count,
    pick,
    room_walls,
    scatter,
)
from turtlescout.world.model import Obstacle
from turtlescout.world.shapes import min_signed_distance

HALF = 3.0  # interior is [-HALF, HALF]^2
N_STATIC = (6, 14)  # inclusive range of interior obstacles other than bricks
N_BRICKS = (0, 2)
INTERIOR = centred(HALF, HALF)


def boundary_walls() -> tuple[Obstacle, ...]:
    """The four 0.15 m walls around the interior, overlapping at the corners."""
    return room_walls(HALF, HALF)


def draw(rng: np.random.Generator) -> Draft | None:
    """Tall obstacles then bricks, inside the interior and apart; None if one won't fit."""
    n_static, n_bricks = count(rng, N_STATIC), count(rng, N_BRICKS)
    kinds = pick(rng, TALL_KINDS, n_static) + ["brick"] * n_bricks
    interior = scatter(rng, kinds, INTERIOR, fits=sampled_clear)
    if interior is None:
        return None
    return Draft(boundary_walls() + interior, INTERIOR)


def sampled_clear(ob: Obstacle, others: list[Obstacle]) -> bool:
    """Whether the sampled outline of ``ob`` stays outside every obstacle in ``others``.

    The classic overlap test (points every 2 cm around the footprint, plus its
    centre); kept as it was so that classic arenas do not change.
    """
    px, py = _outline(ob)
    return bool(np.all(min_signed_distance(others, px, py) > 0.0))


def _outline(ob: Obstacle, step: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    """Points every ``step`` metres around an obstacle's footprint, plus its centre."""
    if ob.shape == "cylinder":
        t = np.linspace(0.0, 2 * np.pi, max(8, int(2 * np.pi * ob.radius / step)), False)
        px, py = ob.radius * np.cos(t), ob.radius * np.sin(t)
    else:
        hx, hy = ob.size_x / 2, ob.size_y / 2
        nx, ny = max(2, int(ob.size_x / step) + 1), max(2, int(ob.size_y / step) + 1)
        ex, ey = np.linspace(-hx, hx, nx), np.linspace(-hy, hy, ny)
        lx = np.concatenate([ex, ex, np.full(ny, -hx), np.full(ny, hx)])
        ly = np.concatenate([np.full(nx, -hy), np.full(nx, hy), ey, ey])
        c, s = math.cos(ob.yaw), math.sin(ob.yaw)
        px, py = c * lx - s * ly, s * lx + c * ly
    return np.append(px, 0.0) + ob.x, np.append(py, 0.0) + ob.y


FAMILY = Family("classic", "the contest arena: a 6 x 6 m room, 6-14 obstacles, 0-2 low bricks",
                draw)
