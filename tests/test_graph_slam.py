"""The ``graph`` mapper: pose-graph SLAM with loop closure (slam_toolbox's manner)."""

import math
from dataclasses import replace

import numpy as np
import pytest
from factories import box, room

from turtlescout import play
from turtlescout.descriptions import TURTLEBOT2, TURTLEBOT4, RobotDescription
from turtlescout.geometry import Pose2D
from turtlescout.msgs import BumperStates, LaserScan, Odometry
from turtlescout.robot.mapping.base import make_mapper
from turtlescout.robot.mapping.graph_slam import GraphSlamMapper, GraphSlamParams, _chains
from turtlescout.sim.segment_scan import MATCHER_ROOM, box_segments, segment_scan

# A square corridor 0.9 m wide between a 6 m room and a 4.2 m block: 20.4 m round its
# middle line.
RING = tuple(box_segments(0.0, 0.0, 6.0, 6.0) + box_segments(0.0, 0.0, 4.2, 4.2))
MIDDLE = 2.55


def ring_path(step: float = 0.05, turn: float = 0.05) -> list[Pose2D]:
    """Once round the ring's middle line (turning on the spot at the corners), from the
    left side's lower part to 1.5 m past the start."""
    c = MIDDLE
    legs = [((-c, -1.5), (-c, c), math.pi / 2), ((-c, c), (c, c), 0.0),
            ((c, c), (c, -c), -math.pi / 2), ((c, -c), (-c, -c), math.pi),
            ((-c, -c), (-c, 0.0), math.pi / 2)]
    poses, yaw = [], math.pi / 2
    for (x0, y0), (x1, y1), heading in legs:
        while abs(gap := math.remainder(heading - yaw, 2 * math.pi)) > 1e-9:
            yaw += max(-turn, min(turn, gap))
            poses.append(Pose2D(x0, y0, yaw))
        n = round(math.hypot(x1 - x0, y1 - y0) / step)
        poses += [Pose2D(x0 + (x1 - x0) * k / n, y0 + (y1 - y0) * k / n, heading)
                  for k in range(n + 1)]
    return poses


def drive(mapper: GraphSlamMapper, robot: RobotDescription, path: list[Pose2D], segments,
          seed: int = 0) -> Pose2D:
    """Feed ``mapper`` the scans along ``path`` (0.01 m range noise) and an odometry with
    the ``high`` profile's errors: distances and turns 2 % long, a steady 0.026 rad
    per metre turn (the wheels' mismatch), and noise on every turn. The odometry's last
    pose, in the world."""
    rng = np.random.default_rng(seed)
    start = path[0]
    odo, prev = start, start
    for k, truth in enumerate(path):
        rel = prev.relative(truth)
        d = math.hypot(rel.x, rel.y)
        odo = odo.compose(Pose2D(1.02 * rel.x, 1.02 * rel.y,
                                 1.02 * rel.yaw + 0.026 * d + rng.normal(0.0, 0.002)))
        prev = truth
        t = 0.6 * k
        scan = segment_scan(truth.as_tuple(), segments, stamp=t, spec=robot.scan)
        ranges = scan.ranges + rng.normal(0.0, 0.01, scan.ranges.shape)
        scan = LaserScan(t, scan.angle_min, scan.angle_max, scan.angle_increment,
                         scan.range_min, scan.range_max, ranges, scan.frame_id)
        here = start.relative(odo)  # the odom frame starts at the start pose
        mapper.update(scan, Odometry(t, here.x, here.y, here.yaw), BumperStates())
    return odo


def in_world(mapper: GraphSlamMapper, start: Pose2D) -> Pose2D:
    pose = mapper.pose()
    assert pose is not None
    return start.compose(pose)


def test_it_is_a_built_in_mapper_named_after_its_profile():
    mapper = make_mapper("graph", 0, robot=TURTLEBOT4)
    assert isinstance(mapper, GraphSlamMapper)
    assert mapper.name == "graph" and mapper.profile == "slam-toolbox"
    assert mapper.pose() is None and mapper.loop_closures == 0
    assert mapper.params.resolution == 0.05 and mapper.params.max_laser_range == 12.0
    assert mapper.params.matcher.search_half_width == 0.25  # a 0.5 m window
    assert mapper.params.loop_match_minimum_chain_size == 10


def test_chains_are_runs_of_consecutive_nodes():
    parts = _chains(np.array([1, 2, 3, 7, 8, 12]))
    assert [p.tolist() for p in parts] == [[1, 2, 3], [7, 8], [12]]
    assert _chains(np.array([], dtype=int)) == []


