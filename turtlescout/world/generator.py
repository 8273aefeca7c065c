"""Random arenas: a walled 6 x 6 m room with thin walls, pillars, blocks and low bricks.

:func:`generate_arena` is a pure function of its seed. Lengths are rounded to
millimetres and angles to tenths of a degree so that world files stay readable
and round-trip exactly.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from turtlescout.turtlebot2 import BASE_RADIUS
from turtlescout.world.geometry import min_signed_distance
from turtlescout.world.model import Obstacle, Pose2D, World
from turtlescout.world.raster import TruthRaster

HALF = 3.0  # interior is [-HALF, HALF]^2
WALL_THICKNESS = 0.15
TALL = 0.6  # height of walls, cylinders and blocks
BRICK_HEIGHT = 0.2  # below the scan plane: only the bumpers feel it
N_STATIC = (6, 14)  # inclusive range of interior obstacles other than bricks
N_BRICKS = (0, 2)
START_CLEARANCE = 0.1  # robot disk edge to nearest obstacle
REACH_MARGIN = 0.05  # added to BASE_RADIUS for the reachability check
MIN_REACHABLE_FRACTION = 0.75
PLACEMENT_TRIES = 50
START_CANDIDATES = 256
MAX_ATTEMPTS = 1000  # about 1 % of draws are rejected; this is only a safety net


def generate_arena(seed: int) -> World:
    """A random arena, deterministic in ``seed``.

    Parameters
    ----------
    seed : int
        Seed for ``numpy.random.default_rng``.

    Returns
    -------
    World
        Four boundary walls, 6-14 tall interior obstacles and 0-2 low bricks, all
        inside the interior, and a start pose clear of every obstacle by at least
        ``START_CLEARANCE``. Arenas whose :func:`reachable_fraction` is below
        ``MIN_REACHABLE_FRACTION`` are redrawn from the same generator.
        ``meta`` holds ``seed``, ``attempts`` and ``reachable_fraction``.
    """
    rng = np.random.default_rng(seed)
    for attempt in range(1, MAX_ATTEMPTS + 1):
        interior = _interior_obstacles(rng)
        if interior is None:
            continue
        obstacles = boundary_walls() + interior
        start = _free_start(rng, obstacles)
        if start is None:
            continue
        world = World(obstacles, start, name=f"arena-{seed}", source=f"arena-seed {seed}")
        fraction = reachable_fraction(world)
        if fraction >= MIN_REACHABLE_FRACTION:
            world.meta.update(seed=seed, attempts=attempt, reachable_fraction=fraction)
            return world
    raise RuntimeError(f"arena-seed {seed}: no acceptable arena in {MAX_ATTEMPTS} attempts")


def boundary_walls() -> tuple[Obstacle, ...]:
    """The four 0.15 m walls around the interior, overlapping at the corners."""
    t, h = WALL_THICKNESS, TALL
    off = HALF + t / 2
    span = 2 * HALF + 2 * t
    return (
        Obstacle("box", 0.0, -off, h, size_x=span, size_y=t, name="wall-south"),
        Obstacle("box", 0.0, off, h, size_x=span, size_y=t, name="wall-north"),
        Obstacle("box", -off, 0.0, h, size_x=t, size_y=span, name="wall-west"),
        Obstacle("box", off, 0.0, h, size_x=t, size_y=span, name="wall-east"),
    )


def reachable_fraction(world: World, half: float = HALF) -> float:
    """Share of the free interior that the robot disk can sweep from its start.

    The disk has radius ``R = BASE_RADIUS + REACH_MARGIN``. Its centre can be on
    the cells of ``TruthRaster.reachable(R)``; the disk covers every free cell within
    ``R`` of such a cell (a morphological opening of the free space). Cells are those
    of :class:`TruthRaster` whose centres lie in ``[-half, half]^2``; the result is
    covered cells over ``interior_free()`` cells.
    """
    radius = BASE_RADIUS + REACH_MARGIN
    raster = TruthRaster.from_world(world)
    gx, gy = raster.centres()
    inside = (np.abs(gx) <= half) & (np.abs(gy) <= half)
    free = raster.interior_free() & inside
    centres = raster.reachable(radius)
    if not free.any() or not centres.any():
        return 0.0
    to_centre = ndimage.distance_transform_edt(~centres) * raster.resolution
    covered = (to_centre <= radius) & free
    return float(np.count_nonzero(covered) / np.count_nonzero(free))


def _interior_obstacles(rng: np.random.Generator) -> tuple[Obstacle, ...] | None:
    """Tall obstacles then bricks, inside the interior and apart; None if one won't fit."""
    n_static = int(rng.integers(N_STATIC[0], N_STATIC[1] + 1))
    n_bricks = int(rng.integers(N_BRICKS[0], N_BRICKS[1] + 1))
    kinds = [str(k) for k in rng.choice(["wall", "cylinder", "block"], size=n_static)]
    kinds += ["brick"] * n_bricks
    placed: list[Obstacle] = []
    counts: dict[str, int] = {}
    for kind in kinds:
        counts[kind] = counts.get(kind, 0) + 1
        name = f"{kind}-{counts[kind]}"
        for _ in range(PLACEMENT_TRIES):
            ob = _random_obstacle(rng, kind, name)
            if not placed or _clear_of(ob, placed):
                placed.append(ob)
                break
        else:
            return None
    return tuple(placed)


