"""Play one contest: simulator -> messages -> robot stack, watched by the referee.

:class:`Contest` is one contest stepped by its caller (``sense`` then ``act``);
:func:`run_contest` steps it with a controller to the end. Both keep a complete
:class:`~turtlescout.contest.records.RunRecord` even when the controller fails or
the run is interrupted. Callers normally use :func:`turtlescout.play`.
"""

from __future__ import annotations

import contextlib
import math
import signal
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from types import TracebackType

import numpy as np

from turtlescout.contest.observers import ObserverGroup, RunObserver, StepFrame
from turtlescout.contest.records import (
    Bump,
    BumpRecord,
    ExplorableArea,
    Metrics,
    RunConfig,
    RunRecord,
    RunStatus,
    TrajectoryRow,
)
from turtlescout.contest.referee import Referee
from turtlescout.contest.scoring import Scorer, first_time_reaching
from turtlescout.contest.signals import StopSignals, signal_name
from turtlescout.descriptions import RobotDescription
from turtlescout.errors import InputError, as_number
from turtlescout.geometry import Pose2D
from turtlescout.msgs import Observation, OccupancyGrid, Twist
from turtlescout.robot.capabilities import (
    ClosesLoops,
    KeepsTrajectory,
    Profiled,
    ReportsExploration,
    StartsAhead,
    status_reader,
)
from turtlescout.robot.controllers.base import Controller, ControllerInfo
from turtlescout.robot.mapping.base import Mapper, is_users
from turtlescout.robot.safety.governor import GovernorConfig, SpeedGovernor
from turtlescout.robot.stack import ControllerError, RobotStack
from turtlescout.rulebook import DEFAULT_CONTEST, ContestRules
from turtlescout.sim.simulator import SimConfig, Simulator

# strict: assume unseen low walls anywhere (0.1 m/s); scan: trust the robot's own data
# (up to 0.25 m/s); off: no governor. See turtlescout.robot.safety.governor.
GOVERNOR_MODES = ("strict", "scan", "off")
COVERAGE_PERIOD_S = 1.0
AFTER_LIMIT_S = 2.0  # keep simulating this long after the stop, to see if it still moves

Progress = Callable[[float, float, float], None]


@dataclass(frozen=True)
class StepEvents:
    """What the referee saw over some steps (:meth:`Contest.events_since`)."""

    violation_s: float  # of speed violation
    bumps: tuple[Bump, ...]  # new contact episodes (``visible``: collisions)


