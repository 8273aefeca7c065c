"""Scoring for any arena geometry: conservative truth raster, exact rays, no leaks.

Bound used for an empty room of interior ``w x h`` rotated by ``theta`` (perimeter
``P = 2 (w + h)``, cell ``res``): the explorable area lies between
``w h - P res (|cos theta| + |sin theta|)`` and ``w h``. A free cell is one no wall
touches, so the cells lost along a wall lie within one cell's extent across it,
``res (|cos theta| + |sin theta|)`` (``res`` for an axis-aligned room), of its face.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from factories import ROBOT, explorable, truth_raster
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from turtlescout import play
from turtlescout.contest.scoring import Scorer
from turtlescout.descriptions import TURTLEBOT2
from turtlescout.msgs import OccupancyGrid
from turtlescout.world.generator import boundary_walls
from turtlescout.world.model import Obstacle, Pose2D, World
from turtlescout.world.raster import TruthRaster
from turtlescout.world.shapes import min_signed_distance, touched_cells
from turtlescout.world.visibility import UNENCLOSED_MARGIN, cast_rays

RES = 0.05
TALL = 0.6
HALF_DIAG = RES / math.sqrt(2.0)
PROPERTY = settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def rotated_room(
    w: float, h: float, t: float, deg: float, centre=(0.0, 0.0), start=(0.0, 0.0), yaw=0.0
) -> World:
    """A closed ``w x h`` room with ``t`` thick walls (overlapping at the corners),
    rotated by ``deg`` about ``centre``; ``start`` is in the room's own frame."""
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    cx, cy = centre

    def wall(lx: float, ly: float, sx: float, sy: float) -> Obstacle:
        return Obstacle(
            "box",
            cx + c * lx - s * ly,
            cy + s * lx + c * ly,
            TALL,
            size_x=sx,
            size_y=sy,
            yaw_deg=deg,
        )

    walls = (
        wall(0.0, h / 2 + t / 2, w + 2 * t, t),
        wall(0.0, -h / 2 - t / 2, w + 2 * t, t),
        wall(w / 2 + t / 2, 0.0, t, h + 2 * t),
        wall(-w / 2 - t / 2, 0.0, t, h + 2 * t),
    )
    sx, sy = start
    return World(walls, Pose2D(cx + c * sx - s * sy, cy + s * sx + c * sy, yaw))


def to_room(world_xy, deg: float, centre) -> tuple[np.ndarray, np.ndarray]:
    """World points in a rotated room's own frame."""
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    dx, dy = world_xy[0] - centre[0], world_xy[1] - centre[1]
    return c * dx + s * dy, -s * dx + c * dy


def perfect_map(scorer: Scorer, w: float, h: float, deg: float, centre) -> OccupancyGrid:
    """A robot map (in the start frame) of everything the robot could know.

    Cells within half a diagonal of an obstacle are occupied, cells inside the room
    free, and everything beyond the walls unknown: any explorable cell leaking out
    of the room would count as unmapped.
    """
    r = 0.5 * math.hypot(w, h) + 1.0  # a square around the room, in the map frame
    s0x, s0y = scorer.world_to_map(*centre)
    n = int(math.ceil(2 * r / RES))
    ox, oy = float(s0x) - r, float(s0y) - r
    mx, my = np.meshgrid(ox + (np.arange(n) + 0.5) * RES, oy + (np.arange(n) + 0.5) * RES)
    wx, wy = scorer.map_to_world(mx, my)
    lx, ly = to_room((wx, wy), deg, centre)
    sdf = min_signed_distance(scorer.world.obstacles, wx, wy)
    data = np.full(mx.shape, OccupancyGrid.UNKNOWN, dtype=np.int8)
    data[(np.abs(lx) < w / 2) & (np.abs(ly) < h / 2)] = OccupancyGrid.FREE
    data[sdf <= HALF_DIAG] = OccupancyGrid.OCCUPIED
    return OccupancyGrid(0.0, RES, ox, oy, data)


