"""The frontier explorer against explore_lite's documented failures, in arenas built for each."""

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy import ndimage

from turtlescout import play
from turtlescout.descriptions import TURTLEBOT2, TURTLEBOT4
from turtlescout.msgs import BumperStates, LaserScan, Observation, OccupancyGrid, Odometry
from turtlescout.robot.controllers.base import ControllerInfo
from turtlescout.robot.controllers.frontier import (
    BUMP_RADIUS_MARGIN_M,
    BUMP_WALL_POINTS,
    Frontier,
    LookData,
    Margins,
    ScoutData,
    State,
    TravelData,
)
from turtlescout.robot.mapping.base import make_mapper
from turtlescout.robot.planning.costmap import INFLATION_MARGIN_M, CostmapParams, build_costmap
from turtlescout.robot.planning.frontiers import frontier_clusters
from turtlescout.robot.planning.info_gain import fov_gains, ray_gains
from turtlescout.robot.planning.travel_time import TravelTimes
from turtlescout.robot.planning.viewpoints import ViewpointParams, candidate_cells, rank_viewpoints
from turtlescout.rulebook import DEFAULT_CONTEST
from turtlescout.world.model import Pose2D, World

COSTMAP = CostmapParams.for_robot(TURTLEBOT2, DEFAULT_CONTEST.rules)
VIEWS = ViewpointParams.for_robot(TURTLEBOT2)
SCAN = TURTLEBOT2.scan


def assert_finished_and_still(frames, controller):
    assert controller.state is State.FINISHED
    done = [f for f in frames if f.time > controller.explored_at_s + 1.0]
    assert done, "finished too late to check that it stays still"
    assert all(f.command.linear_x == 0.0 and f.command.angular_z == 0.0 for f in done)


# -- unit checks ------------------------------------------------------------------------------


def grid_of(data: np.ndarray) -> OccupancyGrid:
    return OccupancyGrid(0.0, 0.05, -0.05 * data.shape[1] / 2, -0.05 * data.shape[0] / 2, data)


def test_frontiers_are_free_cells_next_to_unknown_and_tiny_ones_are_dropped():
    data = np.full((40, 40), -1, dtype=np.int8)
    data[10:30, 10:30] = 0
    data[0, 0] = 0  # a lone free cell: a frontier of one cell
    mask = frontier_clusters(data, min_size=3)
    _, clusters = ndimage.label(mask, structure=np.ones((3, 3), dtype=bool))
    assert clusters == 1 and np.count_nonzero(mask) == 4 * 20 - 4 and not mask[0, 0]


def test_information_gain_is_the_unknown_area_in_view():
    data = np.zeros((300, 300), dtype=np.int8)
    data[:, 150:] = -1  # unknown half-plane x > 0 ...
    data[[0, -1], :] = 100  # ... inside walls 7.5 m away, already seen
    data[:, [0, -1]] = 100
    g = grid_of(data)
    rays = ray_gains(g, [-1.0], [0.0], min_range=SCAN.range_min, max_range=SCAN.range_max)
    face = fov_gains(rays, SCAN.fov)
    best = int(np.argmax(face[0]))
    outside = ray_gains(g, [-1.0], [0.0], min_range=SCAN.range_min, max_range=SCAN.range_max,
                        beyond_known=-8.0)  # nothing counts
    assert outside.sum() == 0.0
    assert abs(math.remainder(best * 2 * math.pi / 72, 2 * math.pi)) < 0.1  # faces +x
    assert face[0, 36] == 0.0  # nothing unknown behind
    # the 60° wedge from 1 m to 5 m away, inside the 5 m range: about 0.5·r²·θ minus the
    # near part
    wedge = 0.5 * (5.0**2) * (math.pi / 3) - 0.5 * (1.0 / math.cos(0)) ** 2 * math.pi / 3
    assert face[0, best] == pytest.approx(wedge, rel=0.25)


def test_costmap_inflates_obstacles_by_the_robot():
    data = np.zeros((60, 60), dtype=np.int8)
    data[30, :] = 100
    cm = build_costmap(grid_of(data), params=COSTMAP)
    row = cm.traversable[:, 30]
    blocked = np.flatnonzero(~row)
    # cells closer than 0.248 m to the wall row are not traversable: 4 on each side
    assert blocked.min() >= 30 - cm.i0 - 5 and blocked.max() <= 30 - cm.i0 + 5
    assert row[30 - cm.i0 - 6] and row[30 - cm.i0 + 6]