def _random_obstacle(rng: np.random.Generator, kind: str, name: str) -> Obstacle:
    """One obstacle of ``kind`` with a random size and yaw, fully inside the interior."""
    if kind == "cylinder":
        r = _mm(rng.uniform(0.15, 0.3))
        x, y = (_mm(rng.uniform(-HALF + r, HALF - r)) for _ in range(2))
        return Obstacle("cylinder", x, y, TALL, radius=r, name=name)
    if kind == "wall":
        size_x, size_y, height = rng.uniform(0.5, 2.0), 0.16, TALL
    elif kind == "block":
        size_x = size_y = rng.uniform(0.2, 0.6)
        height = TALL
    else:  # brick
        size_x, size_y, height = rng.uniform(0.5, 1.5), rng.uniform(0.16, 0.3), BRICK_HEIGHT
    size_x, size_y = _mm(size_x), _mm(size_y)
    yaw_deg = _deg(rng.uniform(-90.0, 90.0))
    c, s = abs(math.cos(math.radians(yaw_deg))), abs(math.sin(math.radians(yaw_deg)))
    hx = 0.5 * (size_x * c + size_y * s)
    hy = 0.5 * (size_x * s + size_y * c)
    # mm rounding of the centre may push the footprint out by 0.5 mm: keep 1 mm inside
    x = _mm(rng.uniform(-HALF + hx + 1e-3, HALF - hx - 1e-3))
    y = _mm(rng.uniform(-HALF + hy + 1e-3, HALF - hy - 1e-3))
    return Obstacle("box", x, y, height, size_x=size_x, size_y=size_y, yaw_deg=yaw_deg, name=name)


def _clear_of(ob: Obstacle, others: list[Obstacle]) -> bool:
    """Whether the outline of ``ob`` stays outside every obstacle in ``others``."""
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


def _free_start(rng: np.random.Generator, obstacles: tuple[Obstacle, ...]) -> Pose2D | None:
    """A random pose whose robot disk clears every obstacle by START_CLEARANCE, or None."""
    need = BASE_RADIUS + START_CLEARANCE
    # rounding to mm moves the centre by <= 0.5 mm: demand 1 mm extra
    lim = HALF - need - 1e-3
    px = np.round(rng.uniform(-lim, lim, START_CANDIDATES), 3)
    py = np.round(rng.uniform(-lim, lim, START_CANDIDATES), 3)
    yaws = np.round(rng.uniform(-180.0, 180.0, START_CANDIDATES), 1)
    ok = np.flatnonzero(min_signed_distance(obstacles, px, py) >= need)
    if ok.size == 0:
        return None
    k = ok[0]
    return Pose2D(float(px[k]) + 0.0, float(py[k]) + 0.0, math.radians(float(yaws[k]) + 0.0))


def _mm(value: float) -> float:
    """Round a length to millimetres (and turn -0.0 into 0.0)."""
    return round(float(value), 3) + 0.0


def _deg(value: float) -> float:
    """Round an angle to tenths of a degree (and turn -0.0 into 0.0)."""
    return round(float(value), 1) + 0.0