def raster_of_masks(blocked: np.ndarray, x0: float = 0.0, y0: float = 0.0) -> TruthRaster:
    """A truth raster given directly by its blocking cells (all visible)."""
    zeros = np.zeros(blocked.shape)
    return TruthRaster(World((), Pose2D(0.0, 0.0)), RES, x0, y0, zeros, zeros, blocked, blocked)


def exact_hits(raster: TruthRaster, px, py, angles, max_range) -> np.ndarray:
    """Reference ray caster: the first touch of each ray with any blocking square,
    the raster's outside included, by the slab test on every square."""
    blocked = np.pad(raster.blocked_visible, 1, constant_values=True)
    bi, bj = np.nonzero(blocked)
    xlo, ylo = raster.x0 + (bj - 1) * RES, raster.y0 + (bi - 1) * RES
    out = np.empty((len(px), len(angles)))
    for k, (x, y) in enumerate(zip(px, py, strict=True)):
        ux, uy = np.cos(angles)[:, None], np.sin(angles)[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            tx1, tx2 = (xlo - x) / ux, (xlo + RES - x) / ux
            ty1, ty2 = (ylo - y) / uy, (ylo + RES - y) / uy
        # A ray parallel to an axis meets the slab always or never.
        inx = (xlo <= x) & (x <= xlo + RES)
        iny = (ylo <= y) & (y <= ylo + RES)
        tx_in = np.where(ux == 0, np.where(inx, -np.inf, np.inf), np.minimum(tx1, tx2))
        tx_out = np.where(ux == 0, np.where(inx, np.inf, -np.inf), np.maximum(tx1, tx2))
        ty_in = np.where(uy == 0, np.where(iny, -np.inf, np.inf), np.minimum(ty1, ty2))
        ty_out = np.where(uy == 0, np.where(iny, np.inf, -np.inf), np.maximum(ty1, ty2))
        t_in = np.maximum(np.maximum(tx_in, ty_in), 0.0)
        t_out = np.minimum(tx_out, ty_out)
        t_hit = np.where(t_in <= t_out + 1e-9, t_in, np.inf)
        out[k] = np.minimum(t_hit.min(axis=1), max_range)
    return out


# -- property tests ---------------------------------------------------------------------


@PROPERTY
@given(
    w=st.floats(2.0, 8.0),
    h=st.floats(2.0, 8.0),
    t=st.floats(0.001, 0.3),
    deg=st.floats(-180.0, 180.0),
    centre=st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)),
    start=st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)),
    yaw=st.floats(-math.pi, math.pi),
)
def test_closed_room_is_explorable_and_scores_fully(w, h, t, deg, centre, start, yaw):
    margin = 0.3  # keeps the robot disk clear of the walls at the start
    local_start = (start[0] * (w / 2 - margin), start[1] * (h / 2 - margin))
    world = rotated_room(w, h, t, deg, centre, local_start, yaw)
    scorer = Scorer(world, TURTLEBOT2, RES)
    assert scorer.enclosed

    # No leak: every explorable cell's square lies inside the room's interior ...
    cx, cy = scorer.raster.centres()
    ex, ey = cx[scorer.explorable], cy[scorer.explorable]
    for ddx in (-RES / 2, RES / 2):
        for ddy in (-RES / 2, RES / 2):
            lx, ly = to_room((ex + ddx, ey + ddy), deg, centre)
            assert np.all(np.abs(lx) <= w / 2 + 1e-9) and np.all(np.abs(ly) <= h / 2 + 1e-9)
    # ... so the area is at most the interior, and at least all but one cell ring of it.
    theta = math.radians(deg)
    ring = 2 * (w + h) * RES * (abs(math.cos(theta)) + abs(math.sin(theta)))
    assert w * h - ring <= scorer.explorable_m2 <= w * h

    grid = perfect_map(scorer, w, h, deg, centre)
    assert scorer.coverage(grid) >= 0.995
    assert scorer.map_accuracy(grid) >= 0.99


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    density=st.floats(0.0, 0.3),
    centred=st.booleans(),
    max_range=st.floats(0.05, 3.0),
)
def test_rays_match_an_exact_reference(seed, density, centred, max_range):
    rng = np.random.default_rng(seed)
    blocked = rng.random((30, 40)) < density
    raster = raster_of_masks(blocked, x0=-0.7, y0=0.3)
    fi, fj = np.nonzero(~blocked)
    if fi.size == 0:
        return
    pick = rng.integers(0, fi.size, 5)
    off = 0.5 if centred else rng.uniform(0.01, 0.99, (2, 5))
    px = raster.x0 + (fj[pick] + (off if centred else off[0])) * RES
    py = raster.y0 + (fi[pick] + (off if centred else off[1])) * RES
    # Random bearings plus the diagonals, which pass exactly through cell corners.
    angles = np.concatenate([rng.uniform(-math.pi, math.pi, 60), np.arange(8) * math.pi / 4])
    got = cast_rays(raster, px, py, angles, max_range)
    want = exact_hits(raster, px, py, angles, max_range)
    np.testing.assert_allclose(got, want, atol=1e-7)