class Contest:
    """One contest: the core that every way of playing goes through.

    :func:`turtlescout.play` is its front door (with :func:`run_contest`, which steps
    it for a controller); the command line, ``bench``, the Gymnasium env and the ROS
    bridge all come through here. The caller steps it: :meth:`start`, then
    :meth:`sense`, :meth:`decide` (or its own command) and :meth:`act` until
    :attr:`time_up`; then :meth:`close`.

    ``controller=None`` leaves the commands to the caller (an RL agent). Observers see
    every step; ``progress`` is called as ``progress(sim_time, coverage,
    realtime_factor)`` once per simulated second.

    Attributes
    ----------
    record : RunRecord
        What the run recorded, plain data (its ``metrics`` once closed).
    stack : RobotStack
        The robot stack: the mapper, the controller and the governor, on messages only.
    referee, scorer : Referee, Scorer
        The run's judges, on ground truth: they never steer. Read them, don't feed them.
    """

    def __init__(
        self,
        config: RunConfig,
        controller: Controller | None,
        mapper: Mapper,
        observers: Sequence[RunObserver] = (),
        progress: Progress | None = None,
        stop: StopSignals | None = None,
    ):
        self.start_wall = time.perf_counter()
        self.stop = stop or StopSignals()
        self.config = config
        world = config.world
        self.referee = Referee(world, config.rules, config.robot)
        self.scorer = Scorer(world, config.robot)
        raster = self.scorer.raster
        self.record = rec = RunRecord(config, bumps=self.referee.bumps, explorable=ExplorableArea(
            raster.x0, raster.y0, raster.resolution, self.scorer.explorable))
        self.sim = Simulator(world, config.robot,
                             SimConfig(config.odometry_noise, config.scan_noise_std,
                                       seed=config.seed))
        self.period_s = config.rules.control_period_s
        self.mapper = mapper
        profile = mapper.profile if isinstance(mapper, Profiled) else None
        rec.mapper_profile = profile if isinstance(profile, str) else None
        self.controller = controller
        self._status = status_reader(controller)
        self.progress = progress
        self.watchers = ObserverGroup(list(observers))
        self.steps_left = int(round(config.time_limit_s / self.period_s))
        self.stack = robot_stack(controller, mapper, seed=config.seed, rules=config.rules,
                                 robot=config.robot, governor=config.governor)
        self._obs: Observation | None = None
        self._next_coverage = 0.0
        self._bumps_seen = 0
        self._events_bumps = 0  # (events_since's own count)

    def start(self) -> None:
        """Tell the observers, and reset the controller (raises :class:`ControllerError`
        if it fails)."""
        self.watchers.on_start(self.config)
        started = time.perf_counter()
        try:
            with self._controller_faults("reset()"):
                self.stack.start()
        finally:  # the controller's start (a ROS node joining) is no part of the contest's
            self.start_wall += time.perf_counter() - started

    @property
    def time_up(self) -> bool:
        """Whether the time limit is reached: no control step is left."""
        return self.steps_left <= 0

    def sense(self) -> Observation:
        """The messages of this step through the mapper: what the controller sees."""
        sim = self.sim
        odom = sim.odometry()  # first: the order the sensors are read in is part of a seed
        self._obs = obs = self.stack.sense(sim.time, sim.scan(), sim.bumpers(), odom)
        return obs

    def decide(self, obs: Observation) -> Twist:
        """The controller's checked command for ``obs``."""
        with self._controller_faults("step()"):
            return self.stack.decide(obs)

    @contextlib.contextmanager
    def _controller_faults(self, call: str) -> Iterator[None]:
        """A controller's own ``sys.exit()`` or ``KeyboardInterrupt`` is its fault; a
        real Ctrl-C or SIGTERM (seen by :attr:`stop`) is not."""
        try:
            yield
        except KeyboardInterrupt:
            if self.stop.received is not None:
                raise
            raise ControllerError(f"{call} raised KeyboardInterrupt") from None
        except SystemExit as exc:
            raise ControllerError(f"{call} called sys.exit({exc.code!r})") from None

    def act(self, requested: Twist) -> Twist:
        """Send ``requested`` through the governor, simulate one control period, and
        return the command the base got."""
        rec, sim, obs = self.record, self.sim, self._obs
        if obs is None:
            raise RuntimeError("act() before sense(): no observation to act on")
        now = obs.time
        cmd = self.stack.govern(obs, requested)
        sim.command(cmd)
        truth = sim.truth()
        start = self.config.world.start
        odom = start.compose(Pose2D(obs.odom.x, obs.odom.y, obs.odom.yaw))
        pose = obs.pose
        est = start.compose(pose).as_tuple() if pose else (math.nan,) * 3
        rec.trajectory.append(TrajectoryRow(now, truth.x, truth.y, truth.yaw, *odom.as_tuple(),
                                            *est, cmd.linear_x, cmd.angular_z))
        coverage = None
        if now >= self._next_coverage - 1e-9:
            coverage = self.scorer.coverage(_stack_map(obs))
            rec.coverage_t.append(now)
            rec.coverage.append(coverage)
            self._next_coverage += COVERAGE_PERIOD_S
            if self.progress is not None:
                wall = time.perf_counter() - self.start_wall
                try:
                    self.progress(now, coverage, now / wall if wall > 0 else 0.0)
                except OSError:  # the terminal it draws on is gone (a dropped ssh): go on
                    self.progress = None
        bumps = self.referee.bumps
        if self.watchers.observers:  # (the frame, and the controller's status, only if watched)
            self.watchers.on_step(
                StepFrame(now, truth, obs, cmd, self._status(), coverage,
                          tuple(bumps[self._bumps_seen:]))
            )
        self._bumps_seen = len(bumps)
        self.referee.observe(sim.advance(self.period_s))
        self.steps_left -= 1
        return cmd

    # -- what a caller that steps the contest itself (the Gymnasium env) may read --------
    def mark(self) -> int:
        """A bookmark in the referee's samples, for :meth:`events_since`."""
        return self.referee.sample_count

    def events_since(self, mark: int) -> StepEvents:
        """What the referee saw since ``mark``: seconds of speed violation and the new
        contact episodes (collisions and low-wall bumps)."""
        referee = self.referee
        new = tuple(referee.bumps[self._events_bumps:])
        self._events_bumps = len(referee.bumps)
        return StepEvents(referee.violation_s(mark), new)

    def true_pose(self) -> Pose2D:
        """The robot's true pose in the world (ground truth: for pictures and scores)."""
        truth = self.sim.truth()
        return Pose2D(truth.x, truth.y, truth.yaw)

    def close(self, status: RunStatus = RunStatus.COMPLETED,
              error: str | None = None) -> RunRecord:
        """End the run as :func:`run_contest` does: at the time limit the referee sees
        the stop (:meth:`stop_at_limit`), then :meth:`finish`; the record."""
        if status == RunStatus.COMPLETED and self.time_up:
            self.stop_at_limit()
        return self.finish(status, error)

    def stop_at_limit(self) -> None:
        """Time is up: command zero and let the referee see whether the robot still moves."""
        rec, sim = self.record, self.sim
        rec.sim_time_s = sim.time
        rec.coverage_t.append(sim.time)
        rec.coverage.append(self.scorer.coverage(self.mapper.grid()))
        sim.command(Twist())
        for _ in range(int(round(AFTER_LIMIT_S / self.period_s))):
            sim.command(Twist())
            self.referee.observe(sim.advance(self.period_s))

    def finish(self, status: RunStatus, error: str | None = None,
               trace: str | None = None) -> RunRecord:
        """Stop the robot, compute the metrics and tell the observers; the record."""
        rec, sim, config = self.record, self.sim, self.config
        rec.status, rec.error, rec.traceback = status, error, trace
        if status != RunStatus.COMPLETED:
            sim.command(Twist())
            with _ignore_interrupt():
                self.referee.observe(sim.advance(self.period_s))
        tampering = self.referee.tampering()
        if tampering is not None and status in (RunStatus.COMPLETED, RunStatus.CONTROLLER_ERROR):
            rec.status = RunStatus.TAMPERED
            rec.error = f"{tampering}: something moved the robot from outside the simulation"
        rec.sim_time_s = min(sim.time, config.time_limit_s)
        rec.wall_time_s = time.perf_counter() - self.start_wall
        user_mapper = status == RunStatus.CONTROLLER_ERROR and is_users(self.mapper)
        try:
            rec.final_map = self.mapper.grid()
        except Exception:  # the user's mapper failed: its last map is the one it gave
            if not user_mapper:
                raise
            rec.final_map = None if self._obs is None else self._obs.map
        rec.explored_at_s = _explored_at(self.controller, config.time_limit_s)
        if isinstance(self.mapper, ClosesLoops) and isinstance(self.mapper.loop_closures, int):
            rec.loop_closures = self.mapper.loop_closures
            try:
                rec.loop_segments = [(float(t), float(x0), float(y0), float(x1), float(y1))
                                     for t, x0, y0, x1, y1 in self.mapper.loop_segments()]
            except Exception:  # a user's mapper's picture must not lose the run
                rec.loop_segments = []
        try:
            rec.best_trajectory = _best_trajectory(self.mapper, config.world.start)
        except Exception:
            if not user_mapper:
                raise
            rec.best_trajectory = None
        rec.metrics = compute_metrics(rec, self.referee, self.scorer)
        with _ignore_interrupt():
            self.watchers.on_end(rec)
        return rec


