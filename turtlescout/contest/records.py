"""What a run is asked to do and what it recorded: plain data, imported by every caller.

This module imports nothing else of the package, so the runner, the outputs, the
benchmarks and the API can all share these types without an import circle.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING, Any, NamedTuple

if TYPE_CHECKING:  # annotations only
    import numpy as np

    from turtlescout.contest.referee import Referee
    from turtlescout.contest.scoring import Scorer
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
    if isinstance(label := getattr(spec, "label", None), str):  # e.g. "ros1 node (./contest1)"
        return label
    cls = spec if isinstance(spec, type) else type(spec)
    return f"{cls.__module__}:{cls.__qualname__}"


def mapper_label(metrics: dict) -> str:
    """The mapper of a run's metrics with its profile, e.g. ``gmapping [course, 80
    particles]``."""
    profile = metrics.get("mapper_profile")
    return f"{metrics.get('mapper')} [{profile}]" if profile else str(metrics.get("mapper"))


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


@dataclass
class RunRecord:
    """Everything recorded during a run, enough to write every output."""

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
    referee: Referee | None = None
    scorer: Scorer | None = None
    metrics: dict = field(default_factory=dict)
    explored_at_s: float | None = None  # when the controller declared the arena explored
    stop_signal: int | None = None  # the signal (SIGINT, SIGTERM, ...) that interrupted it
    # The SLAM's final best particle's trajectory (t, x, y, yaw) in the world, if any.
    best_trajectory: np.ndarray | None = None