@PROPERTY
@given(
    thickness=st.floats(0.001, 0.05),
    deg=st.floats(-180.0, 180.0),
    offset=st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)),
    side=st.floats(0.1, 1.5),
)
def test_a_thin_wall_stops_every_ray_that_meets_it(thickness, deg, offset, side):
    wall = Obstacle("box", offset[0], offset[1], TALL, size_x=4.0, size_y=thickness, yaw_deg=deg)
    c, s = math.cos(wall.yaw), math.sin(wall.yaw)
    # An origin ``side`` metres off the wall's face, near its middle.
    d = thickness / 2 + side
    world = World((wall,), Pose2D(wall.x - s * d, wall.y + c * d))
    raster = truth_raster(world, RES, margin=3.0)
    i, j = raster.cell_of(world.start.x, world.start.y)
    assert not raster.blocked_visible[i, j]
    px = raster.x0 + (j + 0.5) * RES
    py = raster.y0 + (i + 0.5) * RES
    angles = np.linspace(-math.pi, math.pi, 720, endpoint=False)
    hits = cast_rays(raster, np.array([px]), np.array([py]), angles, 5.0)[0]
    # Entry distance of each ray into the wall's footprint (slab test in its frame).
    ox, oy = c * (px - wall.x) + s * (py - wall.y), -s * (px - wall.x) + c * (py - wall.y)
    ux, uy = np.cos(angles - wall.yaw), np.sin(angles - wall.yaw)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ax = np.sort(np.stack([(-2.0 - ox) / ux, (2.0 - ox) / ux]), axis=0)
        ay = np.sort(np.stack([(-thickness / 2 - oy) / uy, (thickness / 2 - oy) / uy]), axis=0)
    t_in, t_out = np.maximum(ax[0], ay[0]), np.minimum(ax[1], ay[1])
    meets = (t_in <= t_out) & (t_in > 0) & (t_in < 5.0)
    assert meets.sum() > 50
    assert np.all(hits[meets] <= t_in[meets] + 1e-9)


