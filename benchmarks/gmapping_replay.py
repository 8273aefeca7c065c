"""GMapping replayed offline on the recorded inputs of six default runs of commit 22ebc3f.

    python3 benchmarks/gmapping_replay.py [--inputs runs/replay-22ebc3f] [--particles 80]
                                          [--profiles gmapping,gmapping-plus] [--workers 2]

Issue 16 built the real slam_gmapping C++ node (unchanged sources, the course's launch
parameters) and fed it ROS bags of the six default runs (``frontier`` + ``gmapping``)
that commit 22ebc3f plays on arena seeds 200-202 with ``gazebo`` and ``realistic``
odometry, 900 s. This benchmark replays the same inputs into turtlescout's mappers:
that run's trajectory drives them, not their own maps. Missing inputs are recorded
first: a git worktree of 22ebc3f plays each run with
``benchmarks/gmapping_replay_record.py`` (about 15 s each).

Every map is scored by the current :class:`~turtlescout.contest.scoring.Scorer`
against the world of the recording (22ebc3f's generator). Printed: map accuracy,
coverage, pose RMSE (the mapper's pose at each update call against the true pose) and
milliseconds per filter update, beside the real node's figures. Target: the faithful
``gmapping`` within 0.03 map accuracy of the real node, 80 particles.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

from turtlescout import play
from turtlescout.contest.scoring import Scorer
from turtlescout.descriptions import TURTLEBOT2
from turtlescout.msgs import BumperStates, LaserScan, OccupancyGrid, Odometry
from turtlescout.robot.mapping.base import DEFAULT_MAPPER, make_mapper
from turtlescout.robot.mapping.gmapping import FAITHFUL, PLUS, GMappingMapper, with_options
from turtlescout.rulebook import DEFAULT_CONTEST, contest_profile
from turtlescout.world.files import load_world, save_world
from turtlescout.world.model import World

COMMIT = "22ebc3f"
RUNS = [(seed, noise) for seed in (200, 201, 202) for noise in ("realistic", "gazebo")]
# The real slam_gmapping node on these inputs (issue 16): map accuracy, coverage.
REAL = {
    (200, "realistic"): {80: (0.905, 0.820), 30: (0.905, 0.782)},
    (200, "gazebo"): {80: (0.887, 0.696), 30: (0.890, 0.690)},
    (201, "realistic"): {80: (0.880, 0.686), 30: (0.897, 0.802)},
    (201, "gazebo"): {80: (0.889, 0.752), 30: (0.894, 0.947)},
    (202, "realistic"): {80: (0.876, 0.739), 30: (0.868, 0.694)},
    (202, "gazebo"): {80: (0.894, 0.783), 30: (0.883, 0.731)},
}
TOLERANCE = 0.03
HERE = Path(__file__).resolve().parent


def profile_params(name: str):
    """``gmapping``, ``gmapping-plus``, or ``gmapping+OPTION[+OPTION...]``."""
    if name == "gmapping":
        return FAITHFUL
    if name == "gmapping-plus":
        return PLUS
    head, *options = name.split("+")
    if head != "gmapping" or not options:
        raise SystemExit(f"--profiles: unknown profile {name!r}")
    return with_options(*options)


# -- recording ---------------------------------------------------------------------
def record_missing(folder: Path, runs: list[str]) -> None:
    missing = [(s, n) for s, n in RUNS
               if f"{s}-{n}" in runs and not (folder / f"{s}-{n}.npz").exists()]
    if not missing:
        return
    folder.mkdir(parents=True, exist_ok=True)
    repo = HERE.parent
    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp) / COMMIT
        subprocess.run(["git", "-C", str(repo), "worktree", "add", "--detach", str(tree),
                        COMMIT], check=True, capture_output=True)
        try:
            for seed, noise in missing:
                print(f"recording {seed}-{noise} at {COMMIT} ...", flush=True)
                subprocess.run([sys.executable, str(HERE / "gmapping_replay_record.py"),
                                "--seed", str(seed), "--noise", noise, "--out", str(folder)],
                               check=True, env={"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin"},
                               cwd=tmp)
        finally:
            subprocess.run(["git", "-C", str(repo), "worktree", "remove", "--force", str(tree)],
                           check=False, capture_output=True)


class RecordingMapper:
    """A mapper that records every ``update`` call before passing it on."""

    def __init__(self, inner):
        self.inner = inner
        self.name, self.profile = inner.name, getattr(inner, "profile", None)
        self.calls: list[tuple] = []

    def update(self, scan, odom, bumpers):
        self.calls.append((scan, odom, (bumpers.left, bumpers.center, bumpers.right)))
        self.inner.update(scan, odom, bumpers)

    def grid(self):
        return self.inner.grid()

    def pose(self):
        return self.inner.pose()

    def trajectory(self, particle=None):
        return self.inner.trajectory(particle)


def record_inputs(world: World, noise: str, path: Path, time_limit_s: float | None = 900.0,
                  controller: str = "frontier", mapper: str = DEFAULT_MAPPER,
                  contest: str = DEFAULT_CONTEST.name, seed: int = 0) -> dict:
    """Play a contest of ``contest`` (its robot; ``time_limit_s`` None: its time limit)
    with the current code and save its mapper inputs to ``path`` (the fields of
    ``gmapping_replay_record.py``, and ``contest``); returns its metrics."""
    rec = RecordingMapper(make_mapper(mapper, seed, robot=contest_profile(contest).robot))
    result = play(world, controller, rec, contest=contest, odometry_noise=noise,
                  time_limit_s=time_limit_s, seed=seed)
    scans = [c[0] for c in rec.calls if c[0] is not None]
    first = scans[0]
    index = np.cumsum([c[0] is not None for c in rec.calls]) - 1
    index[[c[0] is None for c in rec.calls]] = -1
    traj = np.array([(r.t, r.true_x, r.true_y, r.true_yaw) for r in result.record.trajectory])
    final = result.record.final_map
    with tempfile.TemporaryDirectory() as tmp:
        save_world(world, Path(tmp) / "world.yaml")
        world_yaml = (Path(tmp) / "world.yaml").read_text()
    np.savez_compressed(
        path,
        odom=np.array([(o.stamp, o.x, o.y, o.yaw, o.linear_x, o.angular_z,
                        np.nan if o.yaw_variance is None else o.yaw_variance)
                       for _, o, _ in rec.calls]),
        bumpers=np.array([b for _, _, b in rec.calls], dtype=bool), scan_index=index,
        scan_stamp=np.array([sc.stamp for sc in scans]),
        ranges=np.array([sc.ranges for sc in scans], dtype=np.float32),
        angle_min=first.angle_min, angle_max=first.angle_max,
        angle_increment=first.angle_increment, range_min=first.range_min,
        range_max=first.range_max, true_pose=traj, world_yaml=world_yaml,
        metrics_json=json.dumps(result.metrics), map_data=final.data,
        map_origin=(final.origin_x, final.origin_y), map_resolution=final.resolution,
        contest=contest,
    )
    return result.metrics


# -- replaying ---------------------------------------------------------------------
def recorded_calls(d):
    """The ``(scan, odom, bumpers)`` of every recorded mapper call, as messages."""
    geometry = {k: float(d[k]) for k in ("angle_min", "angle_max", "angle_increment",
                                          "range_min", "range_max")}
    odom, bumpers, scan_index, ranges, stamps = (  # each read of d decompresses
        d[k] for k in ("odom", "bumpers", "scan_index", "ranges", "scan_stamp"))
    for i, row in enumerate(odom):
        var = row[6]
        cov = None if not math.isfinite(var) else (0.0,) * 35 + (float(var),)
        msg = Odometry(*map(float, row[:6]), pose_covariance=cov)
        k = int(scan_index[i])
        scan = None
        if k >= 0:
            r = ranges[k]
            r.flags.writeable = False
            scan = LaserScan(float(stamps[k]), ranges=r, **geometry)
        yield scan, msg, BumperStates(*(bool(b) for b in bumpers[i]))


def replay(job: tuple[str, str, int]) -> dict:
    """Replay recorded inputs ``(path, profile, particles)`` into a mapper; its map's
    accuracy and coverage, pose RMSE and filter time."""
    path, profile, particles = job
    d = np.load(path)
    with tempfile.TemporaryDirectory() as tmp:
        world_file = Path(tmp) / f"{Path(path).stem}.yaml"
        world_file.write_text(str(d["world_yaml"]))
        world = load_world(world_file)
    mapper = GMappingMapper(replace(profile_params(profile), particles=particles), seed=0,
                            name=profile, robot=TURTLEBOT2)
    true = d["true_pose"]
    errors = []
    t0 = time.perf_counter()
    for scan, msg, bumpers in recorded_calls(d):
        mapper.update(scan, msg, bumpers)
        # the estimate, placed in the world by the start pose, against the truth
        px, py, _ = mapper.pose_tuple()
        wx, wy = world.start.apply(np.array([px]), np.array([py]))
        j = min(np.searchsorted(true[:, 0], msg.stamp), len(true) - 1)
        errors.append(math.hypot(wx[0] - true[j, 1], wy[0] - true[j, 2]))
    wall = time.perf_counter() - t0
    grid: OccupancyGrid = mapper.grid() if mapper._grid is not None else mapper._build_grid()
    scorer = Scorer(world, TURTLEBOT2)
    recorded = OccupancyGrid(0.0, float(d["map_resolution"]), *map(float, d["map_origin"]),
                             d["map_data"], "map")
    return {
        "run": Path(path).stem, "profile": profile, "particles": particles,
        "map_accuracy": scorer.map_accuracy(grid), "coverage": scorer.coverage(grid),
        "pose_rmse_m": float(np.sqrt(np.mean(np.square(errors)))),
        "ms_per_update": 1e3 * mapper.stats.update_time_s / max(mapper.stats.updates, 1),
        "updates": mapper.stats.updates, "resamples": mapper.stats.resamples,
        "replay_s": wall,
        "online_accuracy": scorer.map_accuracy(recorded),
        "online_coverage": scorer.coverage(recorded),
        "metrics": json.loads(str(d["metrics_json"])),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--inputs", type=Path, default=Path("runs/replay-22ebc3f"))
    parser.add_argument("--particles", type=int, default=80)
    parser.add_argument("--profiles", type=lambda s: s.split(","), default=["gmapping"])
    parser.add_argument("--runs", type=lambda s: s.split(","), default=None,
                        help="e.g. 200-gazebo,201-realistic (default: all six)")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    t0 = time.perf_counter()
    runs = [f"{s}-{n}" for s, n in RUNS if args.runs is None or f"{s}-{n}" in args.runs]
    record_missing(args.inputs, runs)
    jobs = [(str(args.inputs / f"{r}.npz"), p, args.particles)
            for r in runs for p in args.profiles]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(replay, jobs))
    print(f"\n## {len(runs)} default runs of {COMMIT} replayed, {args.particles} particles")
    print("| run | profile | map accuracy | real node | Δ | coverage | real node | "
          "pose RMSE m | ms/update | updates | resamplings |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        seed, noise = r["run"].split("-")
        real = REAL[(int(seed), noise)].get(args.particles)
        ra, rc = real if real else (math.nan, math.nan)
        print(f"| {r['run']} | {r['profile']} | {r['map_accuracy']:.3f} | {ra:.3f} | "
              f"{r['map_accuracy'] - ra:+.3f} | {r['coverage']:.3f} | {rc:.3f} | "
              f"{r['pose_rmse_m']:.3f} | {r['ms_per_update']:.1f} | {r['updates']} | "
              f"{r['resamples']} |")
    for p in args.profiles:
        rs = [r for r in rows if r["profile"] == p]
        deltas = [r["map_accuracy"] - REAL[(int(r["run"].split("-")[0]), r["run"].split("-")[1])]
                  .get(args.particles, (math.nan,))[0] for r in rs]
        within = sum(abs(x) <= TOLERANCE for x in deltas)
        print(f"\n{p}: median accuracy {statistics.median(r['map_accuracy'] for r in rs):.3f}, "
              f"median |Δ| to the real node {statistics.median(abs(x) for x in deltas):.3f}, "
              f"{within} of {len(rs)} within {TOLERANCE}; median "
              f"{statistics.median(r['ms_per_update'] for r in rs):.1f} ms per update")
    online = [r["online_accuracy"] for r in rows if r["profile"] == args.profiles[0]]
    print("\n(the recorded online maps of 22ebc3f's gmapping, re-scored now: accuracy "
          + ", ".join(f"{a:.3f}" for a in online)
          + f"; benchmark wall time {time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