def test_a_speck_of_unknown_in_a_corridor_does_not_cut_it_for_a_360_degree_scan():
    """A thinned 360-degree scan leaves single unknown cells in seen floor; their unknown
    clearance would cut a 0.8 m corridor in two. The Kinect's costmap keeps them."""
    data = np.full((40, 80), OccupancyGrid.FREE, dtype=np.int8)
    data[:12, :] = data[28:, :] = OccupancyGrid.OCCUPIED  # a corridor 16 cells (0.8 m) wide
    data[20, 40] = OccupancyGrid.UNKNOWN  # a speck in the middle
    data[12:28, 79] = OccupancyGrid.UNKNOWN  # the corridor's unseen far end: no speck
    grid = grid_of(data)
    lidar = CostmapParams.for_robot(TURTLEBOT4, DEFAULT_CONTEST.rules)
    assert lidar.unknown_speck_cells > 0 and COSTMAP.unknown_speck_cells == 0
    start = grid.origin_x + 10.5 * grid.resolution, grid.origin_y + 20.5 * grid.resolution
    for params, through in ((lidar, True), (COSTMAP, False)):
        cm = build_costmap(grid, None, start, params=params)
        times = TravelTimes(cm, cm.cell(*start))
        beyond = cm.cell(start[0] + 3.0, start[1])  # 60 cells on, past the speck
        assert np.isfinite(times.seconds[beyond]) == through
    # The far end stays unknown for both: it is no speck (it touches the window's edge).
    cm = build_costmap(grid, None, start, params=lidar)
    assert not cm.traversable[cm.cell(grid.origin_x + 79.5 * grid.resolution, start[1])]


def bent_corridor() -> OccupancyGrid:
    """A 6.4 m map, all seen but the far leg of an L-shaped corridor in the north-west.

    The corridor goes north from the hall and turns west; its west leg can be looked
    into only from the small bend, which a coarse candidate lattice steps over.
    """
    data = np.zeros((128, 128), dtype=np.int8)
    data[[0, -1], :] = 100
    data[:, [0, -1]] = 100
    data[115:, :] = 100  # solid north strip
    data[80:104, 60:63] = 100  # west wall of the north-going leg
    data[101:104, :63] = 100  # south wall of the west leg
    data[80:115, 74:77] = 100  # east wall
    data[104:115, 1:56] = -1  # the west leg, unseen: 1.5 m²
    return OccupancyGrid(0.0, 0.05, -3.2, -3.2, data)


def best_gain(grid, robot_xy, params) -> float:
    cm = build_costmap(grid, None, robot_xy, params=COSTMAP)
    times = TravelTimes(cm, cm.cell(*robot_xy))
    return max((v.gain for v in rank_viewpoints(grid, cm, times, 0.0, params)), default=0.0)


def test_frontier_anchors_find_the_view_into_a_bent_corridor():
    grid = bent_corridor()
    assert best_gain(grid, (2.0, -2.0), VIEWS) > 1.0
    # The lattice alone (no anchors) finds no view at all: the arena would be "done".
    assert best_gain(grid, (2.0, -2.0), replace(VIEWS, max_anchors=0)) == 0.0


def test_views_keep_clear_of_unknown_cells_but_the_robot_may_look_from_where_it_is():
    grid = bent_corridor()
    start = (-0.15, 2.05)  # in the bend, near the unseen leg
    cm = build_costmap(grid, None, start, params=COSTMAP)
    times = TravelTimes(cm, cm.cell(*start))
    params = replace(VIEWS, unknown_clearance=0.5)
    rows, cols = candidate_cells(cm, times, params)
    assert (rows[0], cols[0]) == times.start
    assert cm.to_unknown[times.start] < params.unknown_clearance
    assert np.all(cm.to_unknown[rows[1:], cols[1:]] > params.unknown_clearance)


def test_no_driving_ahead_while_a_mapped_obstacle_is_in_the_swept_strip():
    data = np.zeros((60, 60), dtype=np.int8)
    data[30, :] = 100  # a wall along y = 0.025
    controller = Frontier()
    controller._costmap = build_costmap(grid_of(data), params=COSTMAP)
    y = 0.025 - 0.26  # the robot centre 0.26 m from the wall cells
    assert controller._blocked_ahead(0.0, y, math.pi / 2)  # facing it
    assert controller._blocked_ahead(0.0, y, math.pi / 2 - 0.8)  # at 46° to it
    assert not controller._blocked_ahead(0.0, y, 0.0)  # along it
    assert not controller._blocked_ahead(0.0, y, -math.pi / 2)  # away from it
    assert not controller._blocked_ahead(0.0, y - 0.1, math.pi / 2)  # 0.36 m away


