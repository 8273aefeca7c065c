"""Team 7's controller: the state machine on synthetic data, then in small arenas."""

import math

import numpy as np
import pytest

from turtlescout import play
from turtlescout import turtlebot2 as tb
from turtlescout.msgs import BumperStates, LaserScan, Observation, Odometry
from turtlescout.robot.controllers.base import ControllerInfo
from turtlescout.robot.controllers.team7 import (
    State,
    Team7,
    Team7Params,
    TurnMemory,
    centring_turn,
    is_backward,
    select_direction,
    sort_angles,
)
from turtlescout.world.model import Pose2D, World
from turtlescout.world.shapes import signed_distance

# -- synthetic messages -------------------------------------------------------------------


def scan(ranges=2.0) -> LaserScan:
    r = np.broadcast_to(np.asarray(ranges, dtype=float), (tb.SCAN_BEAMS,)).copy()
    return LaserScan(0.0, tb.SCAN_ANGLE_MIN, tb.SCAN_ANGLE_MAX, tb.SCAN_ANGLE_INCREMENT,
                     tb.SCAN_RANGE_MIN, tb.SCAN_RANGE_MAX, r)


def obs(t=1.0, ranges=2.0, yaw=0.0, x=0.0, y=0.0, **bumpers) -> Observation:
    return Observation(time=t, scan=scan(ranges), bumpers=BumperStates(**bumpers),
                       odom=Odometry(t, x, y, yaw))


def controller(seed=0, **params) -> Team7:
    c = Team7(Team7Params(**params))
    c.reset(ControllerInfo(seed=seed, time_limit_s=900.0))
    return c


# -- sorting angles and the backward rule ----------------------------------------------------


def test_sorting_one_direction_merges_close_maxima_keeping_the_farthest():
    assert sort_angles([(0.0, 2.0), (0.3, 3.0), (0.6, 2.5)], 0.72, 3) == [(0.3, 3.0)]


def test_sorting_two_and_three_directions():
    two = sort_angles([(0.0, 2.0), (0.2, 2.2), (2.0, 4.0)], 0.72, 3)
    assert two == [(0.2, 2.2), (2.0, 4.0)]
    three = sort_angles([(0.0, 2.0), (2.0, 4.0), (-2.0, 3.0)], 0.72, 3)
    assert three == [(0.0, 2.0), (2.0, 4.0), (-2.0, 3.0)]


def test_sorting_keeps_the_first_three_of_more():
    maxima = [(0.0, 1.0), (1.0, 5.0), (2.0, 2.0), (3.0, 4.0), (-1.5, 3.0)]
    assert sort_angles(maxima, 0.72, 3) == [(0.0, 1.0), (1.0, 5.0), (2.0, 2.0)]


def test_sorting_merges_across_the_wrap_around():
    # yaw 3.0 and -3.0 are 0.28 rad apart across ±π
    assert sort_angles([(-3.0, 2.0), (0.0, 1.0), (3.0, 4.0)], 0.72, 3) == [(3.0, 4.0), (0.0, 1.0)]


def test_backward_rule():
    assert is_backward(math.pi, 0.0, 0.8)
    assert is_backward(-math.pi + 0.7, 0.0, 0.8)
    assert not is_backward(math.pi - 0.9, 0.0, 0.8)
    assert is_backward(0.1, math.pi, 0.8)


def test_angle_selection_by_number_of_directions():
    rng = np.random.default_rng(0)
    assert select_direction([], 0.0, 0.8, rng) is None
    assert select_direction([(math.pi, 3.0)], 0.0, 0.8, rng) == math.pi  # dead end: go back
    assert select_direction([(math.pi, 5.0), (1.5, 2.0)], 0.0, 0.8, rng) == 1.5
    picks = {select_direction([(1.5, 2.0), (math.pi, 4.0), (-1.5, 3.0)], 0.0, 0.8, rng)
             for _ in range(50)}
    assert picks == {1.5, -1.5}  # random among those not backward
    more = sort_angles([(0.5, 2.0), (2.0, 3.0), (-2.0, 4.0), (3.1, 5.0)], 0.72, 3)
    assert len(more) == 3


