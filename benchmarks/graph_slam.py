"""The ``graph`` mapper against ``gmapping-plus-fast``, replayed offline on both robots.

    python3 benchmarks/graph_slam.py [--families all] [--seeds 3000-3002]
                                     [--contests mie443-2021,mie443-2026]
                                     [--noise realistic] [--mappers graph,gmapping-plus-fast]
                                     [--inputs runs/graph-inputs] [--workers 2]

1. Inputs: on every family arena, each contest's run (``frontier``, the contest's robot
   and time limit, ``gmapping-plus-fast`` driving, so both mappers replay one kind of
   trajectory) is played with ``--noise`` odometry and every mapper call recorded (kept
   in ``--inputs``; a second run reuses them).
2. Replay: each ``--mappers`` mapper gets the same calls offline, so mappers are compared
   on one trajectory without replaying physics. Printed per run: map accuracy, pose
   RMSE (the mapper's pose at every call against the truth), loop closures, the
   mapper's milliseconds per sim second; then per family and contest the medians, and
   the arenas where ``graph`` is worse than ``gmapping-plus-fast`` by more than 0.01.
"""

from __future__ import annotations

import argparse
import math
import re
import statistics
import sys
import tempfile
import time
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from turtlescout.bench.jobs import generated_arena, parse_seed_range
from turtlescout.contest.scoring import Scorer
from turtlescout.robot.capabilities import ClosesLoops
from turtlescout.robot.mapping.base import make_mapper
from turtlescout.rulebook import contest_profile
from turtlescout.world.families import FAMILIES
from turtlescout.world.files import load_world

sys.path.insert(0, str(Path(__file__).resolve().parent))
from gmapping_replay import record_inputs, recorded_calls

ACCURACY_MEDIAN = 0.98
POSE_RMSE_MEDIAN_M = 0.05
WORSE_BY = 0.01
DRIVER = "gmapping-plus-fast"  # the mapper of the recorded runs


def record(job: tuple[str, int, str, str, str]) -> str:
    """Play one run (``DRIVER`` mapping) and save its mapper calls; the file's path."""
    family, seed, contest, noise, path = job
    record_inputs(generated_arena(seed, family).build(), noise, Path(path),
                  time_limit_s=None, mapper=DRIVER, contest=contest, seed=seed)
    return path