# -- another robot -----------------------------------------------------------------------------

# Not a TurtleBot 2: a wider base, the scan at its centre and reaching 6 m.
WIDER = replace(TURTLEBOT2, name="wider", base=replace(TURTLEBOT2.base, radius=0.25),
                scan=replace(TURTLEBOT2.scan, offset_x=0.0, range_max=6.0))


def wall_scan(robot, depth: float) -> LaserScan:
    """A scan of ``robot`` facing a flat wall ``depth`` m ahead of its sensor."""
    s = robot.scan
    angles = s.angle_min + np.arange(s.beams) * s.angle_increment
    return LaserScan(0.0, s.angle_min, s.angle_max, s.angle_increment, s.range_min,
                     s.range_max, depth / np.cos(angles))


@pytest.mark.parametrize("robot", [TURTLEBOT2, WIDER], ids=["turtlebot2", "wider"])
def test_the_run_s_robot_reaches_the_costmap_the_bumps_the_planners_and_the_mappers(robot):
    radius, scan = robot.base.radius, robot.scan
    controller = Frontier()
    controller.reset(ControllerInfo(0, DEFAULT_CONTEST.rules, robot, "scan"))
    # the costmap's inflation: the base radius plus the margin, and no more
    data = np.zeros((60, 60), dtype=np.int8)
    data[30, :] = 100
    obs = Observation(0.0, None, BumperStates(center=True), Odometry(0.0, 0.0, -0.7, 0.0),
                      grid_of(data))
    cm, _, _ = controller._plan(obs)
    inflation = radius + INFLATION_MARGIN_M
    assert not cm.traversable[cm.clearance <= inflation].any()
    assert cm.traversable[(cm.clearance > inflation) & (cm.clearance < 1.0)].all()
    # a bump's contact point: the base radius plus the margin ahead
    controller._remember_bump(obs)
    contact = controller._last_bump[1]
    assert contact == pytest.approx((radius + BUMP_RADIUS_MARGIN_M, -0.7))
    # the planners count the unknown out to the scan's range, in its field of view
    data = np.zeros((300, 300), dtype=np.int8)
    data[:, 150:] = -1  # unknown from 1 m ahead on
    data[[0, -1], :] = 100
    data[:, [0, -1]] = 100
    grid = grid_of(data)
    views = controller.params.viewpoints
    face = fov_gains(ray_gains(grid, [-1.0], [0.0], min_range=views.scan_range_min,
                               max_range=views.scan_range_max), views.scan_fov)
    assert face.max() == pytest.approx(0.5 * (scan.range_max**2 - 1.0) * scan.fov, rel=0.15)
    cm = build_costmap(grid, None, (-1.0, 0.0), params=controller.params.costmap)
    times = TravelTimes(cm, cm.cell(-1.0, 0.0))
    shorter = replace(views, scan_range_max=scan.range_max - 1.0)
    assert (rank_viewpoints(grid, cm, times, 0.0, views)[0].gain
            > rank_viewpoints(grid, cm, times, 0.0, shorter)[0].gain)
    # the mappers place the beams from the sensor's mounting on the base
    for name in ("odometry", "gmapping", "gmapping-plus-fast"):
        mapper = make_mapper(name, robot=robot)
        mapper.update(wall_scan(robot, 2.02), Odometry(0.0, 0.0, 0.0, 0.0), BumperStates())
        g = mapper.grid()
        _, cols = np.nonzero(g.data == OccupancyGrid.OCCUPIED)
        wall_x = g.origin_x + (cols + 0.5) * g.resolution
        assert len(cols) and np.all(np.abs(wall_x - (scan.offset_x + 2.02)) < g.resolution / 2)


# -- explore_lite's failures --------------------------------------------------------------------


def test_does_not_chase_a_frontier_behind_a_gap_narrower_than_the_robot(rooms):
    box, walls, explore = rooms.box, rooms.walls, rooms.explore
    # A divider at x = 1 with a 0.3 m gap (the robot is 0.356 m wide); space behind it.
    divider = (box(1.0, 1.575, 0.16, 2.85), box(1.0, -1.575, 0.16, 2.85))
    world = World((*walls(), *divider), Pose2D(-1.5, 0.5, 0.0), name="narrow gap")
    record, frames, controller = explore(world, 300.0)
    assert all(f.truth.x < 1.0 for f in frames)  # never squeezed into the gap
    assert record.metrics["visible_collisions"] == 0
    assert_finished_and_still(frames, controller)