# -- P-control --------------------------------------------------------------------------------


def test_centring_turns_toward_the_side_with_more_room():
    r = np.full(tb.SCAN_BEAMS, 2.0)
    r[: tb.SCAN_BEAMS // 2] = 1.0  # right side nearer
    assert centring_turn(scan(r), Team7Params()) == pytest.approx(0.3)  # turn left
    assert centring_turn(scan(r[::-1]), Team7Params()) == pytest.approx(-0.3)
    r[: tb.SCAN_BEAMS // 2] = 0.0001
    assert centring_turn(scan(r), Team7Params()) == pytest.approx(math.pi / 6)  # clamped


def test_edge_beams_are_ignored():
    r = np.full(tb.SCAN_BEAMS, 2.0)
    r[:20] = 0.5
    assert centring_turn(scan(r), Team7Params()) == 0.0


# -- bumper reactions ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("bumper", "state", "steps", "turn"),
    [("center", State.ESCAPE_FRONT, 14, math.pi / 6), ("left", State.ESCAPE_LEFT, 10, -math.pi / 6),
     ("right", State.ESCAPE_RIGHT, 10, math.pi / 6)],
)
def test_bumper_escapes(bumper, state, steps, turn):
    c = controller()
    cmds = [c.step(obs(t=1.0, **{bumper: True}))]
    assert c.state is state
    for k in range(1, 30):
        cmds.append(c.step(obs(t=1.0 + 0.1 * k)))
        if c.state is not state:
            break
    escape = [(cmd.linear_x, cmd.angular_z) for cmd in cmds[:steps]]
    assert escape == [(-0.05, pytest.approx(turn))] * steps
    after = State.IDENTIFY if bumper == "center" else State.FORWARD
    assert c.state is after and len(cmds) == steps + 1


# -- Bernoulli sides and position memory ----------------------------------------------------


def test_bernoulli_sides_are_deterministic_per_seed():
    a = [controller(seed=3).draw_side() for _ in range(1)]
    c1, c2, c3 = controller(seed=3), controller(seed=3), controller(seed=4)
    s1 = [c1.draw_side() for _ in range(200)]
    assert s1 == [c2.draw_side() for _ in range(200)]
    assert s1 != [c3.draw_side() for _ in range(200)]
    assert a[0] == s1[0]
    many = [c1.draw_side() for _ in range(4000)]
    assert np.mean(many) == pytest.approx(0.55, abs=0.03)


def test_position_memory_flips_the_side_at_a_repeated_place():
    m = TurnMemory(radius=0.2, size=20)
    assert m.side(1.0, 1.0, drawn_left=True) is True
    assert m.side(1.1, 1.05, drawn_left=True) is False  # same place, same draw: flipped
    assert m.side(3.0, 3.0, drawn_left=True) is True  # elsewhere: as drawn
    assert m.side(1.05, 0.95, drawn_left=False) is True  # differs from the stored: kept


def test_position_memory_is_cleared_when_full():
    m = TurnMemory(radius=0.2, size=3)
    for k in range(3):
        m.side(float(k), 0.0, True)
    assert len(m.entries) == 3
    assert m.side(0.0, 0.05, True) is True  # cleared first: no flip from the old entry
    assert len(m.entries) == 1


def test_obstacle_ahead_starts_direction_identification(run):
    c = controller()
    c.step(obs(t=1.0))
    assert c.state is State.FORWARD
    near = np.full(tb.SCAN_BEAMS, 3.0)
    near[300:340] = 0.5
    cmd = c.step(obs(t=1.1, ranges=near))
    assert c.state is State.IDENTIFY and cmd.linear_x == 0.0
    assert abs(cmd.angular_z) == pytest.approx(math.pi / 8)
    c2 = controller()
    c2.step(obs(t=1.1, ranges=np.nan))  # too near to see at all
    assert c2.state is State.IDENTIFY


# -- in small arenas ----------------------------------------------------------------------------




@pytest.fixture
def run(rooms):
    """Play ``world`` with a Team7 of ``params``: the record and every frame."""

    def run(world, seconds, **params):
        rec = rooms.Recorder()
        record = play(world, Team7(Team7Params(**params)), time_limit_s=seconds,
                      odometry_noise="none", observers=[rec]).record
        return record, rec.frames

    return run


def test_corridor_centring(rooms, run):
    box = rooms.box
    # A 1.0 m wide corridor along x, open ahead; start 4 cm off the centre line.
    corridor = World((box(2.0, 0.58, 8.0, 0.16), box(2.0, -0.58, 8.0, 0.16)),
                     Pose2D(-1.5, 0.04, 0.0), name="corridor")
    _, frames = run(corridor, 40.0, scout_period_s=1e9)
    xs = np.array([f.truth.x for f in frames])
    ys = np.array([f.truth.y for f in frames])
    stretch = (xs > -1.0) & (xs < 1.0)
    assert xs.max() > 1.0  # it drove the 2 m
    assert np.abs(ys[stretch]).max() < 0.05
    assert all(f.controller_status == "forward" for f in frames if -1.0 < f.truth.x < 1.0)


def test_scouting_spin_totals_two_pi(rooms, run):
    walls = rooms.walls
    room = World(walls(), Pose2D(-1.5, 0.0, 0.0), name="room")
    _, frames = run(room, 40.0, scout_period_s=2.0)
    status = [f.controller_status for f in frames]
    first = status.index(State.SCOUT.value)
    last = first
    while status[last + 1] == State.SCOUT.value:
        last += 1
    # true yaw from the step that started the spin to the one after it ended (the pause)
    yaws = np.unwrap([f.truth.yaw for f in frames[first - 1: last + 2]])
    assert status[last + 1] == State.PAUSE.value
    assert yaws[-1] - yaws[0] == pytest.approx(2 * math.pi, abs=0.1)


def test_dead_end_leaves_the_way_it_came(rooms, run):
    box, walls = rooms.box, rooms.walls
    # A 1.2 m wide dead-end corridor in a room, closed at x = 1.5; the robot drives in.
    dead_end = World((box(0.0, 0.68, 3.0, 0.16), box(0.0, -0.68, 3.0, 0.16),
                      box(1.6, 0.0, 0.2, 1.5), *walls()),
                     Pose2D(-0.5, 0.0, 0.0), name="dead-end")
    _, frames = run(dead_end, 120.0, scout_period_s=1e9)
    statuses = [f.controller_status for f in frames]
    assert "turn: 1 open directions" in statuses
    out = next(f.truth for f in frames if f.truth.x < -1.0)  # back out past its start
    assert abs(math.remainder(out.yaw - math.pi, math.tau)) < 0.5


def test_frees_itself_from_a_low_wall_within_15_s(rooms, run):
    box, walls = rooms.box, rooms.walls
    brick = box(0.0, 0.0, 0.2, 2.0, h=0.2, name="brick")
    room = World((*walls(), brick), Pose2D(-1.0, 0.0, 0.0), name="low wall")
    record, frames = run(room, 40.0, scout_period_s=1e9)
    first_bump = record.referee.bumps[0]
    assert not first_bump.visible
    window = [f for f in frames if first_bump.time < f.time <= first_bump.time + 15.0]
    # free: out of contact, bumpers released, body edge at least 5 cm from the brick
    free = [f for f in window if not f.truth.contacts and not f.observation.bumpers.any
            and signed_distance(brick, f.truth.x, f.truth.y) - tb.BASE_RADIUS > 0.05]
    assert free, "still stuck at the low wall 15 s after the bump"
