"""Play one contest: simulator -> messages -> robot stack, watched by the referee.

Every output is written even when the controller fails or the run is interrupted.
"""

from __future__ import annotations

import json
import math
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from turtlescout import turtlebot2 as tb
from turtlescout.contest.observers import ObserverGroup, RunObserver, StepFrame, controller_status
from turtlescout.contest.referee import Referee, RefereeConfig
from turtlescout.contest.scoring import Scorer, first_time_reaching
from turtlescout.errors import InputError
from turtlescout.msgs import OccupancyGrid, Twist
from turtlescout.outputs.replay_data import ReplayData, ReplayRecorder
from turtlescout.robot.controllers.base import DEFAULT_CONTROLLER, ControllerInfo, load_controller
from turtlescout.robot.mapping.base import DEFAULT_MAPPER, make_mapper
from turtlescout.robot.safety.governor import GovernorConfig, SpeedGovernor
from turtlescout.robot.stack import ControllerError, RobotStack
from turtlescout.sim.simulator import SimConfig, Simulator
from turtlescout.world.model import World

CONTROL_PERIOD_S = 1.0 / tb.CONTROL_RATE_HZ
# strict: assume unseen low walls anywhere (0.1 m/s); scan: trust the robot's own data
# (up to 0.25 m/s); off: no governor. See turtlescout.robot.safety.governor.
GOVERNOR_MODES = ("strict", "scan", "off")
COVERAGE_PERIOD_S = 1.0
AFTER_LIMIT_S = 2.0  # keep simulating this long after the stop, to see if it still moves


@dataclass
class RunConfig:
    """What to play. ``controller`` is a built-in name or ``module:Class``."""

    world: World
    controller: str = DEFAULT_CONTROLLER
    mapper: str = DEFAULT_MAPPER
    odometry_noise: str = "gazebo"
    seed: int = 0
    time_limit_s: float = tb.TIME_LIMIT_S
    scan_noise_std: float = 0.0
    governor: str = "strict"  # strict, scan or off; see GOVERNOR_MODES
    referee: RefereeConfig | None = None


@dataclass
class RunRecord:
    """Everything recorded during a run, enough to write every output."""

    config: RunConfig
    status: str = "running"
    error: str | None = None
    traceback: str | None = None
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    trajectory: list[tuple[float, ...]] = field(default_factory=list)
    coverage_t: list[float] = field(default_factory=list)
    coverage: list[float] = field(default_factory=list)
    final_map: OccupancyGrid | None = None
    referee: Referee | None = None
    scorer: Scorer | None = None
    metrics: dict = field(default_factory=dict)
    replay: ReplayData | None = None  # what report.html animates
    explored_at_s: float | None = None  # when the controller declared the arena explored
    # The SLAM's final best particle's trajectory (t, x, y, yaw) in the world, if any.
    best_trajectory: np.ndarray | None = None


# All poses in the world frame; odometry and the estimate placed there by the start pose.
TRAJECTORY_COLUMNS = (
    "t", "true_x", "true_y", "true_yaw", "odom_x", "odom_y", "odom_yaw",
    "est_x", "est_y", "est_yaw", "cmd_linear", "cmd_angular",
)


def to_world(world: World, x: float, y: float, yaw: float) -> tuple[float, float, float]:
    """A pose of the robot's odom/map frame placed in the world by the start pose."""
    s = world.start
    c, sn = math.cos(s.yaw), math.sin(s.yaw)
    wyaw = math.atan2(math.sin(yaw + s.yaw), math.cos(yaw + s.yaw))
    return s.x + c * x - sn * y, s.y + sn * x + c * y, wyaw