def run_contest(
    config: RunConfig,
    controller: Controller,
    mapper: Mapper,
    observers: Sequence[RunObserver] = (),
    progress: Progress | None = None,
    stop: StopSignals | None = None,
) -> RunRecord:
    """Play one contest with ``controller`` and return its record.

    Never raises for controller faults: the record's status says what happened. A
    ``KeyboardInterrupt`` ends the run with status ``interrupted``; the record is
    still complete up to that point; so do SIGTERM, SIGHUP and the other signals of
    :mod:`~turtlescout.contest.signals` (``stop`` handles them; pass one that stays
    active while the caller writes the outputs: a signal after the contest is held
    until its block ends).
    """
    stop = stop or StopSignals()
    status, error, trace = RunStatus.COMPLETED, None, None
    with stop:
        contest = Contest(config, controller, mapper, observers, progress, stop)
        if isinstance(controller, StartsAhead):  # in its own process, loading meanwhile
            controller.wait_started()
        try:
            contest.start()
            while not contest.time_up:
                obs = contest.sense()
                contest.act(contest.decide(obs))
            contest.stop_at_limit()
        except ControllerError as exc:
            status, error = RunStatus.CONTROLLER_ERROR, str(exc)
            trace = exc.traceback or traceback.format_exc()
        except KeyboardInterrupt:
            status, received = RunStatus.INTERRUPTED, stop.received
            error = ("interrupted by the user" if received is None or received == signal.SIGINT
                     else f"interrupted by {signal_name(received)}")
        except Exception as exc:  # a fault of ours: keep what we have, report it
            status, error, trace = RunStatus.CRASHED, repr(exc), traceback.format_exc()
        # The contest is over: a signal from now on waits until the outputs are written.
        stop.hold()
        contest.record.stop_signal = stop.received
        return contest.finish(status, error, trace)


