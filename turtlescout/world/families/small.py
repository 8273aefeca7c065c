"""``small``: a small rectangular room, 3.5 x 3.5 m up to 5 x 4 m, with a few obstacles.

A quarter of the rooms are exactly 4.88 x 3.66 m (16 x 12 ft), the practice world
of the course; the others have a random width of 3.5-5 m and depth of 3.5-4 m, and
either side may lie along x. Inside: 2-4 tall obstacles (shorter walls than classic)
and 0-1 low brick.
"""

from __future__ import annotations

import numpy as np

from turtlescout.world.families.common import (
    KINDS,
    LOW,
    TALL,
    TALL_KINDS,
    BoxKind,
    Draft,
    Family,
    centred,
    count,
    even_mm,
    pick,
    room_walls,
    scatter,
)

PRACTICE = (4.88, 3.66)  # m, the course's practice world
PRACTICE_SHARE = 0.25
WIDTH = (3.5, 5.0)
DEPTH = (3.5, 4.0)
N_TALL = (2, 4)
N_BRICKS = (0, 1)
TABLE = {**KINDS, "wall": BoxKind((0.5, 1.2), 0.16, TALL),
         "brick": BoxKind((0.4, 1.0), (0.16, 0.3), LOW)}


def draw(rng: np.random.Generator) -> Draft | None:
    """A 3.5-5 x 3.5-4 m room, or the 4.88 x 3.66 m practice world, with its obstacles.

    None if the obstacles do not fit.
    """
    if rng.random() < PRACTICE_SHARE:
        width, depth = PRACTICE
    else:
        width, depth = even_mm(rng, *WIDTH), even_mm(rng, *DEPTH)
    if rng.random() < 0.5:
        width, depth = depth, width
    half_x, half_y = width / 2, depth / 2
    interior = centred(half_x, half_y)
    kinds = pick(rng, TALL_KINDS, count(rng, N_TALL)) + ["brick"] * count(rng, N_BRICKS)
    inner = scatter(rng, kinds, interior, table=TABLE)
    if inner is None:
        return None
    return Draft(room_walls(half_x, half_y) + inner, interior)


FAMILY = Family("small", "a 3.5 x 3.5 to 5 x 4 m room (a quarter exactly 4.88 x 3.66 m), "
                "2-4 obstacles, 0-1 low brick", draw)
