"""``thin-walls``: a room whose boundary walls and partitions are 1-20 mm thick.

The room is 5.2-6.8 m a side. 2-3 partitions stand out from the boundary walls at
right angles (1.2-3 m long, their root sunk into the wall), 1-2 more stand free at a
random yaw, and 2-5 cylinders and blocks complete the room. Every wall and
partition has its own thickness, drawn in whole millimetres from 1 to 20 mm.
"""

from __future__ import annotations

import numpy as np

from turtlescout.world.families.common import (
    KINDS,
    PLACEMENT_TRIES,
    TALL,
    BoxKind,
    Draft,
    Family,
    box,
    centred,
    clear_of,
    count,
    even_mm,
    mm,
    pick,
    room_walls,
    scatter,
)
from turtlescout.world.model import Obstacle

HALF = (2.6, 3.4)  # m, half side of the room
THIN = (0.001, 0.020)  # m, thickness of walls and partitions
N_ATTACHED = (2, 3)
N_FREE = (1, 2)
N_ORDINARY = (2, 5)
ATTACHED_LENGTH = (1.2, 3.0)
CORNER_KEEP = 0.8  # m, an attached partition's root stays this far from the room's corners
PARTITION_GAP = 0.6  # m, between attached partitions
TABLE = {**KINDS, "partition": BoxKind((1.0, 2.5), THIN, TALL)}


def draw(rng: np.random.Generator) -> Draft | None:
    """Thin walls, attached partitions, free partitions and obstacles; None if one does not fit."""
    half_x, half_y = mm(rng.uniform(*HALF)), mm(rng.uniform(*HALF))
    interior = centred(half_x, half_y)
    walls = room_walls(half_x, half_y, _thickness(rng))
    attached: list[Obstacle] = []
    for k in range(count(rng, N_ATTACHED)):
        for _ in range(PLACEMENT_TRIES):
            part = _attached(rng, walls, half_x, half_y, f"partition-{k + 1}")
            if clear_of(part, attached, PARTITION_GAP):
                attached.append(part)
                break
        else:
            return None
    kinds = ["partition"] * count(rng, N_FREE)
    kinds += pick(rng, ["cylinder", "block"], count(rng, N_ORDINARY))
    inner = scatter(rng, kinds, interior, attached, table=TABLE)
    if inner is None:
        return None
    return Draft(walls + tuple(attached) + inner, interior)


def _thickness(rng: np.random.Generator) -> float:
    return mm(rng.uniform(*THIN))


def _attached(
    rng: np.random.Generator, walls: tuple[Obstacle, ...], half_x: float, half_y: float,
    name: str,
) -> Obstacle:
    """A partition at right angles to a random boundary wall, its root at the wall's centre line.

    Its length is chosen so that the centre falls on a whole millimetre.
    """
    side = int(rng.integers(4))  # south, north, west, east, as room_walls orders them
    wall = walls[side]
    along = half_x if side < 2 else half_y  # half length of the wall's inner face
    at = mm(rng.uniform(-along + CORNER_KEEP, along - CORNER_KEEP))
    length = even_mm(rng, *ATTACHED_LENGTH)
    root = wall.y if side < 2 else wall.x  # the wall's centre line, outside the interior
    face = half_y if side < 2 else half_x
    inward = 1.0 if side % 2 == 0 else -1.0
    tip = mm(root + inward * (abs(root) - face + length))
    if round((tip - root) * 1000) % 2:  # keep the centre on a whole millimetre
        tip = mm(tip + inward * 0.001)
    t = _thickness(rng)
    if side < 2:
        return box(at - t / 2, root, at + t / 2, tip, TALL, name)
    return box(root, at - t / 2, tip, at + t / 2, TALL, name)


FAMILY = Family("thin-walls", "boundary walls and partitions 1-20 mm thick, 2-5 cylinders and "
                "blocks", draw)