def check_governor(mode: str) -> None:
    """Raise :class:`InputError` unless ``mode`` is one of :data:`GOVERNOR_MODES`."""
    if mode not in GOVERNOR_MODES:
        raise InputError(f"unknown governor mode '{mode}' "
                         f"(expected {', '.join(GOVERNOR_MODES)})")


def check_time_limit(value: object, name: str = "time_limit_s",
                     control_period_s: float = DEFAULT_CONTEST.rules.control_period_s) -> None:
    """Raise :class:`InputError` for a time limit shorter than one control period.

    A contest is played in control periods (2021: 0.1 s); a shorter one would have
    no step, and the referee no sample before its end. Other bad values (not a number,
    not > 0) are :func:`turtlescout.api.check_settings`' to refuse.
    """
    number = as_number(value)
    if number is not None and 0 < number < control_period_s - 1e-12:
        raise InputError(f"{name}: must be at least one control period "
                         f"({control_period_s:g} s), got {value:g}")


def make_governor(rules: ContestRules, robot: RobotDescription,
                  mode: str) -> SpeedGovernor | bool:
    """The speed governor of ``mode`` (:data:`GOVERNOR_MODES`) for ``rules`` and
    ``robot``; False for ``off``.

    Raises :class:`InputError` for an unknown mode, or a time limit it cannot govern
    (shorter than one control period: :func:`check_time_limit`).
    """
    check_governor(mode)
    check_time_limit(rules.time_limit_s, control_period_s=rules.control_period_s)
    if mode == "off":
        return False
    return SpeedGovernor(rules, robot, GovernorConfig(hidden_low_walls=mode == "strict"))


def robot_stack(controller: Controller | None, mapper: Mapper, *, seed: int,
                rules: ContestRules, robot: RobotDescription, governor: str) -> RobotStack:
    """The robot stack of a run: ``controller`` (reset with the run's
    :class:`ControllerInfo` by the stack's ``start()``), ``mapper``, and the governor of
    mode ``governor``. A contest builds its stack here, and so does ``ros drive`` for a
    real robot.
    """
    info = ControllerInfo(seed, rules, robot, governor)
    return RobotStack(controller, mapper, info, make_governor(rules, robot, governor))


def _stack_map(obs: Observation) -> OccupancyGrid:
    """The map of an observation the robot stack made (it always has the mapper's)."""
    if obs.map is None:
        raise TypeError("the observation has no map")
    return obs.map


def _best_trajectory(mapper: Mapper, start: Pose2D) -> np.ndarray | None:
    """The mapper's winning-particle trajectory placed in the world (None if it has none)."""
    history = mapper.trajectory() if isinstance(mapper, KeepsTrajectory) else None
    if history is None:
        return None
    rows = np.asarray(history, dtype=float).reshape(-1, 4)
    return np.array([(t, *start.compose(Pose2D(x, y, yaw)).as_tuple())
                     for t, x, y, yaw in rows]).reshape(-1, 4)


def pose_errors(trajectory: list[TrajectoryRow]) -> tuple[float | None, float | None]:
    """RMS and final distance between the estimated and the true position (m)."""
    traj = np.asarray(trajectory, dtype=float).reshape(-1, len(TrajectoryRow._fields))
    if len(traj) == 0:
        return None, None
    col = TrajectoryRow._fields.index
    err = np.hypot(traj[:, col("est_x")] - traj[:, col("true_x")],
                   traj[:, col("est_y")] - traj[:, col("true_y")])
    err = err[np.isfinite(err)]
    if len(err) == 0:
        return None, None
    return float(np.sqrt(np.mean(err**2))), float(err[-1])