def replay(job: tuple[str, str]) -> dict:
    """Replay one recording into ``mapper``: its map's accuracy, pose RMSE, loops, time."""
    path, name = job
    d = np.load(path)
    contest = str(d["contest"])
    robot = contest_profile(contest).robot
    with tempfile.TemporaryDirectory() as tmp:
        world_file = Path(tmp) / "world.yaml"
        world_file.write_text(str(d["world_yaml"]))
        world = load_world(world_file)
    mapper = make_mapper(name, 0, robot=robot)
    true = d["true_pose"]
    errors = []
    spent = 0.0
    stamp = 0.0
    for scan, msg, bumpers in recorded_calls(d):
        t0 = time.perf_counter()
        mapper.update(scan, msg, bumpers)
        pose = mapper.pose()
        spent += time.perf_counter() - t0
        stamp = msg.stamp
        if pose is None:
            continue
        wx, wy = world.start.apply(np.array([pose.x]), np.array([pose.y]))
        j = min(int(np.searchsorted(true[:, 0], msg.stamp)), len(true) - 1)
        errors.append(math.hypot(wx[0] - true[j, 1], wy[0] - true[j, 2]))
    t0 = time.perf_counter()
    grid = mapper.grid()
    spent += time.perf_counter() - t0
    scorer = Scorer(world, robot)
    return {
        "run": Path(path).stem, "contest": contest, "mapper": name,
        "family": re.match(r"(.*)-s\d+-", Path(path).stem).group(1),
        "map_accuracy": scorer.map_accuracy(grid), "coverage": scorer.coverage(grid),
        "pose_rmse_m": float(np.sqrt(np.mean(np.square(errors)))) if errors else math.nan,
        "loop_closures": mapper.loop_closures if isinstance(mapper, ClosesLoops) else None,
        "ms_per_sim_s": 1e3 * spent / max(stamp, 1e-9),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--families", default="all")
    parser.add_argument("--seeds", type=lambda s: parse_seed_range(s, "--seeds"),
                        default=parse_seed_range("3000-3002", "--seeds"))
    parser.add_argument("--contests", type=lambda s: s.split(","),
                        default=["mie443-2021", "mie443-2026"])
    parser.add_argument("--noise", default="realistic")
    parser.add_argument("--mappers", type=lambda s: s.split(","),
                        default=["graph", "gmapping-plus-fast"])
    parser.add_argument("--inputs", type=Path, default=Path("runs/graph-inputs"))
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    families = list(FAMILIES) if args.families == "all" else args.families.split(",")
    args.inputs.mkdir(parents=True, exist_ok=True)
    paths, missing = [], []
    for contest in args.contests:
        for family in families:
            for seed in args.seeds:
                path = args.inputs / f"{family}-s{seed}-{contest}-{args.noise}.npz"
                paths.append(str(path))
                if not path.exists():
                    missing.append((family, seed, contest, args.noise, str(path)))
    jobs = [(p, m) for p in paths for m in args.mappers]
    with ProcessPoolExecutor(args.workers) as pool:
        for k, path in enumerate(pool.map(record, missing), 1):
            print(f"recorded {k}/{len(missing)} {Path(path).name}", flush=True)
        rows = []
        for row in pool.map(replay, jobs):
            rows.append(row)
            print(f"{row['run']:<44} {row['mapper']:<20} acc {row['map_accuracy']:.4f}  "
                  f"rmse {row['pose_rmse_m']:.3f} m  loops {row['loop_closures']}  "
                  f"{row['ms_per_sim_s']:.1f} ms/sim s", flush=True)
    summarize(rows, args.mappers)


def summarize(rows: list[dict], mappers: list[str]) -> None:
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for row in rows:
        groups[(row["contest"], row["family"], row["mapper"])].append(row)
    print(f"\n{'contest':<12} {'family':<15} {'mapper':<20} {'acc med':>8} {'acc min':>8} "
          f"{'rmse med':>9} {'loops':>6} {'ms/sim s':>9}  targets")
    for (contest, family, mapper), group in sorted(groups.items()):
        acc = [r["map_accuracy"] for r in group]
        rmse = [r["pose_rmse_m"] for r in group]
        loops = [r["loop_closures"] or 0 for r in group]
        ok = (statistics.median(acc) >= ACCURACY_MEDIAN
              and statistics.median(rmse) <= POSE_RMSE_MEDIAN_M)
        print(f"{contest:<12} {family:<15} {mapper:<20} {statistics.median(acc):8.4f} "
              f"{min(acc):8.4f} {statistics.median(rmse):9.3f} {sum(loops):6d} "
              f"{statistics.median(r['ms_per_sim_s'] for r in group):9.1f}  "
              f"{'met' if ok else 'NOT met'}")
    if {"graph", "gmapping-plus-fast"} <= set(mappers):
        by_run = {(r["run"], r["mapper"]): r for r in rows}
        worse = [(run, by_run[(run, "graph")]["map_accuracy"],
                  by_run[(run, "gmapping-plus-fast")]["map_accuracy"])
                 for run, m in by_run if m == "graph"
                 if by_run[(run, "graph")]["map_accuracy"]
                 < by_run[(run, "gmapping-plus-fast")]["map_accuracy"] - WORSE_BY]
        print(f"\ngraph worse than gmapping-plus-fast by > {WORSE_BY} accuracy on "
              f"{len(worse)} of {len({r['run'] for r in rows})} runs")
        for run, g, ref in sorted(worse):
            print(f"  {run}: {g:.4f} vs {ref:.4f}")


if __name__ == "__main__":
    main()
