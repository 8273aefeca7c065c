"""``frontier``: a map-driven explorer that finishes the arena.

The report's "future recommendations", built: exploration driven by the robot's own
map, 360° scans only where they reveal something, and a stuck function.

States::

    [BLIND_BACKOFF] ──> SCOUT ──> PLAN         a run starts by looking around, backing
                                               off first when the scan may face something
                                               inside its 0.45 m blind zone
    PLAN ──> TRAVEL ──> LOOK ──> PLAN ...      FINISHED when no view is worth it
      └─────────────────> LOOK (view from here)
    any ──bump──> BACKOFF ──> PLAN             (the bump point joins the costmap)
    TRAVEL ──no progress──> RECOVER ──> PLAN   (the goal is blacklisted)

PLAN ranks viewpoints (:mod:`turtlescout.robot.planning.viewpoints`) on the
inflated costmap; TRAVEL follows the Dijkstra path by pure pursuit and replans about
once a second, switching goal only when another is clearly better (hysteresis); it
turns in place rather than drive ahead while a mapped obstacle lies in the strip its
body would sweep. Blacklisted places expire once the map around them changes.

"Finished" needs proof: the robot has spun a full turn where it stands, and no view
is worth a visit on the full-margin costmap, nor on one with bare margins (the robot
radius from wherever an obstacle cell's surface may be; a goal found there is
travelled to with those margins). Boxed in by unknown
cells (a corner whose room lies beyond the scan's range), it plans as if they were
free. Travel times use the speeds the governor will really allow
(``ControllerInfo.governor``).

Each state's own data lives in a small object (:class:`BlindBackoffData`,
:class:`ScoutData`, :class:`LookData`, :class:`TravelData`, made when the state is
entered; :class:`PlanData`, PLAN's counts kept across its visits); the explorer's
own attributes are what the states share.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field, replace
from typing import TypeVar

import numpy as np

from turtlescout.descriptions import RobotDescription
from turtlescout.geometry import Pose2D, wrap_angle
from turtlescout.msgs import Observation, OccupancyGrid, Twist
from turtlescout.robot.body import bump_point, bumper_bearings, pressed_bumpers, scan_bearings
from turtlescout.robot.controllers.base import ControllerInfo
from turtlescout.robot.planning.costmap import Costmap, CostmapParams, build_costmap
from turtlescout.robot.planning.pure_pursuit import pursue
from turtlescout.robot.planning.travel_time import TravelTimes
from turtlescout.robot.planning.viewpoints import Viewpoint, ViewpointParams, rank_viewpoints
from turtlescout.robot.safety.governor import scan_clearance
from turtlescout.rulebook import ContestRules

# A bump wall's points lie 3 cm beyond the body edge: the middle of the segment
# marked in the costmap. (The governor remembers its bump points 1 cm nearer; nothing
# records why they differ.)
BUMP_RADIUS_MARGIN_M = 0.03  # m beyond the base radius
# Points of the wall segment marked at a bump: 5 cm (a map cell) apart along the
# default 0.6 m segment. ``_do_plan`` removes exactly these again (keeping the contact
# point) when the guessed wall may have cut the robot off.
BUMP_WALL_POINTS = 13

# Margins of FrontierParams.for_robot, beyond the base radius (m):
SWEPT_MARGIN_M = 0.07  # the swept strip's half width: about the costmap's inflation
SWEPT_REACH_M = 0.10  # how far ahead of the body edge the swept strip reaches (tuned)
CELL_SURFACE_M = 0.035  # half a 5 cm cell's diagonal: an obstacle cell's surface may
# lie this far from its centre
SLAM_ERROR_M = 0.015  # the SLAM's position error, give or take
BARE_SWEPT_MARGIN_M = 0.02  # the swept strip's half width with bare margins (tuned)
BLIND_CONE_DEG = 5.0  # degrees either side of straight ahead: the beams that must
# return for the start to count as seen (tuned)

FULL_TURN_RAD = 2 * math.pi  # a look round
LEFT = 1.0  # the sign of a counter-clockwise turn: the first recovery turn, and the way
# to turn in place when the path has no preference
BLIND_BACKOFF_MIN_M = 0.05  # m: a blind start backs off at least this far before the
# scan's all-clear ends it (tuned)
HEADING_TOLERANCE_RAD = 0.1  # rad (6°): a look faces its heading to within this (tuned)
LOOK_TURN_GAIN = 2.0  # 1/s: turn rate per rad of heading error when facing a look (tuned)
LOOK_MIN_TURN_RATE = 0.2  # rad/s added, so that the last degrees do not crawl (tuned)
SAME_GOAL_M = 0.03  # m: a ranked view this near the goal is the goal (views lie at
# cell centres, 5 cm apart)
BOXED_IN_TRIES = 3  # recoveries in a row out of a pocket before it may finish (tuned)
POCKET_FRACTION = 0.25  # the plan reaches less than this of the costmap's
# traversable cells: the robot is in a pocket (tuned)
KNOWN_NEAR_RADIUS_M = 1.0  # m: the neighbourhood whose known cells date a blacklisting
SEGMENT_STEP_CELLS = 0.5  # cells: a straight-line check samples every half cell, so it
# cannot step over a cell
MIN_SEGMENT_SAMPLES = 2  # both ends of a straight line
NO_CELL = (-1, -1)  # TravelTimes.start when no traversable cell is near the robot
NO_UNKNOWN_CLEARANCE = -1.0  # m: below any distance, so views may lie next to unknown
# cells (the optimistic plan takes them for free)


# A 360-degree scan's map is whole round the robot at every scan, so a plan keeps longer:
# replanning every 2 s rather than 1 s left the 2026 families' coverage, T95 and safety
# where they were (benchmarks/families.py) and takes a fifth off the run's wall time.
ALL_AROUND_REPLAN_PERIOD_S = 2.0


@dataclass(frozen=True, kw_only=True)
class FrontierParams:
    """Tunables of the frontier explorer (times in s, distances in m, speeds in m/s).

    The fields without a default are the robot's and the rules' (its base radius plus
    a named margin, the rules' speed, the costmap's and the viewpoints' own):
    :meth:`for_robot` builds them, as :class:`Frontier` does for the run's robot and
    rules when it was given no parameters.
    """

    replan_period_s: float = 1.0
    # Goal hysteresis: the current goal is kept while it is still worth a visit, unless
    # another wins by this margin.
    hysteresis: float = 1.0  # m² of utility a new goal must win by ...
    hysteresis_fraction: float = 0.5  # ... plus this fraction of the current goal's
    commit_s: float = 5.0  # and no voluntary switch sooner than this after the last
    arrive_distance: float = 0.12
    speed: float  # the cruise speed (the rules' max_speed)
    lookahead: float = 0.35
    stuck_after_s: float = 8.0  # no progress toward the goal for this long
    progress_s: float = 1.0  # travel-time gain that counts as progress
    bump_wall_half: float = 0.3  # half length of the wall segment marked at a bump
    backoff_speed: float = 0.08
    backoff_s: float = 1.5
    recover_reverse_s: float = 1.0
    recover_turn_s: float = 2.0
    blacklist_radius: float = 0.3
    blacklist_change_cells: int = 20  # known cells within 1 m that must change to expire
    poor_look_fraction: float = 0.25  # a look revealing less than this of its promise
    look_timeout_s: float = 15.0
    # With a 360-degree scan a look is only a wait, this long at most, for the map to
    # show what the view revealed (the mapper publishes about once a second)
    all_around_dwell_s: float = 2.0
    # No driving ahead while a mapped obstacle is in the corridor the disk would sweep.
    # Wall ends map short by a cell or two, so the strip is about as wide as the inflation.
    swept_half_width: float
    swept_length: float
    # Bare margins: the robot radius from wherever an obstacle cell's surface may be
    # (half a cell's diagonal, 3.5 cm, from its centre) give or take the SLAM's 1.5 cm;
    # the swept strip shrinks to match.
    bare_inflation: float
    bare_unknown_clearance: float
    bare_swept_half_width: float
    bump_radius: float  # where a bump's contact point is put, from the base centre
    # Start: back off while the scan may face a blind-zone obstacle (see
    # ``_too_near_to_look``), a short way at most, then spin.
    blind_clearance: float = 0.1
    blind_cone: float = math.radians(BLIND_CONE_DEG)
    blind_backoff_speed: float = 0.05
    blind_backoff_max_m: float = 0.2  # nothing seen, or something at the body: far enough
    # to see a face 0.2 m ahead of the centre
    ambiguous_backoff_max_m: float = 0.08  # only the beams straight ahead NaN (too near
    # or too far): a short way, as what is behind is unseen
    blind_backoff_s: float = 8.0
    looked_radius: float = 0.3  # a full spin within this counts as looked "from here"
    # Boxed in by the unknown (bare margins reach less than this): plan as if unknown
    # cells were free, at most this many times in a row.
    boxed_in_m2: float = 1.0
    optimistic_tries: int = 4
    optimistic_window: int = 30  # cells of unknown considered around the known area
    costmap: CostmapParams
    viewpoints: ViewpointParams

    @classmethod
    def for_robot(cls, robot: RobotDescription, rules: ContestRules) -> FrontierParams:
        """The explorer's parameters for ``robot`` under ``rules``: the margins above
        added to its base radius, the rules' speeds, and the costmap and viewpoints
        for them (:meth:`CostmapParams.for_robot`, :meth:`ViewpointParams.for_robot`)."""
        radius = robot.base.radius
        return cls(
            replan_period_s=(ALL_AROUND_REPLAN_PERIOD_S if robot.scan.all_around
                             else cls.replan_period_s),
            speed=rules.max_speed,
            swept_half_width=radius + SWEPT_MARGIN_M,
            swept_length=radius + SWEPT_REACH_M,
            bare_inflation=radius + CELL_SURFACE_M + SLAM_ERROR_M,
            bare_unknown_clearance=radius,
            bare_swept_half_width=radius + BARE_SWEPT_MARGIN_M,
            bump_radius=radius + BUMP_RADIUS_MARGIN_M,
            costmap=CostmapParams.for_robot(robot, rules),
            viewpoints=ViewpointParams.for_robot(robot),
        )


class State(enum.Enum):
    """States of :class:`Frontier` (see the module docstring); the value is the default status."""

    BLIND_BACKOFF = "backoff: blind start"
    SCOUT = "scouting: first look around"
    PLAN = "plan"
    TRAVEL = "travel"
    LOOK = "look"
    BACKOFF = "backoff"
    RECOVER = "recover"
    FINISHED = "finished"


class Margins(enum.StrEnum):
    """The margins a plan keeps (see :meth:`Frontier._plan`)."""

    FULL = "full"  # the costmap's full margins
    BARE = "bare"  # only the bare robot radius (``bare_inflation``)
    OPTIMISTIC = "optimistic"  # bare margins, unknown cells free


# -- each state's own data ----------------------------------------------------------------
@dataclass
class FullTurn:
    """The turning counted by a look round (rad), from the odometry's yaw."""

    spun: float = 0.0
    last_yaw: float | None = None
    done: bool = False  # the full turn was counted (and remembered in ``Frontier.spins``)


@dataclass
class BlindBackoffData:
    """BLIND_BACKOFF: where the run started, and how far the backoff may go."""

    start_xy: tuple[float, float]  # odometry frame (m)
    blind: bool  # the scan saw nothing, or something at the body: the longer limit


@dataclass
class ScoutData:
    """SCOUT: the first look round."""

    turn: FullTurn = field(default_factory=FullTurn)


@dataclass
class LookData:
    """LOOK: the look round (or turn to the goal's heading) and what it revealed."""

    turn: FullTurn = field(default_factory=FullTurn)
    known: int | None = None  # known cells when the look started (None: not counted yet)


@dataclass
class TravelData:
    """TRAVEL: the margins the goal was found with, and the progress toward it."""

    margins: Margins
    goal_since: float  # s: when the goal was chosen (no voluntary switch for commit_s)
    next_replan: float  # s
    best_remaining: float  # s: the shortest travel time left seen so far
    progress_at: float  # s: when that last improved by progress_s


@dataclass
class PlanData:
    """PLAN's counts, kept across its visits."""

    optimistic: int = 0  # optimistic plans in a row
    boxed_in: int = 0  # recoveries out of a pocket in a row


StateData = BlindBackoffData | ScoutData | LookData | TravelData | None
D = TypeVar("D", BlindBackoffData, ScoutData, LookData, TravelData)


@dataclass
class Blacklisted:
    """A goal given up (no progress, or a look revealing too little) at map-frame ``(x, y)`` (m).

    Viewpoints within ``blacklist_radius`` of it are skipped until the count of known
    cells within 1 m differs from ``known`` by ``blacklist_change_cells``.
    """

    x: float
    y: float
    known: int  # known cells within 1 m when blacklisted


def _known_near(grid: OccupancyGrid, x: float, y: float,
                radius: float = KNOWN_NEAR_RADIUS_M) -> int:
    i, j = grid.cell_of(x, y)
    n = int(radius / grid.resolution)
    h, w = grid.data.shape
    win = grid.data[max(i - n, 0): min(i + n + 1, h), max(j - n, 0): min(j + n + 1, w)]
    return int(np.count_nonzero(win != OccupancyGrid.UNKNOWN))


def _reachable_cells(times: TravelTimes) -> int:
    """Cells the plan's travel times reach."""
    return int(np.count_nonzero(np.isfinite(times.seconds)))


def _in_pocket(cm: Costmap, times: TravelTimes) -> bool:
    """Whether the plan reaches under a quarter of its costmap's traversable cells: the
    robot is boxed into a pocket of the costmap (by a bump wall, say)."""
    return bool(_reachable_cells(times) < POCKET_FRACTION * np.count_nonzero(cm.traversable))


def _map_of(obs: Observation) -> OccupancyGrid:
    """The observation's map (:meth:`Frontier.step` plans only on one that has a map)."""
    grid = obs.map
    assert grid is not None, "the states run only with a map"
    return grid


class Frontier:
    """The frontier explorer; see the module docstring. Parameters: :class:`FrontierParams`
    (given, or built for the run's robot and rules at each :meth:`reset`).

    Attributes
    ----------
    state : State
        The current state; ``status`` says what it is doing.
    goal : Viewpoint or None
        The view being travelled to or looked from; ``path`` the way there (m, map frame).
    spins : list of (x, y)
        Where full turns were completed (map frame, m).
    bumps : list of (x, y)
        The points marked at bumps (map frame, m), added to the costmap.
    blacklist : list of Blacklisted
        Goals given up.
    explored_at_s : float or None
        When it declared the arena explored.
    """

    def __init__(self, params: FrontierParams | None = None):
        self._given_params = params
        self.reset(ControllerInfo.for_contest())

    def reset(self, info: ControllerInfo) -> None:
        self.info = info
        given = self._given_params
        self.params = (FrontierParams.for_robot(info.robot, info.rules) if given is None
                       else given)
        self._bearings = bumper_bearings(info.robot.bumpers)
        self._started = False
        self._enter(State.SCOUT, 0.0, data=ScoutData())
        self._plan_data = PlanData()
        self._speed, self._costmap_params = self._speeds(info.governor)
        self.spins: list[tuple[float, float]] = []  # where full spins were completed
        self.explored_at_s: float | None = None
        self.goal: Viewpoint | None = None
        self.path: np.ndarray | None = None
        self.bumps: list[tuple[float, float]] = []
        self._last_bump: tuple[int, tuple[float, float]] | None = None  # (start, contact)
        self.blacklist: list[Blacklisted] = []
        self._turn_sign = LEFT  # of the next recovery's turn
        self._costmap: Costmap | None = None  # the last plan's

    # -- helpers
    def _speeds(self, governor: str) -> tuple[float, CostmapParams]:
        """Cruise speed and costmap speeds under the governor mode of the run.

        ``strict`` holds the rules' near speed everywhere (2021: 0.1 m/s), ``scan``
        the near speed near obstacles and the maximum elsewhere (0.25 m/s), ``off``
        lets the command through.
        """
        p = self.params
        if governor == "strict":
            slow = min(p.speed, p.costmap.slow_speed)
            return slow, replace(p.costmap, fast_speed=slow, slow_speed=slow)
        if governor == "off":
            return p.speed, replace(p.costmap, fast_speed=p.speed, slow_speed=p.speed)
        return p.speed, p.costmap

    def _enter(self, state: State, now: float, status: str | None = None,
               data: StateData = None) -> None:
        """Enter ``state`` at ``now`` with its own ``data`` (PLAN keeps its own)."""
        self.state, self._since = state, now
        self.status = status or state.value
        self._data = data

    def _data_of(self, kind: type[D]) -> D:
        """The current state's data, a ``kind``."""
        data = self._data
        assert isinstance(data, kind), f"{self.state} holds {type(data).__name__}"
        return data

    @property
    def _goal(self) -> Viewpoint:
        """The goal travelled to or looked from (TRAVEL and LOOK always have one)."""
        goal = self.goal
        assert goal is not None, f"{self.state} without a goal"
        return goal

    @property
    def _path(self) -> np.ndarray:
        """The way to the goal (TRAVEL always has one)."""
        path = self.path
        assert path is not None, f"{self.state} without a path"
        return path

    @property
    def _tier(self) -> Margins:
        """The margins the current goal was found with (full unless travelling)."""
        data = self._data
        return data.margins if isinstance(data, TravelData) else Margins.FULL

    def _remember_bump(self, obs: Observation) -> None:
        """Mark what the bumper hit: a short wall across the bumper's bearing.

        The scan never sees low walls, and they are walls, so the mark is a segment
        of ``2 * bump_wall_half`` along the tangent at the contact point.
        """
        x, y, yaw = obs.best_pose().as_tuple()
        half = self.params.bump_wall_half
        for bumper in pressed_bumpers(obs.bumpers):
            a = yaw + self._bearings[bumper]
            px, py = bump_point(x, y, a, self.params.bump_radius)
            self._last_bump = (len(self.bumps), (px, py))
            for s in np.linspace(-half, half, BUMP_WALL_POINTS):
                self.bumps.append((px - s * math.sin(a), py + s * math.cos(a)))

    def _plan(self, obs: Observation, tier: str = Margins.FULL):
        """Costmap, travel times and ranked viewpoints (the current goal among them).

        ``tier`` (a :class:`Margins`) is ``"full"`` (the full margins), ``"bare"``
        (only the bare robot radius, ``bare_inflation``: a way out of a pocket, or a
        last view, that the full margins close off) or ``"optimistic"`` (bare
        margins, unknown cells free).
        """
        x, y, yaw = obs.best_pose().as_tuple()
        bumps = np.asarray(self.bumps) if self.bumps else None
        params, views = self._costmap_params, self.params.viewpoints
        if tier != Margins.FULL:
            p = self.params
            params = replace(params, inflation=p.bare_inflation,
                             unknown_clearance=p.bare_unknown_clearance)
            views = replace(views, unknown_clearance=p.bare_inflation)
        if tier == Margins.OPTIMISTIC:
            params = replace(params, unknown_is_free=True,
                             window_margin=self.params.optimistic_window)
            views = replace(views, unknown_clearance=NO_UNKNOWN_CLEARANCE)
        grid = _map_of(obs)
        cm = build_costmap(grid, bumps, (x, y), params=params)
        self._costmap = cm
        times = TravelTimes(cm, cm.cell(x, y))
        self._expire_blacklist(grid)
        excluded = [(b.x, b.y, self.params.blacklist_radius) for b in self.blacklist]
        keep = [(self.goal.x, self.goal.y)] if self.goal is not None else None
        ranked = rank_viewpoints(grid, cm, times, yaw, views, excluded, keep)
        return cm, times, ranked

    def _expire_blacklist(self, grid: OccupancyGrid) -> None:
        n = self.params.blacklist_change_cells
        self.blacklist = [b for b in self.blacklist
                          if abs(_known_near(grid, b.x, b.y) - b.known) < n]

    def _blacklist(self, grid: OccupancyGrid, x: float, y: float) -> None:
        self.blacklist.append(Blacklisted(x, y, _known_near(grid, x, y)))

    # -- the state machine
    def step(self, obs: Observation) -> Twist:
        now = obs.time
        if now >= self.info.time_limit_s or obs.map is None:
            return Twist()
        if not self._started:
            self._started = True
            start_xy = (obs.odom.x, obs.odom.y)
            if self._too_near_to_look(obs):
                self._enter(State.BLIND_BACKOFF, now,
                            data=BlindBackoffData(start_xy, self._sees_nothing_or_near(obs)))
            else:
                self._enter(State.SCOUT, now, data=ScoutData())
        if obs.bumpers.any and self.state is not State.BACKOFF:
            self._remember_bump(obs)
            self._enter(State.BACKOFF, now, "backoff: bumper")
        handler = {
            State.BLIND_BACKOFF: self._do_blind_backoff,
            State.SCOUT: self._do_scout,
            State.PLAN: self._do_plan,
            State.TRAVEL: self._do_travel,
            State.LOOK: self._do_look,
            State.BACKOFF: self._do_backoff,
            State.RECOVER: self._do_recover,
            State.FINISHED: lambda obs: Twist(),
        }[self.state]
        return handler(obs)

    def _do_blind_backoff(self, obs: Observation) -> Twist:
        """Back off slowly until the scan sees something, a short way at most."""
        p = self.params
        data = self._data_of(BlindBackoffData)
        backed = math.dist(data.start_xy, (obs.odom.x, obs.odom.y))
        limit = p.blind_backoff_max_m if data.blind else p.ambiguous_backoff_max_m
        if (not self._too_near_to_look(obs) and backed > BLIND_BACKOFF_MIN_M) \
                or backed >= limit or obs.time - self._since > p.blind_backoff_s:
            self._enter(State.SCOUT, obs.time, data=ScoutData())
            return self._do_scout(obs)
        return Twist(-p.blind_backoff_speed, 0.0)

    def _too_near_to_look(self, obs: Observation) -> bool:
        """Whether the start may face an obstacle inside the scan's blind zone.

        True when no beam returns, when a return (or a NaN run beside a near one) is
        within ``blind_clearance`` of the body, or when every beam within
        ``blind_cone`` of straight ahead is NaN: too near or too far, and only backing
        off tells which.
        """
        scan = obs.scan
        if scan is None or self._sees_nothing_or_near(obs):
            return True
        ahead = np.abs(scan_bearings(scan, self.info.robot.scan)) <= self.params.blind_cone
        return not np.isfinite(scan.ranges[ahead]).any()

    def _sees_nothing_or_near(self, obs: Observation) -> bool:
        """No beam returns, or a return (or a NaN run beside a near one) is at the body."""
        if obs.scan is None or not np.isfinite(obs.scan.ranges).any():
            return True
        return scan_clearance(obs.scan, self.info.robot) < self.params.blind_clearance

    def _do_scout(self, obs: Observation) -> Twist:
        """A full turn on the spot before the first plan (none with a 360-degree scan:
        its first scan is the look around)."""
        turn = self._data_of(ScoutData).turn
        if self._all_around:
            self.spins.append(obs.best_pose().as_tuple()[:2])
            self._enter(State.PLAN, obs.time)
            return self._do_plan(obs)
        if self._spin_step(obs, turn) and obs.time - self._since < self.params.look_timeout_s:
            return Twist(0.0, self.params.viewpoints.spin_rate)
        self._enter(State.PLAN, obs.time)
        return self._do_plan(obs)

    def _spin_step(self, obs: Observation, turn: FullTurn) -> bool:
        """Count the turn made since the last call; True while a full turn is not done.

        A completed full turn is remembered in :attr:`spins`, once.
        """
        yaw = obs.odom.yaw
        if turn.last_yaw is not None:
            turn.spun += abs(wrap_angle(yaw - turn.last_yaw))
        turn.last_yaw = yaw
        if turn.spun < FULL_TURN_RAD:
            return True
        if not turn.done:
            turn.done = True
            self.spins.append(obs.best_pose().as_tuple()[:2])
        return False

    @property
    def _all_around(self) -> bool:
        """Whether the scan covers the whole circle: every scan is a look around."""
        return self.info.robot.scan.all_around

    def _looked_here(self, obs: Observation) -> bool:
        if self._all_around:  # every scan looked round from where it was taken
            return True
        x, y, _ = obs.best_pose().as_tuple()
        return any(math.hypot(sx - x, sy - y) <= self.params.looked_radius
                   for sx, sy in self.spins)

    def _do_plan(self, obs: Observation) -> Twist:
        now = obs.time
        memory = self._plan_data
        tier = Margins.FULL
        cm, times, ranked = self._plan(obs)
        if times.start == NO_CELL:  # inside the full inflation (in a narrow passage, say)
            tier = Margins.BARE
            cm, times, ranked = self._plan(obs, tier)
        if times.start == NO_CELL:  # boxed in by the inflation: get out first
            self._enter(State.RECOVER, now, "recover: inside the inflation")
            return self._do_recover(obs)
        if not ranked and self._last_bump is not None:
            # The wall guessed at the last bump may have cut the robot off: keep only
            # the contact point and look again before calling the arena done.
            start, contact = self._last_bump
            del self.bumps[start:start + BUMP_WALL_POINTS]
            self.bumps.append(contact)
            self._last_bump = None
            cm, times, ranked = self._plan(obs, tier)
        if not ranked and not self._looked_here(obs):
            # Never done without a full look around from where the robot stands.
            x, y, yaw = obs.best_pose().as_tuple()
            self.goal = Viewpoint(x, y, times.start, yaw, spin=True, gain=0.0, travel_s=0.0,
                                  utility=0.0)
            self._start_look(now)
            return self._do_look(obs)
        if not ranked and tier == Margins.FULL:  # the proof: not even with bare margins
            tier = Margins.BARE
            cm, times, ranked = self._plan(obs, tier)
        reach_m2 = _reachable_cells(times) * _map_of(obs).resolution ** 2
        if (not ranked and reach_m2 < self.params.boxed_in_m2
                and memory.optimistic < self.params.optimistic_tries):
            # Boxed in by the unknown: head into it, slowly, looking ahead.
            tier = Margins.OPTIMISTIC
            cm, times, ranked = self._plan(obs, tier)
            if ranked:
                memory.optimistic += 1
        elif ranked or reach_m2 >= self.params.boxed_in_m2:
            memory.optimistic = 0
        if not ranked and _in_pocket(cm, times) and memory.boxed_in < BOXED_IN_TRIES:
            # Boxed into a pocket of the costmap (after a bump, say): not done yet.
            memory.boxed_in += 1
            self._turn_sign = -self._turn_sign
            self._enter(State.RECOVER, now, "recover: boxed in")
            return self._do_recover(obs)
        if not ranked:
            self.explored_at_s = now
            self.goal, self.path = None, None
            self._enter(State.FINISHED, now, "finished: no view worth it")
            return Twist()
        memory.boxed_in = 0
        self._set_goal(ranked[0], cm, times, now, tier)
        return self.step(obs) if self.state is State.LOOK else self._do_travel(obs)

    def _set_goal(self, goal: Viewpoint, cm, times: TravelTimes, now: float,
                  tier: Margins) -> None:
        """Head for ``goal`` (found with ``tier`` margins), or look from here."""
        self.goal = goal
        cells = times.path(goal.cell)
        if len(cells) <= 1 or goal.travel_s == 0.0:
            self._start_look(now)
            return
        xs, ys = cm.centre(*np.asarray(cells).T)
        self.path = np.column_stack([xs, ys])
        mode = "spin" if goal.spin else "look"
        self._enter(State.TRAVEL, now,
                    f"travel: {mode} {goal.gain:.1f} m² in {goal.travel_s:.0f} s",
                    TravelData(tier, goal_since=now,
                               next_replan=now + self.params.replan_period_s,
                               best_remaining=goal.travel_s, progress_at=now))

    def _start_look(self, now: float) -> None:
        g = self._goal
        self._enter(State.LOOK, now, f"{'scouting' if g.spin else 'look'}: {g.gain:.1f} m²",
                    LookData())

    def _do_travel(self, obs: Observation) -> Twist:
        p = self.params
        now = obs.time
        x, y, yaw = obs.best_pose().as_tuple()
        goal = self._goal
        travel = self._data_of(TravelData)
        if math.hypot(goal.x - x, goal.y - y) < p.arrive_distance:
            self._start_look(now)
            return self._do_look(obs)
        if now >= travel.next_replan:
            travel.next_replan = now + p.replan_period_s
            if travel.margins != Margins.FULL and self._plan(obs)[2]:
                return self._do_plan(obs)  # the full margins suffice again
            cm, times, ranked = self._plan(obs, travel.margins)
            if not ranked:
                return self._do_plan(obs)
            current = next((v for v in ranked
                            if math.hypot(v.x - goal.x, v.y - goal.y) < SAME_GOAL_M), None)
            best = ranked[0]
            margin = p.hysteresis + p.hysteresis_fraction * abs(current.utility) if current else 0
            committed = now - travel.goal_since < p.commit_s
            if current is None or (not committed and best.utility > current.utility + margin):
                self._set_goal(best, cm, times, now, travel.margins)
                if self.state is State.LOOK:
                    return self._do_look(obs)
                travel = self._data_of(TravelData)  # the new goal's
            else:
                cells = times.path(current.cell)
                if len(cells) > 1:
                    xs, ys = cm.centre(*np.asarray(cells).T)
                    self.path = np.column_stack([xs, ys])
                if current.travel_s < travel.best_remaining - p.progress_s:
                    travel.best_remaining = current.travel_s
                    travel.progress_at = now
        if now - travel.progress_at > p.stuck_after_s:
            self._blacklist(_map_of(obs), goal.x, goal.y)
            self._turn_sign = -self._turn_sign
            self._enter(State.RECOVER, now, "recover: no progress")
            return self._do_recover(obs)
        cmd, _ = pursue(self._path, x, y, yaw, p.lookahead, self._speed,
                        segment_clear=self._segment_clear)
        if cmd.linear_x > 0.0 and self._blocked_ahead(x, y, yaw):
            # A mapped obstacle in the strip ahead (a wall end mapped late, say): turn
            # toward the path in place until the strip is clear.
            return Twist(0.0, math.copysign(p.viewpoints.turn_rate, cmd.angular_z or LEFT))
        return cmd

    def _blocked_ahead(self, x: float, y: float, yaw: float) -> bool:
        """Whether a mapped obstacle lies in the corridor the robot disk sweeps ahead.

        The corridor is ``swept_half_width`` to either side and ``swept_length`` long,
        measured from the robot centre to obstacle cell centres of the last costmap.
        """
        cm, p = self._costmap, self.params
        if cm is None:
            return False
        res = cm.grid.resolution
        n = int(math.ceil(p.swept_length / res)) + 1
        ci, cj = cm.cell(x, y)
        h, w = cm.shape
        i0, j0 = max(ci - n, 0), max(cj - n, 0)
        rows, cols = np.nonzero(cm.clearance[i0: min(ci + n + 1, h), j0: min(cj + n + 1, w)] == 0)
        if len(rows) == 0:
            return False
        ox, oy = cm.centre(rows + i0, cols + j0)
        ahead, side = Pose2D(x, y, yaw).apply_inverse(ox, oy)
        half = p.swept_half_width if self._tier == Margins.FULL else p.bare_swept_half_width
        return bool(np.any((ahead > 0) & (ahead < p.swept_length) & (np.abs(side) < half)))

    def _segment_clear(self, x0: float, y0: float, x1: float, y1: float) -> bool:
        """Whether the straight line stays on traversable cells of the last costmap."""
        cm = self._costmap
        if cm is None:
            return True
        step = SEGMENT_STEP_CELLS * cm.grid.resolution
        n = max(MIN_SEGMENT_SAMPLES, int(math.hypot(x1 - x0, y1 - y0) / step) + 1)
        for t in np.linspace(0.0, 1.0, n)[1:]:
            i, j = cm.cell(x0 + t * (x1 - x0), y0 + t * (y1 - y0))
            if not (cm.inside(i, j) and cm.traversable[i, j]):
                return False
        return True

    def _do_look(self, obs: Observation) -> Twist:
        p = self.params
        now = obs.time
        goal = self._goal
        grid = _map_of(obs)
        look = self._data_of(LookData)
        if look.known is None:
            look.known = int(np.count_nonzero(grid.data != OccupancyGrid.UNKNOWN))
        spinning = self._spin_step(obs, look.turn)
        timed_out = now - self._since > p.look_timeout_s
        if goal.spin:
            if spinning and not timed_out:
                return Twist(0.0, p.viewpoints.spin_rate)
        elif self._all_around:
            # A 360-degree scan needs no turn to a heading: only wait for a map
            # published since the arrival, to judge what the view revealed.
            if grid.stamp <= self._since and now - self._since < p.all_around_dwell_s:
                return Twist()
        else:
            error = wrap_angle(goal.heading - obs.best_pose().yaw)
            if abs(error) > HEADING_TOLERANCE_RAD and not timed_out:
                rate = min(p.viewpoints.turn_rate,
                           LOOK_TURN_GAIN * abs(error) + LOOK_MIN_TURN_RATE)
                return Twist(0.0, math.copysign(rate, error))
        revealed = (np.count_nonzero(grid.data != OccupancyGrid.UNKNOWN) - look.known)
        revealed_m2 = revealed * grid.resolution ** 2
        if goal.gain > 0 and revealed_m2 < p.poor_look_fraction * goal.gain:
            self._blacklist(grid, goal.x, goal.y)
        self._enter(State.PLAN, now)
        return Twist()

    def _do_backoff(self, obs: Observation) -> Twist:
        p = self.params
        if obs.time - self._since < p.backoff_s:
            return Twist(-p.backoff_speed, 0.0)
        self._enter(State.PLAN, obs.time, "plan: around the bump")
        return Twist()

    def _do_recover(self, obs: Observation) -> Twist:
        p = self.params
        t = obs.time - self._since
        if t < p.recover_reverse_s:
            return Twist(-p.backoff_speed, 0.0)
        if t < p.recover_reverse_s + p.recover_turn_s:
            return Twist(0.0, self._turn_sign * p.viewpoints.turn_rate)
        self._enter(State.PLAN, obs.time)
        return Twist()
