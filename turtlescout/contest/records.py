"""What a run is asked to do and what it recorded: plain data, imported by every caller.

This module imports nothing else of the package but the declared capabilities (a
module that imports nothing), so the runner, the outputs, the benchmarks and the API
can all share these types without an import circle.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING, Any, NamedTuple, NotRequired, TypedDict

from turtlescout.robot.capabilities import label_of

if TYPE_CHECKING:  # annotations only
    import numpy as np

    from turtlescout.descriptions import RobotDescription
    from turtlescout.msgs import OccupancyGrid
    from turtlescout.rulebook import ContestRules
    from turtlescout.world.model import World


class RunStatus(StrEnum):
    """How a run (or a benchmark job) ended. The value is what ``metrics.json`` says."""

    RUNNING = "running"
    COMPLETED = "completed"
    CONTROLLER_ERROR = "controller-error"  # the controller raised or sent a bad command
    TAMPERED = "tampered"  # the robot moved as no robot can: something wrote the simulator
    INTERRUPTED = "interrupted"  # Ctrl-C, SIGTERM, SIGHUP (see turtlescout.contest.signals)
    CRASHED = "crashed"  # a fault of turtlescout's
    TIMEOUT = "timeout"  # bench only: the job exceeded its wall-time budget
    WORKER_DIED = "worker-died"  # bench only: the worker process vanished (or froze)
    BAD_WORLD = "bad-world"  # bench only: the job's world file could not be loaded


@dataclass
class RunConfig:
    """What to play: the world, the controller and mapper, the contest (its name, its
    rules and its robot) and the run's settings.

    ``controller`` and ``mapper`` are what the caller gave: a built-in name, a
    ``module:Class`` string, a class or an instance (see :func:`turtlescout.play`).
    ``rules`` and ``robot`` are the one source of every rule and robot number the run
    uses: the simulator, the robot stack, the referee and the scorer read them here.
    """

    world: World
    controller: Any
    mapper: Any
    contest: str
    rules: ContestRules
    robot: RobotDescription
    odometry_noise: str = "gazebo"
    seed: int = 0
    scan_noise_std: float = 0.0
    governor: str = "strict"  # strict, scan or off

    @property
    def time_limit_s(self) -> float:
        return self.rules.time_limit_s

    @property
    def controller_name(self) -> str:
        return spec_name(self.controller)

    @property
    def mapper_name(self) -> str:
        return spec_name(self.mapper)


def spec_name(spec: Any) -> str:
    """A readable name for a controller or mapper spec: the name, or ``module:Class``."""
    if isinstance(spec, str):
        return spec
    if (label := label_of(spec)) is not None:  # e.g. "ros1 node (./contest1)"
        return label
    cls = spec if isinstance(spec, type) else type(spec)
    return f"{cls.__module__}:{cls.__qualname__}"


def mapper_label(metrics: Mapping[str, object]) -> str:
    """The mapper of a run's metrics with its profile, e.g. ``gmapping [course, 80
    particles]``."""
    profile = metrics.get("mapper_profile")
    return f"{metrics.get('mapper')} [{profile}]" if profile else str(metrics.get("mapper"))


class BumpRecord(TypedDict):
    """One contact episode the referee counted: when (s) and where (world, m), which
    obstacle (its index) and whether the scan sees it (a collision) or not (a bump)."""

    t: float
    x: float
    y: float
    obstacle: int
    visible: bool


class RefereeSummary(TypedDict):
    """The referee's figures, from ground truth (speeds judged as in
    :mod:`turtlescout.contest.referee`)."""

    path_length_m: float  # driven within the time limit
    max_speed_mps: float
    speed_violation_s: float  # time over either speed rule
    speed_violation_fast_s: float  # over the top speed
    speed_violation_near_s: float  # over the near-obstacle speed while near one
    visible_collisions: int  # contacts with obstacles the scan sees
    invisible_bumps: int  # contacts with low ones it does not
    moved_after_limit_m: float  # after the time limit (the rules ask for a stop)


class Metrics(RefereeSummary):
    """What ``metrics.json`` holds, field by field (the one place they are defined)."""

    status: str  # a RunStatus value
    world: str  # the world file, or the arena's name
    world_name: str
    contest: str  # the contest profile, e.g. mie443-2021
    robot: str  # the robot description's name, e.g. turtlebot2
    controller: str
    mapper: str
    mapper_profile: str | None  # the mapper's parameter profile, if it names one
    odometry_noise: str
    seed: int
    time_limit_s: float
    sim_time_s: float
    wall_time_s: float  # without the controller's start (reset(), a ROS node joining)
    realtime_factor: float  # sim over wall time
    coverage: float  # fraction of the explorable area the final map knows
    explorable_m2: float
    enclosed: bool  # whether obstacles close off the free space around the start
    coverage_curve: list[list[float]]  # [t, coverage] once per simulated second
    t90_s: float | None  # first time coverage reached 90 % (None: never)
    t95_s: float | None
    t99_s: float | None
    map_accuracy: float | None  # agreement of the final map with the truth
    governor: str
    explored_at_s: float | None  # when the controller said it had explored the arena
    pose_rmse_m: float | None  # of the mapper's pose estimate against the truth
    final_pose_error_m: float | None
    bumps: list[BumpRecord]
    loop_closures: NotRequired[int]  # loop-closure edges a graph mapper accepted
    error: NotRequired[str]  # the run's error, one line
    output_errors: NotRequired[dict[str, str]]  # output file -> why it could not be written


class TrajectoryRow(NamedTuple):
    """One control step of ``RunRecord.trajectory``: every pose in the world frame.

    Odometry and the estimate are placed in the world by the start pose.
    """

    t: float
    true_x: float
    true_y: float
    true_yaw: float
    odom_x: float
    odom_y: float
    odom_yaw: float
    est_x: float
    est_y: float
    est_yaw: float
    cmd_linear: float
    cmd_angular: float


@dataclass(frozen=True)
class Bump:
    """One contact episode with an obstacle (ground truth, as the referee counts it):
    ``visible`` when the scan sees the obstacle (a collision), else a low-wall bump."""

    time: float
    x: float
    y: float
    obstacle: int
    visible: bool


@dataclass(frozen=True)
class ExplorableArea:
    """The scorer's explorable cells: ``mask[i, j]`` is the cell whose centre is at
    ``(x0 + (j + 0.5) * resolution, y0 + (i + 0.5) * resolution)`` in the world (m)."""

    x0: float
    y0: float
    resolution: float
    mask: np.ndarray


@dataclass
class RunRecord:
    """Everything recorded during a run, enough to write every output: plain data
    (the live referee and scorer stay with the :class:`~turtlescout.contest.runner.Contest`
    that judged it)."""

    config: RunConfig
    status: RunStatus = RunStatus.RUNNING
    error: str | None = None
    traceback: str | None = None
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    trajectory: list[TrajectoryRow] = field(default_factory=list)
    coverage_t: list[float] = field(default_factory=list)
    coverage: list[float] = field(default_factory=list)
    final_map: OccupancyGrid | None = None
    mapper_profile: str | None = None  # the mapper's parameter profile, if it names one
    loop_closures: int | None = None  # a graph mapper's accepted loop closures
    # ... and where they are: t, x0, y0, x1, y1 (map frame), for the report
    loop_segments: list[tuple[float, float, float, float, float]] = field(
        default_factory=list)
    bumps: list[Bump] = field(default_factory=list)  # as the referee counted them so far
    explorable: ExplorableArea | None = None  # the scorer's, from the run's start
    metrics: Metrics | dict[str, Any] = field(default_factory=dict)  # once finished: Metrics
    explored_at_s: float | None = None  # when the controller declared the arena explored
    stop_signal: int | None = None  # the signal (SIGINT, SIGTERM, ...) that interrupted it
    # The SLAM's final best particle's trajectory (t, x, y, yaw) in the world, if any.
    best_trajectory: np.ndarray | None = None