def _explored_at(controller: Controller | None, time_limit_s: float) -> float | None:
    """When the controller says it had explored the arena: a time within the contest
    (0 to the time limit, s), else None (a negative, non-finite or later one is no
    claim a contest can record)."""
    try:  # (a property that raises makes even isinstance raise)
        if not isinstance(controller, ReportsExploration):
            return None
        value = as_number(controller.explored_at_s)
    except Exception:  # a property that raises
        return None
    if value is None or not math.isfinite(value):
        return None
    return value if 0.0 <= value <= time_limit_s + 1e-9 else None


class _ignore_interrupt:
    """A block that a ``KeyboardInterrupt`` ends quietly (the rest of the run goes on)."""

    def __enter__(self) -> _ignore_interrupt:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb_: TracebackType | None) -> bool:
        return exc_type is KeyboardInterrupt


def _none_if_nan(v: float | None) -> float | None:
    return None if v is None or (isinstance(v, float) and not math.isfinite(v)) else v


def compute_metrics(rec: RunRecord, referee: Referee, scorer: Scorer) -> Metrics:
    """The ``metrics.json`` values of a finished run, judged by its ``referee`` and
    ``scorer``.

    Its settings and status, coverage and T90/T95/T99 (s), map accuracy, pose errors (m),
    the referee's path, speed-violation and collision figures, and the bumps.
    """
    cfg = rec.config
    cov_t, cov = rec.coverage_t, rec.coverage
    final_cov = scorer.coverage(rec.final_map) if rec.final_map is not None else 0.0
    accuracy = scorer.map_accuracy(rec.final_map) if rec.final_map is not None else math.nan
    rmse, final = pose_errors(rec.trajectory)
    judged = referee.summary()
    metrics = Metrics(
        status=str(rec.status),
        world=cfg.world.source or cfg.world.name,
        world_name=cfg.world.name,
        contest=cfg.contest,
        robot=cfg.robot.name,
        controller=cfg.controller_name,
        mapper=cfg.mapper_name,
        mapper_profile=rec.mapper_profile,
        odometry_noise=cfg.odometry_noise,
        seed=cfg.seed,
        time_limit_s=cfg.time_limit_s,
        sim_time_s=round(rec.sim_time_s, 3),
        wall_time_s=round(rec.wall_time_s, 3),
        realtime_factor=round(rec.sim_time_s / rec.wall_time_s, 1) if rec.wall_time_s else 0.0,
        coverage=round(final_cov, 4),
        explorable_m2=round(scorer.explorable_m2, 3),
        enclosed=bool(scorer.enclosed),
        coverage_curve=[[round(t, 2), round(c, 4)] for t, c in zip(cov_t, cov, strict=True)],
        t90_s=first_time_reaching(cov_t, cov, 0.90),
        t95_s=first_time_reaching(cov_t, cov, 0.95),
        t99_s=first_time_reaching(cov_t, cov, 0.99),
        map_accuracy=_none_if_nan(round(accuracy, 4) if math.isfinite(accuracy) else accuracy),
        governor=cfg.governor,
        explored_at_s=None if rec.explored_at_s is None else round(rec.explored_at_s, 2),
        pose_rmse_m=None if rmse is None else round(rmse, 4),
        final_pose_error_m=None if final is None else round(final, 4),
        # (key by key: mypy's --strict takes no ** of a TypedDict into another)
        path_length_m=judged["path_length_m"],
        max_speed_mps=judged["max_speed_mps"],
        speed_violation_s=judged["speed_violation_s"],
        speed_violation_fast_s=judged["speed_violation_fast_s"],
        speed_violation_near_s=judged["speed_violation_near_s"],
        visible_collisions=judged["visible_collisions"],
        invisible_bumps=judged["invisible_bumps"],
        moved_after_limit_m=judged["moved_after_limit_m"],
        bumps=[BumpRecord(t=round(b.time, 2), x=round(b.x, 3), y=round(b.y, 3),
                          obstacle=b.obstacle, visible=b.visible)
               for b in referee.bumps],
    )
    if rec.loop_closures is not None:
        metrics["loop_closures"] = rec.loop_closures
    if rec.error:
        metrics["error"] = rec.error
    return metrics
