"""``team7``: Team 7's hybrid reactive explorer from the MIE 443 contest-1 report.

A faithful port of the report's ideas as an explicit state machine:

* FORWARD: drive at 0.2 m/s, P-control steering toward the more open side (4.2.3);
* an obstacle in front (min range over ±12° under 0.55 m, or all NaN) starts the
  turn procedure: IDENTIFY spins 360° recording the open directions (4.2.1, Fig. 9),
  the angle selection picks one that is not backward (Fig. 10), ROTATE turns to it,
  then PAUSE for 3 s;
* every ``scout_period_s`` a SCOUT spin of 2π at π/12 rad/s, a pause, and on (4.2.2);
* bumper escapes: front reverses and turns for 14 steps then identifies, left and
  right reverse and turn away for 10 steps (4.2.4, Table 14);
* turn sides are Bernoulli(p = 0.55, left) draws from the run seed (4.2.5), flipped
  when a turn starts near a stored turn position.

Where the report's text and its code disagree, the text wins and the value is a
parameter of :class:`Team7Params`.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from turtlescout import turtlebot2 as tb
from turtlescout.geometry import wrap_angle
from turtlescout.msgs import LaserScan, Observation, Twist
from turtlescout.robot.controllers.base import ControllerInfo


@dataclass(frozen=True)
class Team7Params:
    """Every tunable of the team7 controller (report section in brackets).

    Attributes
    ----------
    linear_speed : forward speed before the governor, m/s [4.2.3].
    k_centre : P gain on (right-side min - left-side min) [4.2.3].
    max_angular : clamp of the P-control turn rate, rad/s [4.2.3].
    edge_beams : beams dropped at each scan edge for the side minima [code].
    front_half_angle : half width of the front sector, rad (±12°) [3.2.3].
    obstacle_distance : a front minimum below this starts a turn, m [code].
    identify_rate : spin rate while identifying directions, rad/s [4.2.1 / code π/8].
    open_distance : a front maximum must exceed this to count as open space, m
        [4.2.1: "maximum distance values that indicate open spaces"].
    far_reading : what an all-NaN front reads as during a spin when the last valid
        reading was beyond ``open_distance``: farther than the 5 m range, m.
    merge_angle : maxima closer than this in yaw are one direction, rad [code].
    max_directions : open directions kept [4.2.1].
    backward_tolerance : |Δyaw - π| below this is "backward", rad [code].
    rotate_rate : turn rate toward the chosen direction, rad/s [code π/6].
    heading_tolerance : the rotation ends within this of the target, rad [code].
    pause_s : pause after a turn or a scouting spin, s [4.2.2].
    left_probability : Bernoulli p of turning left [4.2.5].
    memory_radius : a turn within this of a stored one flips its side, m [code].
    memory_size : stored turn positions before the memory is cleared [code].
    scout_period_s : time between scouting spins, s [text: 60; code: 100].
    scout_rate : scouting spin rate, rad/s [code π/12].
    escape_speed : reverse speed of a bumper escape, m/s [code].
    escape_rate : turn rate of a bumper escape, rad/s [code π/6].
    front_escape_steps, side_escape_steps : control steps of the escapes [code].
    """

    linear_speed: float = 0.2
    k_centre: float = 0.3
    max_angular: float = math.pi / 6
    edge_beams: int = 20
    front_half_angle: float = math.radians(12.0)
    obstacle_distance: float = 0.55
    identify_rate: float = math.pi / 8
    open_distance: float = 1.0
    far_reading: float = 5.0
    merge_angle: float = 0.72
    max_directions: int = 3
    backward_tolerance: float = 0.8
    rotate_rate: float = math.pi / 6
    heading_tolerance: float = 0.1
    pause_s: float = 3.0
    left_probability: float = 0.55
    memory_radius: float = 0.2
    memory_size: int = 20
    scout_period_s: float = 60.0
    scout_rate: float = math.pi / 12
    escape_speed: float = 0.05
    escape_rate: float = math.pi / 6
    front_escape_steps: int = 14
    side_escape_steps: int = 10


class State(enum.Enum):
    """States of :class:`Team7` (see the module docstring); the value is the default status."""

    FORWARD = "forward"
    IDENTIFY = "identify directions"
    ROTATE = "rotate to direction"
    PAUSE = "pause"
    SCOUT = "scouting"
    ESCAPE_FRONT = "escape: front bumper"
    ESCAPE_LEFT = "escape: left bumper"
    ESCAPE_RIGHT = "escape: right bumper"
    STOPPED = "stopped"


# -- the report's algorithms, as pure functions ----------------------------------------


def side_minima(scan: LaserScan, edge_beams: int) -> tuple[float, float]:
    """(right-side min, left-side min) over the scan halves without the edge beams.

    ``ranges[0]`` is the rightmost beam. A side with no valid beam counts as open
    (``range_max``), as NaN beams are ignored.
    """
    r = scan.ranges
    half = len(r) // 2
    right, left = r[edge_beams:half], r[half: len(r) - edge_beams]

    def nanmin(a: np.ndarray) -> float:
        ok = a[np.isfinite(a)]
        return float(ok.min()) if len(ok) else scan.range_max

    return nanmin(right), nanmin(left)


def centring_turn(scan: LaserScan, p: Team7Params) -> float:
    """P-control: turn toward the side with more room, clamped."""
    right_min, left_min = side_minima(scan, p.edge_beams)
    return float(np.clip(-p.k_centre * (right_min - left_min), -p.max_angular, p.max_angular))


def front_distance(scan: LaserScan | None, half_angle: float) -> float:
    """Minimum range over the front sector; NaN where every front beam is NaN."""
    if scan is None:
        return math.nan
    front = scan.ranges[np.abs(scan.angles) <= half_angle]
    ok = front[np.isfinite(front)]
    return float(ok.min()) if len(ok) else math.nan


def sort_angles(
    maxima: list[tuple[float, float]], merge_angle: float, keep: int
) -> list[tuple[float, float]]:
    """The report's "sorting angles": merge maxima close in yaw, keep the first ``keep``.

    ``maxima`` are ``(yaw, distance)`` in the order the spin met them. Consecutive
    maxima whose yaws differ by less than ``merge_angle`` form one group, represented
    by its largest distance; the last group joins the first when they wrap around.
    """
    groups: list[list[tuple[float, float]]] = []
    for yaw, dist in maxima:
        if groups and abs(wrap_angle(yaw - groups[-1][-1][0])) < merge_angle:
            groups[-1].append((yaw, dist))
        else:
            groups.append([(yaw, dist)])
    if len(groups) > 1 and abs(wrap_angle(groups[0][0][0] - groups[-1][-1][0])) < merge_angle:
        groups[0] = groups.pop() + groups[0]
    best = [max(g, key=lambda m: m[1]) for g in groups]
    return best[:keep]


def is_backward(yaw: float, heading_before: float, tolerance: float) -> bool:
    """Whether ``yaw`` points back the way the robot came: |Δyaw - π| < tolerance."""
    return abs(abs(wrap_angle(yaw - heading_before)) - math.pi) < tolerance


def select_direction(
    directions: list[tuple[float, float]],
    heading_before: float,
    tolerance: float,
    rng: np.random.Generator,
) -> float | None:
    """The report's angle selection (Figure 10): prefer directions that are not backward.

    One direction: take it (a dead end leaves the way it came). Two: the one that is
    not backward. Three: a random one among those not backward. ``None`` if there is
    no direction at all.
    """
    if not directions:
        return None
    if len(directions) == 1:
        return directions[0][0]
    ahead = [yaw for yaw, _ in directions if not is_backward(yaw, heading_before, tolerance)]
    candidates = ahead or [yaw for yaw, _ in directions]
    if len(candidates) == 1:
        return candidates[0]
    return float(candidates[int(rng.integers(len(candidates)))])


@dataclass
class TurnMemory:
    """Recent turn positions and the side chosen there (report 4.2.5 / code)."""

    radius: float
    size: int
    entries: list[tuple[float, float, bool]] = field(default_factory=list)

    def side(self, x: float, y: float, drawn_left: bool) -> bool:
        """The side to turn at (x, y): the drawn one, or the opposite of the side chosen
        the last time a turn started within ``radius`` of here."""
        if len(self.entries) >= self.size:
            self.entries.clear()
        left = drawn_left
        for ex, ey, e_left in reversed(self.entries):
            if math.hypot(x - ex, y - ey) < self.radius:
                left = not e_left
                break
        self.entries.append((x, y, left))
        return left


# -- the controller ---------------------------------------------------------------------


class Team7:
    """Team 7's controller; see the module docstring. Parameters: :class:`Team7Params`."""

    def __init__(self, params: Team7Params | None = None):
        self.params = params or Team7Params()
        self.reset(ControllerInfo(seed=0, time_limit_s=tb.TIME_LIMIT_S))

    def reset(self, info: ControllerInfo) -> None:
        p = self.params
        self.info = info
        self.rng = np.random.default_rng(info.seed)
        self.state = State.FORWARD
        self.status = State.FORWARD.value
        self.memory = TurnMemory(p.memory_radius, p.memory_size)
        self.turn_left = True
        self._steps = 0
        self._spun = 0.0
        self._last_yaw: float | None = None
        self._heading_before = 0.0
        self._maxima: list[tuple[float, float]] = []
        self._rising = False
        self._prev_front = 0.0
        self._target = 0.0
        self._pause_until = 0.0
        self._last_scout = 0.0
        self.directions: list[tuple[float, float]] = []

    def draw_side(self) -> bool:
        """One Bernoulli(p) draw: True means turn left."""
        return bool(self.rng.random() < self.params.left_probability)

    # -- state changes
    def _enter(self, state: State, status: str | None = None) -> None:
        self.state = state
        self.status = status or state.value
        self._steps = 0

    def _start_turn(self, obs: Observation) -> None:
        """Begin the turn procedure: choose a side, then identify directions."""
        pose = obs.best_pose()
        self.turn_left = self.memory.side(pose.x, pose.y, self.draw_side())
        self._start_spin(obs, State.IDENTIFY)

    def _start_spin(self, obs: Observation, state: State) -> None:
        self._heading_before = obs.odom.yaw
        self._spun = 0.0
        self._last_yaw = obs.odom.yaw
        self._maxima = []
        self._rising = False
        self._prev_front = 0.0
        side = "left" if self.turn_left else "right"
        self._enter(state, f"{state.value} ({side})" if state is State.IDENTIFY else None)

    def step(self, obs: Observation) -> Twist:
        if obs.time >= self.info.time_limit_s:
            self._enter(State.STOPPED)
            return Twist()
        self._track_spin(obs)
        b = obs.bumpers
        if b.any and self.state not in (State.ESCAPE_FRONT, State.ESCAPE_LEFT, State.ESCAPE_RIGHT):
            if b.center:
                self._enter(State.ESCAPE_FRONT)
            elif b.left:
                self._enter(State.ESCAPE_LEFT)
            else:
                self._enter(State.ESCAPE_RIGHT)
        handler = {
            State.FORWARD: self._forward,
            State.IDENTIFY: self._identify,
            State.ROTATE: self._rotate,
            State.PAUSE: self._pause,
            State.SCOUT: self._scout,
            State.ESCAPE_FRONT: self._escape,
            State.ESCAPE_LEFT: self._escape,
            State.ESCAPE_RIGHT: self._escape,
            State.STOPPED: lambda obs: Twist(),
        }[self.state]
        cmd = handler(obs)
        self._steps += 1
        return cmd if cmd is not None else Twist()

    def _track_spin(self, obs: Observation) -> None:
        if self._last_yaw is not None:
            self._spun += abs(wrap_angle(obs.odom.yaw - self._last_yaw))
        self._last_yaw = obs.odom.yaw

    # -- behaviours
    def _forward(self, obs: Observation) -> Twist:
        p = self.params
        front = front_distance(obs.scan, p.front_half_angle)
        if math.isnan(front) or front < p.obstacle_distance:
            self._start_turn(obs)
            return self._identify(obs)
        if obs.time - self._last_scout >= p.scout_period_s:
            self._start_spin(obs, State.SCOUT)
            return self._scout(obs)
        if obs.scan is None:
            return Twist(p.linear_speed, 0.0)
        return Twist(p.linear_speed, centring_turn(obs.scan, p))

    def _identify(self, obs: Observation) -> Twist:
        """Spin 360°, recording front-distance maxima with their yaws."""
        p = self.params
        front = front_distance(obs.scan, p.front_half_angle)
        if math.isnan(front):  # all NaN: too far if it was far a moment ago, else too near
            front = p.far_reading if self._prev_front > p.open_distance else 0.0
        if front > self._prev_front:
            self._rising = True
        elif self._rising and front < self._prev_front:
            self._maxima.append((self._yaw_prev, self._prev_front))
            self._rising = False
        self._prev_front, self._yaw_prev = front, obs.odom.yaw
        if self._spun < 2 * math.pi:
            return Twist(0.0, p.identify_rate if self.turn_left else -p.identify_rate)
        if self._rising:
            self._maxima.append((obs.odom.yaw, front))
        open_maxima = [m for m in self._maxima if m[1] > p.open_distance]
        self.directions = sort_angles(open_maxima, p.merge_angle, p.max_directions)
        target = select_direction(self.directions, self._heading_before,
                                  p.backward_tolerance, self.rng)
        if target is None:  # nothing open anywhere: turn around
            target = wrap_angle(self._heading_before + math.pi)
        self._target = target
        self._enter(State.ROTATE, f"turn: {len(self.directions)} open directions")
        return self._rotate(obs)

    def _rotate(self, obs: Observation) -> Twist:
        p = self.params
        error = wrap_angle(self._target - obs.odom.yaw)
        if abs(error) < p.heading_tolerance:
            return self._start_pause(obs)
        return Twist(0.0, math.copysign(p.rotate_rate, error))

    def _start_pause(self, obs: Observation) -> Twist:
        self._pause_until = obs.time + self.params.pause_s
        self._enter(State.PAUSE)
        return Twist()

    def _pause(self, obs: Observation) -> Twist:
        if obs.time >= self._pause_until - 1e-9:
            self._enter(State.FORWARD)
            return self._forward(obs)
        return Twist()

    def _scout(self, obs: Observation) -> Twist:
        p = self.params
        if self._spun < 2 * math.pi:
            return Twist(0.0, p.scout_rate)
        self._last_scout = obs.time
        return self._start_pause(obs)

    def _escape(self, obs: Observation) -> Twist:
        p = self.params
        if self.state is State.ESCAPE_FRONT:
            steps, rate = p.front_escape_steps, p.escape_rate
        elif self.state is State.ESCAPE_LEFT:
            steps, rate = p.side_escape_steps, -p.escape_rate
        else:
            steps, rate = p.side_escape_steps, p.escape_rate
        if self._steps < steps:
            return Twist(-p.escape_speed, rate)
        if self.state is State.ESCAPE_FRONT:
            self._start_turn(obs)
            return self._identify(obs)
        self._enter(State.FORWARD)
        return self._forward(obs)
