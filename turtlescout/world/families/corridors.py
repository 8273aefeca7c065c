"""``corridors``: a serpentine or a comb of corridors 0.6-0.9 m wide, with dead ends.

*Serpentine*: 4-6 parallel lanes, 3.6-5.6 m long, separated by partitions that
hang alternately from opposite walls and leave a 0.6-0.9 m opening at their free
end; the first and the last lane are dead ends. *Comb*: a spine corridor along one
wall and 4-6 teeth, 2.4-4.4 m long, each a dead end. Partitions are 80-160 mm thick
and sunk 50 mm into the boundary wall. Every free width (lane, turn
opening, spine) is drawn from 0.6-0.9 m on a 2 mm grid; the layout is then turned
or mirrored at random. Probe points at every lane's ends and middle make the
generator check that the robot can reach all of it.
"""

from __future__ import annotations

import numpy as np

from turtlescout.world.families.common import (
    TALL,
    Draft,
    Family,
    box,
    centred,
    count,
    even_mm,
    mm,
    room_walls,
)
from turtlescout.world.model import Obstacle

WIDTH = (0.6, 0.9)  # m, free width of lanes, turns and spine
PARTITION = (0.08, 0.16)  # m, partition thickness
LANES = (4, 6)
LANE_LENGTH = (3.6, 5.6)  # serpentine
TOOTH_LENGTH = (2.4, 4.4)  # comb
SINK = 0.05  # m, how far a partition reaches into the boundary wall
PROBE_INSET = 0.3  # m, probe points from a lane's closed end


def draw(rng: np.random.Generator) -> Draft | None:
    """A serpentine or comb, turned or mirrored at random, with probes along every lane."""
    serpentine = bool(rng.random() < 0.5)
    n = count(rng, LANES)
    t = even_mm(rng, *PARTITION)
    widths = [even_mm(rng, *WIDTH) for _ in range(n)]
    half_x = mm((sum(widths) + (n - 1) * t) / 2)
    edges = [-half_x]  # lane i spans edges[2 i] .. edges[2 i + 1]
    for w in widths:
        edges += [mm(edges[-1] + w), mm(edges[-1] + w + t)]
    if serpentine:
        half_y = even_mm(rng, *LANE_LENGTH) / 2
        turns = [even_mm(rng, *WIDTH) for _ in range(n - 1)]
        parts = [_partition(edges[2 * i + 1], edges[2 * i + 2], half_y, turns[i], i % 2 == 0,
                            f"partition-{i + 1}") for i in range(n - 1)]
        spine = 0.0
    else:
        spine = even_mm(rng, *WIDTH)
        half_y = mm((spine + even_mm(rng, *TOOTH_LENGTH)) / 2)
        parts = [_partition(edges[2 * i + 1], edges[2 * i + 2], half_y, spine, False,
                            f"partition-{i + 1}") for i in range(n - 1)]
    probes = []
    for i in range(n):
        x = (edges[2 * i] + edges[2 * i + 1]) / 2
        probes += [(x, -half_y + PROBE_INSET), (x, 0.0), (x, half_y - PROBE_INSET)]
    if spine:
        probes += [(-half_x + PROBE_INSET, -half_y + spine / 2),
                   (half_x - PROBE_INSET, -half_y + spine / 2)]
    swap, flip_x, flip_y = (bool(b) for b in rng.integers(2, size=3))
    parts = [_turned(p, swap, flip_x, flip_y) for p in parts]
    probes = [_turned_point(x, y, swap, flip_x, flip_y) for x, y in probes]
    if swap:
        half_x, half_y = half_y, half_x
    return Draft(room_walls(half_x, half_y) + tuple(parts), centred(half_x, half_y),
                 probes=tuple(probes))


def _partition(
    x0: float, x1: float, half_y: float, opening: float, from_south: bool, name: str
) -> Obstacle:
    """A partition between x0 and x1 hanging from the south or north wall, ``opening`` short."""
    if from_south:
        return box(x0, -half_y - SINK, x1, half_y - opening, TALL, name)
    return box(x0, -half_y + opening, x1, half_y + SINK, TALL, name)


def _turned_point(x: float, y: float, swap: bool, flip_x: bool, flip_y: bool):
    x, y = (-x if flip_x else x) + 0.0, (-y if flip_y else y) + 0.0
    return (y, x) if swap else (x, y)


def _turned(ob: Obstacle, swap: bool, flip_x: bool, flip_y: bool) -> Obstacle:
    """An axis-aligned box mirrored and/or transposed (x and y swapped)."""
    x, y = _turned_point(ob.x, ob.y, swap, flip_x, flip_y)
    sx, sy = (ob.size_y, ob.size_x) if swap else (ob.size_x, ob.size_y)
    return Obstacle("box", x, y, ob.height, size_x=sx, size_y=sy, name=ob.name)


FAMILY = Family("corridors", "a serpentine or a comb of 0.6-0.9 m corridors with dead ends",
                draw)
