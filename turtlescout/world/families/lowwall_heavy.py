"""``lowwall-heavy``: 3-5 low walls, one of them closing a gap the scan sees as open.

A classic-style 6 x 6 m room. The *gap closer* is a low wall (0.2 m, under the
0.28 m scan plane) that spans a 0.6-1.2 m gap either between two tall obstacles
(blocks or cylinders on one line) or between one and a boundary wall, sunk 50 mm into
both ends: the scan sees a doorway the robot cannot pass. 5-9 other tall obstacles
and 2-4 more low walls are scattered around it, keeping 0.5 m from the closer so that
the gap stays in plain view.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from turtlescout.world.families.common import (
    KINDS,
    LOW,
    PLACEMENT_TRIES,
    TALL_KINDS,
    Bounds,
    Draft,
    Family,
    centred,
    clear_of,
    count,
    deg,
    gap_between,
    inside,
    mm,
    pick,
    random_shape,
    room_walls,
    scatter,
)
from turtlescout.world.model import Obstacle

HALF = 3.0
GAP = (0.6, 1.2)  # m, free width between the closer's ends, as the scan sees it
SINK = 0.05  # m, the closer reaches this far into the obstacles at its ends
THICKNESS = (0.16, 0.3)
KEEP_CLEAR = 0.5  # m, other obstacles to the gap closer
N_LOW = (3, 5)  # including the closer
N_TALL = (5, 9)
CLOSER = "brick-gap"


def draw(rng: np.random.Generator) -> Draft | None:
    """The gap closer and its ends, then the rest clear of it; None if something does not fit."""
    interior = centred(HALF, HALF)
    group = _gap_closer(rng, interior)
    if group is None:
        return None
    closer = group[0]
    kinds = pick(rng, TALL_KINDS, count(rng, N_TALL)) + ["brick"] * (count(rng, N_LOW) - 1)
    rest = scatter(rng, kinds, interior, group,
                   fits=lambda ob, others: (gap_between(ob, closer) > KEEP_CLEAR
                                            and clear_of(ob, others)))
    if rest is None:
        return None
    return Draft(room_walls(HALF, HALF) + group + rest, interior)


def _gap_closer(rng: np.random.Generator, interior: Bounds) -> tuple[Obstacle, ...] | None:
    """The low wall that closes a gap, then the one or two tall obstacles at its ends.

    With one end obstacle the gap runs from a boundary wall's face. The ends stand on
    one line along the closer, blocks turned square to it, so that the gap is the free
    length between them.
    """
    to_wall = bool(rng.random() < 0.5)
    for _ in range(PLACEMENT_TRIES):
        gap = rng.uniform(*GAP)
        heading = float(rng.choice([0.0, 90.0, 180.0, -90.0]) if to_wall
                        else deg(rng.uniform(-180.0, 180.0)))
        ux, uy = math.cos(math.radians(heading)), math.sin(math.radians(heading))
        if to_wall:  # the gap starts at the face of the wall behind the heading
            along = rng.uniform(-HALF + 0.8, HALF - 0.8)
            ends: list[Obstacle] = []
            fx, fy = -HALF * ux - along * uy, -HALF * uy + along * ux
        else:  # ... or at the surface of a first end obstacle
            b = _end(rng, heading)
            bx, by = rng.uniform(-HALF, HALF, 2)
            ends = [replace(b, x=mm(bx), y=mm(by))]
            fx, fy = bx + _reach(b) * ux, by + _reach(b) * uy
        a = _end(rng, heading)
        ends.append(replace(a, x=mm(fx + (gap + _reach(a)) * ux),
                            y=mm(fy + (gap + _reach(a)) * uy)))
        narrowest = min(2 * _reach(ob) for ob in ends)  # no wider than its ends
        closer = Obstacle("box", mm(fx + gap / 2 * ux), mm(fy + gap / 2 * uy), LOW,
                          size_x=mm(gap + 2 * SINK),
                          size_y=mm(rng.uniform(THICKNESS[0], min(THICKNESS[1], narrowest))),
                          yaw_deg=heading, name=CLOSER)
        if all(inside(ob, interior) for ob in ends) and (to_wall or inside(closer, interior)):
            return (closer, *_numbered(ends))  # the tall ends are drawn over it
    return None


def _end(rng: np.random.Generator, heading: float) -> Obstacle:
    """A block (square to ``heading``) or cylinder for one end of the gap, at 0, 0."""
    ob = random_shape(rng, pick(rng, ["block", "cylinder"], 1)[0], "", KINDS)
    return replace(ob, yaw_deg=heading) if ob.shape == "box" else ob


def _reach(ob: Obstacle) -> float:
    """Centre to surface of an end obstacle along the closer."""
    return ob.radius if ob.shape == "cylinder" else ob.size_x / 2


def _numbered(ends: list[Obstacle]) -> list[Obstacle]:
    """The end obstacles named ``block-1``, ``cylinder-1``, ``block-2``..."""
    counts = {"box": 0, "cylinder": 0}
    named = []
    for ob in ends:
        counts[ob.shape] += 1
        kind = "cylinder" if ob.shape == "cylinder" else "block"
        named.append(replace(ob, name=f"{kind}-{counts[ob.shape]}"))
    return named


FAMILY = Family("lowwall-heavy", "3-5 low walls, one closing a gap between tall obstacles that "
                "the scan sees as open", draw)