def play(
    config: RunConfig, progress=None, observers: list[RunObserver] | None = None
) -> RunRecord:
    """Run one contest and return its record (never raises for controller faults).

    ``progress`` is called as ``progress(sim_time, coverage, realtime_factor)`` about
    once per simulated second; ``observers`` see every control step. A
    ``KeyboardInterrupt`` ends the run with status ``interrupted``; the record is
    still complete up to that point.
    """
    start_wall = time.perf_counter()
    rec = RunRecord(config)
    world = config.world
    referee_cfg = config.referee or RefereeConfig(time_limit_s=config.time_limit_s)
    rec.referee = Referee(world, referee_cfg)
    rec.scorer = Scorer(world)
    sim = Simulator(
        world,
        SimConfig(config.odometry_noise, config.scan_noise_std, seed=config.seed),
    )
    mapper = make_mapper(config.mapper, seed=config.seed)
    controller = load_controller(config.controller)
    info = ControllerInfo(config.seed, config.time_limit_s, CONTROL_PERIOD_S, config.governor)
    governor = make_governor(config)
    recorder = ReplayRecorder()  # always on: report.html needs it
    watchers = ObserverGroup([recorder, *(observers or [])])
    try:
        watchers.on_start(config)
        stack = RobotStack(controller, mapper, info, governor)
        _loop(sim, stack, rec, progress, watchers, start_wall)
        rec.status = "completed"
    except ControllerError as exc:
        rec.status, rec.error, rec.traceback = "controller-error", str(exc), traceback.format_exc()
    except KeyboardInterrupt:
        rec.status, rec.error = "interrupted", "interrupted by the user"
    except Exception as exc:  # a fault of ours: keep what we have, report it
        rec.status, rec.error, rec.traceback = "crashed", repr(exc), traceback.format_exc()
    finally:
        if rec.status != "completed":
            sim.command(Twist())
            with _ignore_interrupt():
                rec.referee.observe(sim.advance(CONTROL_PERIOD_S))
        rec.sim_time_s = min(sim.time, config.time_limit_s)
        rec.wall_time_s = time.perf_counter() - start_wall
        rec.final_map = mapper.grid()
        rec.explored_at_s = getattr(controller, "explored_at_s", None)
        rec.best_trajectory = _best_trajectory(mapper, config.world)
        rec.metrics = compute_metrics(rec)
        with _ignore_interrupt():
            watchers.on_end(rec)
        rec.replay = recorder.data
    return rec


def make_governor(config: RunConfig) -> SpeedGovernor | bool:
    """The speed governor of a run, from ``config.governor``."""
    if config.governor not in GOVERNOR_MODES:
        raise InputError(f"--governor: unknown mode '{config.governor}' "
                         f"(expected {', '.join(GOVERNOR_MODES)})")
    if config.governor == "off":
        return False
    return SpeedGovernor(GovernorConfig(time_limit_s=config.time_limit_s,
                                        hidden_low_walls=config.governor == "strict"))


def _best_trajectory(mapper, world: World) -> np.ndarray | None:
    """The mapper's winning-particle trajectory placed in the world (None if it has none)."""
    history = getattr(mapper, "trajectory", None)
    if not callable(history):
        return None
    rows = np.asarray(history(), dtype=float).reshape(-1, 4)
    return np.array([(t, *to_world(world, x, y, yaw)) for t, x, y, yaw in rows]).reshape(-1, 4)


def trajectory_table(rec: RunRecord) -> tuple[np.ndarray, tuple[str, ...]]:
    """The rows of ``trajectory.csv`` and their column names.

    With a SLAM mapper, ``best_x, best_y, best_yaw`` follow the final winning
    particle's trajectory (held from each of its scans to the next; NaN before the first).
    """
    traj = np.asarray(rec.trajectory, dtype=float).reshape(-1, len(TRAJECTORY_COLUMNS))
    best = rec.best_trajectory
    if best is None:
        return traj, TRAJECTORY_COLUMNS
    if len(best) == 0:  # the mapper never took a scan (an open floor, say)
        held = np.full((len(traj), 3), np.nan)
    else:
        k = np.searchsorted(best[:, 0], traj[:, 0], side="right") - 1
        held = np.where((k >= 0)[:, None], best[np.maximum(k, 0), 1:4], np.nan)
    return np.hstack([traj, held]), (*TRAJECTORY_COLUMNS, "best_x", "best_y", "best_yaw")


def pose_errors(trajectory: list[tuple[float, ...]]) -> tuple[float | None, float | None]:
    """RMS and final distance between the estimated and the true position (m)."""
    traj = np.asarray(trajectory, dtype=float).reshape(-1, len(TRAJECTORY_COLUMNS))
    if len(traj) == 0:
        return None, None
    err = np.hypot(traj[:, 7] - traj[:, 1], traj[:, 8] - traj[:, 2])
    err = err[np.isfinite(err)]
    if len(err) == 0:
        return None, None
    return float(np.sqrt(np.mean(err**2))), float(err[-1])


class _ignore_interrupt:
    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb_):
        return exc_type is KeyboardInterrupt