def test_explores_what_is_behind_a_narrow_field_of_view_start(rooms):
    walls, explore = rooms.walls, rooms.explore
    # Facing a wall 0.6 m ahead, the whole arena behind the robot.
    world = World((*walls(),), Pose2D(2.3, 0.0, 0.0), name="facing the wall")
    record, frames, controller = explore(world, 200.0)
    assert record.metrics["coverage"] > 0.99
    assert_finished_and_still(frames, controller)


class GoalLog:
    """A run observer recording (time, goal position, controller state) at every step."""

    def __init__(self, controller):
        self.controller = controller
        self.goals = []

    def on_start(self, config):
        pass

    def on_end(self, record):
        pass

    def on_step(self, frame):
        g = self.controller.goal
        self.goals.append((frame.time, None if g is None else (g.x, g.y),
                           self.controller.state))


def test_goal_does_not_flip_flop_between_two_equal_frontiers(rooms):
    box, walls = rooms.box, rooms.walls
    # Two identical rooms left and right of a central hall, entered through doors.
    side_walls = (box(-1.5, 1.5, 0.16, 3.0), box(-1.5, -1.9, 0.16, 2.2),
                  box(1.5, 1.5, 0.16, 3.0), box(1.5, -1.9, 0.16, 2.2))
    world = World((*walls(), *side_walls), Pose2D(0.0, -2.0, math.pi / 2), name="twins")
    controller = Frontier()
    log = GoalLog(controller)
    record = play(world, controller, time_limit_s=300.0, observers=[log]).record
    # Goal changes made while still travelling to the previous goal, to one far away:
    abandoned = []
    for (_, g0, s0), (_, g1, _) in zip(log.goals, log.goals[1:], strict=False):
        if s0 is State.TRAVEL and g0 and g1 and math.dist(g0, g1) > 1.5:
            abandoned.append((g0, g1))
    # ... never back to a goal given up before (A -> B -> A).
    back = [(a, b) for k, (a, b) in enumerate(abandoned)
            if any(math.dist(b, a0) < 0.5 for a0, _ in abandoned[:k])]
    assert not back, f"goal flip-flopped: {back}"
    assert len(abandoned) <= 3
    assert record.metrics["coverage"] > 0.97


def test_low_wall_across_a_passage_is_bumped_marked_and_planned_around(rooms):
    box, walls, explore = rooms.box, rooms.walls, rooms.explore
    # A tall divider at x = 0 with two doors; a low brick wall closes the upper one. Behind
    # it, a second wall at x = 1.2 hides the far strip, which can only be seen from inside.
    divider = (box(0.0, 2.4, 0.16, 1.2), box(0.0, 0.0, 0.16, 2.4), box(0.0, -2.4, 0.16, 1.2))
    hiding = (box(1.2, -0.4, 0.16, 5.2),)
    brick = box(0.0, 1.5, 0.2, 0.6, h=0.2, name="brick")
    world = World((*walls(), *divider, *hiding, brick), Pose2D(-1.8, 1.5, 0.0),
                  name="low door")
    record, frames, controller = explore(world, 600.0)
    m = record.metrics
    assert 1 <= m["invisible_bumps"] <= 3
    assert any(f.truth.x > 0.3 for f in frames)  # went through, by the open door
    assert m["coverage"] > 0.97
    assert_finished_and_still(frames, controller)


# -- the state machine's per-state data --------------------------------------------------------


def observe(data: np.ndarray, x: float, y: float, t: float, bumpers=None) -> Observation:
    grid = OccupancyGrid(t, 0.05, -0.05 * data.shape[1] / 2, -0.05 * data.shape[0] / 2, data,
                         "map")
    return Observation(t, None, bumpers or BumperStates(), Odometry(t, x, y, 0.0), grid,
                       Pose2D(x, y, 0.0))


def hall_with_unseen_end() -> np.ndarray:
    """A seen 3 x 6 m hall, its east third unseen beyond a wide opening."""
    data = np.zeros((60, 120), dtype=np.int8)
    data[[0, -1], :] = 100
    data[:, [0, -1]] = 100
    data[:, 80] = 100
    data[20:40, 80] = 0
    data[1:-1, 81:-1] = -1
    return data