@settings(max_examples=60, deadline=None)
@given(
    kind=st.sampled_from(["box", "cylinder"]),
    size=st.tuples(st.floats(0.001, 0.6), st.floats(0.001, 0.6)),
    deg=st.floats(-180.0, 180.0),
    pos=st.tuples(st.floats(-0.2, 0.2), st.floats(-0.2, 0.2)),
)
def test_touched_cells_are_exactly_those_meeting_the_footprint(kind, size, deg, pos):
    if kind == "box":
        ob = Obstacle("box", *pos, TALL, size_x=size[0], size_y=size[1], yaw_deg=deg)
    else:
        ob = Obstacle("cylinder", *pos, TALL, radius=size[0] / 2)
    x0 = y0 = -0.6
    rows, cols, mask = touched_cells(ob, x0, y0, RES, (24, 24))
    full = np.zeros((24, 24), dtype=bool)
    full[rows, cols] = mask
    # Sample every cell square on a fine lattice, boundary included.
    k = 21
    u = np.linspace(0.0, RES, k)
    i, j = np.mgrid[0:24, 0:24]
    sx = x0 + j[..., None, None] * RES + u[None, None, None, :]
    sy = y0 + i[..., None, None] * RES + u[None, None, :, None]
    sdf = min_signed_distance([ob], sx, sy).reshape(24, 24, -1).min(axis=-1)
    # A cell with a footprint point among its samples is touched ...
    assert np.all(full[sdf <= 0.0])
    # ... and a touched cell has one within a lattice step of its samples.
    assert np.all(sdf[full] <= (RES / (k - 1)) / math.sqrt(2.0) + 1e-9)
    assert full.any()


# -- unit tests -------------------------------------------------------------------------


def test_one_mm_wall_at_30_degrees_blocks_connectivity_and_rays():
    # A 4 x 4 m room cut in two by a 1 mm wall at 30 degrees through its centre.
    room = rotated_room(4.0, 4.0, 0.1, 0.0, start=(-1.0, 1.0))
    cut = Obstacle("box", 0.0, 0.0, TALL, size_x=6.0, size_y=0.001, yaw_deg=30.0)
    world = World((*room.obstacles, cut), room.start)
    raster = truth_raster(world, RES)
    cx, cy = raster.centres()
    # Signed side of the cut's line: the start is above it.
    above = -math.sin(cut.yaw) * cx + math.cos(cut.yaw) * cy > 0
    inside = (np.abs(cx) < 2.0) & (np.abs(cy) < 2.0)
    # Sampled at the centres, the wall all but vanishes and the free space leaks across.
    assert raster.connected_to_start(raster.sdf_all > 0.0)[~above & inside].sum() > 1000
    interior = raster.interior_free()
    assert interior[above].sum() > 1000 and not interior[~above].any()
    assert not explorable(raster)[~above].any()
    # Rays from the start towards the far side stop at the wall.
    sx, sy = world.start.x, world.start.y
    angles = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    hits = cast_rays(raster, np.array([sx]), np.array([sy]), angles, 5.0)[0]
    hx, hy = sx + hits * np.cos(angles), sy + hits * np.sin(angles)
    assert np.all(-math.sin(cut.yaw) * hx + math.cos(cut.yaw) * hy > 0.0)


def test_no_diagonal_slip_between_cells_touching_at_a_corner():
    # A diagonal of blocking cells (i == j): neighbours touch only at their corners.
    blocked = np.eye(12, dtype=bool)
    raster = raster_of_masks(blocked)
    # From the centre of cell (4, 5), at 135 degrees, the ray runs exactly through the
    # corner shared by cells (4, 4) and (5, 5) at (5, 5) * RES.
    px, py = np.array([5.5 * RES]), np.array([4.5 * RES])
    hit = cast_rays(raster, px, py, np.array([0.75 * math.pi]), 1.0)[0, 0]
    assert hit == pytest.approx(HALF_DIAG, abs=1e-9)
    # At 45 degrees one cell off the diagonal, it touches blocking cells' corners ...
    assert cast_rays(raster, px, py, np.array([0.25 * math.pi]), 1.0)[0, 0] == pytest.approx(
        HALF_DIAG, abs=1e-9
    )
    # ... and three cells off, it passes corners between free cells up to the edge.
    px, py = np.array([5.5 * RES]), np.array([2.5 * RES])
    far = cast_rays(raster, px, py, np.array([0.25 * math.pi]), 1.0)[0, 0]
    assert far == pytest.approx(math.sqrt(2.0) * 6.5 * RES, abs=1e-9)