def _loop(
    sim: Simulator,
    stack: RobotStack,
    rec: RunRecord,
    progress,
    watchers: ObserverGroup,
    start_wall: float,
) -> None:
    cfg = rec.config
    world = cfg.world
    limit = cfg.time_limit_s
    next_coverage = 0.0
    n_steps = int(round(limit / CONTROL_PERIOD_S))
    for _ in range(n_steps):
        now = sim.time
        odom = sim.odometry()
        result = stack.step(now, sim.scan(), sim.bumpers(), odom)
        cmd = result.command
        sim.command(cmd)
        truth = sim.truth()
        pose = result.observation.pose
        est = to_world(world, pose.x, pose.y, pose.yaw) if pose else (math.nan,) * 3
        rec.trajectory.append(
            (now, truth.x, truth.y, truth.yaw, *to_world(world, odom.x, odom.y, odom.yaw), *est,
             cmd.linear_x, cmd.angular_z)
        )
        coverage = None
        if now >= next_coverage - 1e-9:
            coverage = rec.scorer.coverage(result.observation.map)
            rec.coverage_t.append(now)
            rec.coverage.append(coverage)
            next_coverage += COVERAGE_PERIOD_S
            if progress is not None:
                wall = time.perf_counter() - start_wall
                progress(now, coverage, now / wall if wall > 0 else 0.0)
        watchers.on_step(
            StepFrame(now, truth, result.observation, cmd, controller_status(stack.controller),
                      coverage)
        )
        rec.referee.observe(sim.advance(CONTROL_PERIOD_S))
    # Time is up: the robot is commanded to zero; the referee sees whether it still moves.
    rec.sim_time_s = sim.time
    rec.coverage_t.append(sim.time)
    rec.coverage.append(rec.scorer.coverage(stack.mapper.grid()))
    sim.command(Twist())
    for _ in range(int(round(AFTER_LIMIT_S / CONTROL_PERIOD_S))):
        sim.command(Twist())
        rec.referee.observe(sim.advance(CONTROL_PERIOD_S))


def _none_if_nan(v):
    return None if v is None or (isinstance(v, float) and not math.isfinite(v)) else v


def compute_metrics(rec: RunRecord) -> dict:
    cfg = rec.config
    scorer = rec.scorer
    cov_t, cov = rec.coverage_t, rec.coverage
    final_cov = scorer.coverage(rec.final_map) if rec.final_map is not None else 0.0
    accuracy = scorer.map_accuracy(rec.final_map) if rec.final_map is not None else math.nan
    metrics = {
        "status": rec.status,
        "world": cfg.world.source or cfg.world.name,
        "world_name": cfg.world.name,
        "controller": cfg.controller,
        "mapper": cfg.mapper,
        "odometry_noise": cfg.odometry_noise,
        "seed": cfg.seed,
        "time_limit_s": cfg.time_limit_s,
        "sim_time_s": round(rec.sim_time_s, 3),
        "wall_time_s": round(rec.wall_time_s, 3),
        "realtime_factor": round(rec.sim_time_s / rec.wall_time_s, 1) if rec.wall_time_s else 0.0,
        "coverage": round(final_cov, 4),
        "explorable_m2": round(scorer.explorable_m2, 3),
        "enclosed": bool(scorer.enclosed),
        "coverage_curve": [[round(t, 2), round(c, 4)] for t, c in zip(cov_t, cov, strict=True)],
        "t90_s": first_time_reaching(cov_t, cov, 0.90),
        "t95_s": first_time_reaching(cov_t, cov, 0.95),
        "t99_s": first_time_reaching(cov_t, cov, 0.99),
        "map_accuracy": _none_if_nan(round(accuracy, 4) if math.isfinite(accuracy) else accuracy),
        "governor": cfg.governor,
        "explored_at_s": None if rec.explored_at_s is None else round(rec.explored_at_s, 2),
    }
    rmse, final = pose_errors(rec.trajectory)
    metrics["pose_rmse_m"] = None if rmse is None else round(rmse, 4)
    metrics["final_pose_error_m"] = None if final is None else round(final, 4)
    metrics.update(rec.referee.summary())
    metrics["bumps"] = [
        {"t": round(b.time, 2), "x": round(b.x, 3), "y": round(b.y, 3), "obstacle": b.obstacle,
         "visible": b.visible}
        for b in rec.referee.bumps
    ]
    if rec.error:
        metrics["error"] = rec.error
    return metrics


def write_outputs(rec: RunRecord, out_dir: Path) -> None:
    """Write metrics.json, map.pgm/.yaml, trajectory.csv, report.png, report.html (and the
    traceback)."""
    from turtlescout.outputs.html_report import save_html_report
    from turtlescout.outputs.mapfiles import write_ros_map
    from turtlescout.outputs.report import save_report

    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "metrics.json").write_text(json.dumps(rec.metrics, indent=1) + "\n")
    if rec.traceback:
        (out_dir / "traceback.txt").write_text(rec.traceback)
    if rec.final_map is not None:
        write_ros_map(rec.final_map, out_dir / "map")
    table, columns = trajectory_table(rec)
    np.savetxt(
        out_dir / "trajectory.csv", table, delimiter=",", fmt="%.5f",
        header=",".join(columns), comments="",
    )
    save_report(rec, out_dir / "report.png")
    save_html_report(rec, out_dir / "report.html")