def test_each_state_holds_its_own_data():
    """Entering a state makes its data; the data leaves with the state, while what the
    states share (the goal, the bumps, PLAN's counts) stays with the explorer."""
    controller = Frontier()
    assert controller.state is State.SCOUT and isinstance(controller._data, ScoutData)
    plan_data = controller._plan_data
    controller._started = True
    controller.spins.append((-1.0, 0.0))  # it has looked from here
    controller._enter(State.PLAN, 20.0)
    controller.step(observe(hall_with_unseen_end(), -1.0, 0.0, 20.0))
    assert controller.state is State.TRAVEL
    travel = controller._data
    assert isinstance(travel, TravelData) and travel.margins is Margins.FULL
    assert controller._tier == "full"
    assert travel.goal_since == travel.progress_at == 20.0
    assert travel.next_replan == 20.0 + controller.params.replan_period_s
    assert travel.best_remaining == controller.goal.travel_s > 0
    goal = controller.goal
    # a bump: BACKOFF holds nothing of its own; the goal and the bump wall stay
    controller.step(observe(hall_with_unseen_end(), -1.0, 0.0, 20.5,
                            BumperStates(center=True)))
    assert controller.state is State.BACKOFF and controller._data is None
    assert controller.goal is goal and len(controller.bumps) == BUMP_WALL_POINTS
    assert controller._plan_data is plan_data


def test_a_look_counts_what_it_reveals_from_its_own_start():
    data = hall_with_unseen_end()
    data[:, 80:-1] = 100  # nothing left to see ...
    controller = Frontier()
    controller._started = True
    controller._enter(State.PLAN, 20.0)
    controller.step(observe(data, -1.0, 0.0, 20.0))  # ... but not looked from here yet
    assert controller.state is State.LOOK and controller.goal.spin
    look = controller._data
    assert isinstance(look, LookData)
    assert look.known == np.count_nonzero(data != OccupancyGrid.UNKNOWN)
    assert look.turn.spun == 0.0 and not look.turn.done


def _ray_gains_by_definition(grid, x, y, min_range, max_range, n_rays=72, step=0.1,
                             beyond_known=1.0):
    """ray_gains as its docstring says it, one sample at a time: a ray stops at the first
    cell within one cell of an occupied one (or off the grid); each unknown sample
    within ``beyond_known`` of the known map's bounding box counts r dr dtheta."""
    data, res = grid.data, grid.resolution
    h, w = data.shape
    occupied = ndimage.binary_dilation(data == 100, structure=np.ones((3, 3), bool))
    known = np.argwhere(data != -1)
    m = int(beyond_known / res)
    lo, hi = known.min(axis=0) - m, known.max(axis=0) + m
    out = np.zeros((len(x), n_rays))
    for k, (px, py) in enumerate(zip(x, y, strict=True)):
        i0 = int(math.floor((py - grid.origin_y) / res))
        j0 = int(math.floor((px - grid.origin_x) / res))
        for ray in range(n_rays):
            theta = ray * 2 * math.pi / n_rays
            for r in np.arange(step, max_range + 1e-9, step):
                i = i0 + int(np.round(math.sin(theta) * r / res))
                j = j0 + int(np.round(math.cos(theta) * r / res))
                if not (0 <= i < h and 0 <= j < w) or occupied[i, j]:
                    break
                inside = lo[0] <= i <= hi[0] and lo[1] <= j <= hi[1]
                if data[i, j] == -1 and inside and r >= min_range:
                    out[k, ray] += r * step * 2 * math.pi / n_rays
    return out


def test_ray_gains_follow_their_definition():
    rng = np.random.default_rng(5)
    for _ in range(4):
        data = np.full((90, 70), -1, dtype=np.int8)
        data[20:60, 15:50] = 0
        data[rng.integers(0, 90, 40), rng.integers(0, 70, 40)] = 100
        g = grid_of(data)
        x = g.origin_x + rng.uniform(0.8, 2.4, 6)
        y = g.origin_y + rng.uniform(1.1, 2.9, 6)
        fast = ray_gains(g, x, y, min_range=0.45, max_range=4.0)
        assert fast.sum() > 1.0 and (fast == 0).any()  # rays that see, and rays blocked
        assert np.allclose(fast, _ray_gains_by_definition(g, x, y, 0.45, 4.0), atol=1e-12)