@pytest.mark.parametrize("robot", [TURTLEBOT4, TURTLEBOT2], ids=lambda r: r.name)
def test_a_turn_on_the_spot_keeps_its_heading(robot):
    """A full turn in a furnished room on exact odometry. The Kinect's 60° scan turns
    into unseen ground at every step: matched against all of the local map, the smear
    round the map's edge drags the match back (0.38 rad lost here); matching only the
    points the map could have seen keeps the heading (0.08 rad at worst, from about 50
    points a scan). The lidar's is exact."""
    path = [Pose2D(0.0, 0.0, 0.105 * k) for k in range(61)]
    mapper = GraphSlamMapper(robot=robot)
    for k, truth in enumerate(path):
        t = 0.6 * k
        mapper.update(segment_scan(truth.as_tuple(), MATCHER_ROOM, stamp=t, spec=robot.scan),
                      Odometry(t, truth.x, truth.y, truth.yaw), BumperStates())
        est = mapper.pose()
        assert est is not None
        assert math.hypot(est.x, est.y) < 0.05, k
        assert abs(math.remainder(est.yaw - truth.yaw, 2 * math.pi)) < 0.1, k
    assert mapper.stats.nodes == 61 and mapper.stats.poor_matches == 0


@pytest.mark.parametrize("robot", [TURTLEBOT4, TURTLEBOT2], ids=lambda r: r.name)
def test_it_closes_a_20_m_corridor_loop_on_high_odometry_noise(robot):
    """Once round the ring with the high profile's odometry (1.3 m off at the end): the
    graph closes the loop, an edge from the end back to the start's chain, and the
    poses on both sides agree within 5 cm."""
    path = ring_path()
    mapper = GraphSlamMapper(robot=robot)
    odo = drive(mapper, robot, path, RING)
    end = path[-1]
    assert math.hypot(odo.x - end.x, odo.y - end.y) > 1.0  # what the odometry alone says
    loops = mapper.graph.loop_edges()
    assert mapper.loop_closures == len(loops) >= 1
    first = len(path) // 4  # nodes of the first leg: the start's chain
    assert any(e.i < first and e.j > len(mapper.graph) - first for e in loops)
    est = in_world(mapper, path[0])
    assert math.hypot(est.x - end.x, est.y - end.y) < 0.05
    # Both sides of the loop: the start's node and the last, against the truth.
    poses = mapper.graph.poses
    rel = Pose2D(*poses[0]).relative(Pose2D(*poses[-1]))
    true_rel = path[0].relative(path[round(mapper.scans[-1].stamp / 0.6)])
    assert math.hypot(rel.x - true_rel.x, rel.y - true_rel.y) < 0.05
    assert abs(math.remainder(rel.yaw - true_rel.yaw, 2 * math.pi)) < 0.02


def test_without_loop_closing_the_narrow_scan_drifts_round_the_ring():
    """The same drive with loop closing off: the Kinect's matches alone drift, which is
    what the closure above removes."""
    path = ring_path()
    mapper = GraphSlamMapper(replace(GraphSlamParams(), do_loop_closing=False),
                             robot=TURTLEBOT2)
    drive(mapper, TURTLEBOT2, path, RING)
    est = in_world(mapper, path[0])
    assert mapper.loop_closures == 0
    assert math.hypot(est.x - path[-1].x, est.y - path[-1].y) > 0.2


def test_an_aliased_corridor_match_closes_no_loop():
    """A straight corridor seen by the Kinect looks alike all along: an old chain
    further down it matches anywhere along the corridor, loosely, and is refused."""
    corridor = (0.0, -0.45, 12.0, -0.45), (0.0, 0.45, 12.0, 0.45)
    there = [Pose2D(1.0 + 0.05 * k, 0.0, 0.0) for k in range(120)]
    back = [Pose2D(7.0, 0.0, math.pi - 0.05 * k) for k in range(63)]  # turn round
    path = there + back + [Pose2D(7.0 - 0.05 * k, 0.0, -math.pi) for k in range(1, 130)]
    mapper = GraphSlamMapper(robot=TURTLEBOT2)
    drive(mapper, TURTLEBOT2, path, corridor)
    assert mapper.stats.loop_candidates > 0 and mapper.loop_closures == 0


def test_it_maps_a_room_in_a_contest():
    world = room(box(0.5, 0.8, 1.1, 1.4), box(-1.5, -1.0, -1.0, -0.2),
                 box(1.2, -1.6, 1.8, -1.2))
    result = play(world, "frontier", "graph", contest="mie443-2026", time_limit_s=150,
                  odometry_noise="realistic")
    m = result.metrics
    assert m["status"] == "completed" and m["mapper"] == "graph"
    assert m["mapper_profile"] == "slam-toolbox" and isinstance(m["loop_closures"], int)
    assert m["map_accuracy"] > 0.98 and m["pose_rmse_m"] < 0.08
    assert m["coverage"] > 0.95
