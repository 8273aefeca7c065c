"""Explorers compared: frontier, team7 and wander on 50 generated arenas (seeds 1000-1049).

    python3 benchmarks/explore.py [--seeds 1000-1049] [--controllers frontier,team7,wander]
                                  [--odometry-noise gazebo] [--mapper ...] [--workers 2]
                                  [--csv runs.csv]

900 s each. Prints, per controller, the median and minimum coverage, the median T90,
T95 and T99 (never reached counts as infinitely late), the mean speed violation,
collisions and low-wall bumps, how many arenas had any violation or collision, and
the median ``explored_at_s`` (when the explorer declared itself done).
"""

from __future__ import annotations

import argparse
import csv
import math
import statistics
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from turtlescout import play
from turtlescout.bench.jobs import parse_seed_range
from turtlescout.world.generator import generate_arena

KEYS = ("coverage", "t90_s", "t95_s", "t99_s", "speed_violation_s", "visible_collisions",
        "invisible_bumps", "explored_at_s", "map_accuracy", "realtime_factor")



def seeds(text: str) -> list[int]:
    return parse_seed_range(text, "--seeds")


def one(job: tuple[int, str, str | None, str, float]) -> dict:
    seed, controller, mapper, noise, limit = job
    options = {"mapper": mapper} if mapper else {}
    metrics = play(generate_arena(seed), controller, odometry_noise=noise, time_limit_s=limit,
                   **options).metrics
    return {"arena": seed, "controller": controller, **{k: metrics.get(k) for k in KEYS}}


def median_time(values) -> float:
    return statistics.median(math.inf if v is None else v for v in values)


def fmt_s(v: float) -> str:
    return "never" if math.isinf(v) else f"{v:.0f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=seeds, default="1000-1049")
    parser.add_argument("--controllers", default="frontier,team7,wander")
    parser.add_argument("--mapper", default=None, help="default: the runner's default")
    parser.add_argument("--odometry-noise", default="gazebo")
    parser.add_argument("--time-limit", type=float, default=900.0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--csv", type=Path, help="also write one row per run to this file")
    args = parser.parse_args()
    controllers = args.controllers.split(",")
    jobs = [(s, c, args.mapper, args.odometry_noise, args.time_limit)
            for c in controllers for s in args.seeds]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(one, jobs))
    if args.csv:
        with args.csv.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=["arena", "controller", *KEYS])
            writer.writeheader()
            writer.writerows(rows)
    print(f"{len(args.seeds)} arenas, {args.time_limit:.0f} s, {args.odometry_noise} odometry, "
          f"mapper {args.mapper or 'default'}")
    header = ("controller", "cov med", "cov min", "T90", "T95", "T99", "viol s", "viol>0",
              "coll", "coll>0", "bumps", "explored", "acc med")
    print(" | ".join(header))
    for c in controllers:
        rs = [r for r in rows if r["controller"] == c]
        cov = [r["coverage"] for r in rs]
        explored = [r["explored_at_s"] for r in rs]
        acc = [r["map_accuracy"] for r in rs if r["map_accuracy"] is not None]
        print(" | ".join([
            c, f"{statistics.median(cov):.4f}", f"{min(cov):.4f}",
            fmt_s(median_time(r["t90_s"] for r in rs)),
            fmt_s(median_time(r["t95_s"] for r in rs)),
            fmt_s(median_time(r["t99_s"] for r in rs)),
            f"{statistics.mean(r['speed_violation_s'] for r in rs):.2f}",
            f"{sum(r['speed_violation_s'] > 0 for r in rs)}/{len(rs)}",
            f"{statistics.mean(r['visible_collisions'] for r in rs):.2f}",
            f"{sum(r['visible_collisions'] > 0 for r in rs)}/{len(rs)}",
            f"{statistics.mean(r['invisible_bumps'] for r in rs):.2f}",
            fmt_s(median_time(explored)) if any(e is not None for e in explored) else "n/a",
            f"{statistics.median(acc):.4f}" if acc else "n/a",
        ]))
    for c in controllers:
        worst = sorted((r for r in rows if r["controller"] == c), key=lambda r: r["coverage"])[:3]
        print(f"{c}: lowest coverage on " + ", ".join(
            f"arena {r['arena']} ({r['coverage']:.4f})" for r in worst))
        hit = [r for r in rows if r["controller"] == c and r["visible_collisions"] > 0]
        if hit:
            print(f"{c}: collisions on " + ", ".join(
                f"arena {r['arena']} ({r['visible_collisions']})" for r in hit[:10])
                + (" ..." if len(hit) > 10 else ""))


if __name__ == "__main__":
    main()
