"""The referee judges speed, contacts and the time limit from ground truth."""

import math
from dataclasses import replace

import pytest
from factories import room as square_room

from turtlescout import play
from turtlescout.contest.referee import Referee
from turtlescout.descriptions import TURTLEBOT2
from turtlescout.msgs import Twist
from turtlescout.rulebook import DEFAULT_CONTEST
from turtlescout.sim.simulator import Contact, TruthState
from turtlescout.world.model import Obstacle, Pose2D, World

RULES = DEFAULT_CONTEST.rules

DT = 0.05


ORIGIN = Pose2D(0.0, 0.0, 0.0)


def room(*extra: Obstacle, start: Pose2D = ORIGIN) -> World:
    return square_room(*extra, half=2.925, start=start)

def drive(referee: Referee, t0: float, seconds: float, x0: float, y: float, v: float,
          contacts=()) -> float:
    """Feed samples of a straight drive along +x; returns the end time."""
    n = round(seconds / DT)
    for k in range(1, n + 1):
        t = t0 + k * DT
        referee.observe([TruthState(t, x0 + v * k * DT, y, 0.0, v, 0.0, contacts)])
    return t0 + n * DT


def test_injected_over_speed_is_caught():
    ref = Referee(room(), RULES, TURTLEBOT2)
    t = drive(ref, 0.0, 2.0, -2.0, 0.0, 0.2)  # legal
    drive(ref, t, 2.0, -1.6, 0.0, 0.3)  # too fast for 2 s
    s = ref.summary()
    assert s["speed_violation_fast_s"] == pytest.approx(2.0, abs=0.3)
    assert s["speed_violation_s"] == pytest.approx(2.0, abs=0.3)
    assert s["max_speed_mps"] == pytest.approx(0.3, abs=1e-6)


def test_tolerance_and_configurable_thresholds():
    ref = Referee(room(), RULES, TURTLEBOT2)
    drive(ref, 0.0, 3.0, -2.0, 0.0, 0.255)
    assert ref.summary()["speed_violation_s"] == 0.0
    strict = Referee(room(), replace(RULES, max_speed=0.2), TURTLEBOT2)
    drive(strict, 0.0, 3.0, -2.0, 0.0, 0.255)
    assert strict.summary()["speed_violation_s"] > 2.5


def test_near_obstacle_speed_limit():
    # Body edge 0.2 m from the south wall's face (y = -2.925): clearance < 0.3 m.
    y_near = -2.925 + 0.178 + 0.2
    fast_near = Referee(room(), RULES, TURTLEBOT2)
    drive(fast_near, 0.0, 2.0, -2.0, y_near, 0.2)
    assert fast_near.summary()["speed_violation_near_s"] == pytest.approx(2.0, abs=0.3)
    slow_near = Referee(room(), RULES, TURTLEBOT2)
    drive(slow_near, 0.0, 2.0, -2.0, y_near, 0.1)
    assert slow_near.summary()["speed_violation_s"] == 0.0
    fast_far = Referee(room(), RULES, TURTLEBOT2)
    drive(fast_far, 0.0, 2.0, -2.0, 0.0, 0.2)
    assert fast_far.summary()["speed_violation_s"] == 0.0


def test_speed_is_smoothed_over_a_quarter_second():
    ref = Referee(room(), RULES, TURTLEBOT2)
    t = drive(ref, 0.0, 1.0, -2.0, 0.0, 0.2)
    t = drive(ref, t, DT, -1.8, 0.0, 0.5)  # a single 50 ms spike
    drive(ref, t, 1.0, -1.775, 0.0, 0.2)
    # averaged over 0.25 s the spike is (4 * 0.2 + 0.5) / 5 = 0.26 m/s
    assert ref.summary()["max_speed_mps"] == pytest.approx(0.26, abs=0.005)


def test_contact_episodes_split_visible_and_low_obstacles():
    brick = Obstacle("box", 1.0, 0.0, 0.2, size_x=0.16, size_y=1.0, name="brick")
    world = room(brick)
    ref = Referee(world, RULES, TURTLEBOT2)
    wall_touch = (Contact(2, 2.9, 0.0, 0.07),)
    brick_touch = (Contact(4, 0.92, 0.0, 0.07),)
    t = drive(ref, 0.0, 0.5, 0.0, 0.0, 0.0, brick_touch)  # one episode ...
    t = drive(ref, t, 0.1, 0.0, 0.0, 0.0)  # ... a 0.1 s gap continues it
    t = drive(ref, t, 0.5, 0.0, 0.0, 0.0, brick_touch)
    t = drive(ref, t, 1.0, 0.0, 0.0, 0.0)
    t = drive(ref, t, 0.3, 0.0, 0.0, 0.0, brick_touch)  # a second episode
    drive(ref, t, 0.3, 0.0, 0.0, 0.0, wall_touch)
    s = ref.summary()
    assert s["invisible_bumps"] == 2
    assert s["visible_collisions"] == 1


def test_motion_after_the_limit_is_recorded():
    ref = Referee(room(), replace(RULES, time_limit_s=2.0), TURTLEBOT2)
    t = drive(ref, 0.0, 2.0, -2.0, 0.0, 0.2)
    drive(ref, t, 1.0, -1.6, 0.0, 0.2)  # still moving for 1 s after the limit
    s = ref.summary()
    assert s["moved_after_limit_m"] == pytest.approx(0.2, abs=0.01)
    # path runs from the first sample (t = 0.05 s) to the limit
    assert s["path_length_m"] == pytest.approx(0.39, abs=0.005)


class FullSpeed:
    """Drives straight at the limit and never stops by itself."""

    def reset(self, info):
        pass

    def step(self, obs):
        return Twist(0.25, 0.0)


def test_runner_stops_the_robot_at_the_time_limit():
    rec = play(room(start=Pose2D(-2.0, 0.0, 0.0)), FullSpeed(), time_limit_s=6.0)
    m = rec.metrics
    assert m["status"] == "completed"
    assert m["sim_time_s"] == pytest.approx(6.0)
    assert m["path_length_m"] > 0.4
    # Commanded to zero at the limit, it brakes within a few centimetres.
    assert 0.0 < m["moved_after_limit_m"] < 0.05
    assert math.isfinite(m["max_speed_mps"])


def test_a_start_from_rest_is_judged_over_a_whole_window():
    """The first samples of a run: the robot stood still before them, so their speed is
    a 0.25 s mean too. A 0.1 m/s start near a wall whose first 50 ms overshoot to
    0.11 m/s (a wheel servo's step response) is no violation; driving on too fast is."""
    y_near = -2.925 + 0.178 + 0.1
    ref = Referee(room(), RULES, TURTLEBOT2)
    ref.observe([TruthState(DT, -2.0 + 0.0055, y_near, 0.0, 0.111, 0.0, ())])
    drive(ref, DT, 2.0, -2.0 + 0.0055, y_near, 0.1)
    s = ref.summary()
    assert s["speed_violation_s"] == 0.0 and s["max_speed_mps"] < 0.105
    late = Referee(room(), RULES, TURTLEBOT2)
    drive(late, 0.0, 2.0, -2.0, y_near, 0.13)
    assert late.summary()["speed_violation_near_s"] == pytest.approx(2.0, abs=0.3)