def test_face_on_a_cell_edge_claims_the_cell():
    ob = Obstacle("box", 0.5, 0.5, TALL, size_x=0.2, size_y=0.2)  # x, y in [0.4, 0.6]
    rows, cols, mask = touched_cells(ob, 0.0, 0.0, RES, (20, 20))
    full = np.zeros((20, 20), dtype=bool)
    full[rows, cols] = mask
    assert np.array_equal(np.argwhere(full.any(axis=0)).ravel(), np.arange(7, 13))
    assert np.array_equal(np.argwhere(full.any(axis=1)).ravel(), np.arange(7, 13))
    assert full.sum() == 36


def test_six_metre_room_with_one_cm_walls():
    world = rotated_room(6.0, 6.0, 0.01, 0.0, start=(0.3, -0.2))
    scorer = Scorer(world, TURTLEBOT2, RES)
    assert scorer.enclosed
    assert 36.0 - 4 * 6.0 * RES <= scorer.explorable_m2 <= 36.0
    cx, cy = scorer.raster.centres()
    assert np.all(np.abs(cx[scorer.explorable]) < 3.0)
    assert np.all(np.abs(cy[scorer.explorable]) < 3.0)


def test_start_outside_the_walls_is_not_enclosed():
    world = World(boundary_walls(), Pose2D(5.0, 0.0))
    scorer = Scorer(world, TURTLEBOT2, RES)
    assert not scorer.enclosed
    cx, cy = scorer.raster.centres()
    ex, ey = cx[scorer.explorable], cy[scorer.explorable]
    xmin, ymin, xmax, ymax = world.bounds(UNENCLOSED_MARGIN)
    assert ex.size > 0
    assert np.all((ex >= xmin) & (ex <= xmax) & (ey >= ymin) & (ey <= ymax))
    assert not np.any((np.abs(ex) < 3.0) & (np.abs(ey) < 3.0))  # the room is shut


@pytest.mark.parametrize(
    "obstacles",
    [
        (
            Obstacle("box", 1.5, 0.0, TALL, size_x=0.4, size_y=0.4),
            Obstacle("cylinder", -1.0, 1.0, TALL, radius=0.2),
        ),
        (),
    ],
    ids=["open-floor", "no-obstacles"],
)
def test_unenclosed_world_plays(obstacles, tmp_path):
    world = World(obstacles, Pose2D(0.0, 0.0, 0.0), name="open")
    rec = play(world, "wander", time_limit_s=20, out=tmp_path).record
    # ... written even when the SLAM never took a scan
    assert (tmp_path / "trajectory.csv").is_file() and (tmp_path / "report.html").is_file()
    m = rec.metrics
    assert rec.status == "completed", rec.error
    assert m["enclosed"] is False
    xmin, ymin, xmax, ymax = world.bounds(UNENCLOSED_MARGIN)
    assert 0.0 < m["explorable_m2"] <= (xmax - xmin) * (ymax - ymin) + 1e-9
    assert 0.0 <= m["coverage"] <= 1.0


def test_enclosed_is_reported_for_a_closed_room():
    scorer = Scorer(rotated_room(3.0, 3.0, 0.15, 20.0), TURTLEBOT2, RES)
    assert scorer.enclosed and scorer.explorable_m2 > 8.0


def test_a_start_a_few_mm_from_an_obstacle_still_has_its_explorable_area():
    # The start cell's centre may lie nearer the obstacle than the robot radius.
    room = Scorer(World(boundary_walls(), Pose2D(0.0, 0.0, 0.0)), TURTLEBOT2).explorable_m2
    for gap in (0.001, 0.005, 0.02):
        for y in (0.3, 0.31, 0.325):  # different offsets of the start in its cell
            pillar = Obstacle("cylinder", 1.0, y, 0.6, radius=0.2)
            start = Pose2D(1.0 - 0.2 - ROBOT.base.radius - gap, y, 0.0)
            scorer = Scorer(World((*boundary_walls(), pillar), start), TURTLEBOT2)
            assert scorer.explorable_m2 > 0.9 * room
