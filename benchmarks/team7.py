"""The seed controller's honest baseline: team7 on 20 generated arenas (seeds 100-119).

    python3 benchmarks/team7.py [--seeds 100-119] [--time-limit 900] [--workers 2]

900 s each with the odometry mapper. Prints per-arena figures, then the median and
minimum coverage, the median T90 and the mean speed violations, collisions and bumps.
"""

from __future__ import annotations

import argparse
import math
import statistics
from concurrent.futures import ProcessPoolExecutor

from turtlescout import play
from turtlescout.bench.jobs import parse_seed_range
from turtlescout.world.generator import generate_arena

KEYS = ("coverage", "t90_s", "speed_violation_s", "visible_collisions", "invisible_bumps",
        "map_accuracy")



def seeds(text: str) -> list[int]:
    return parse_seed_range(text, "--seeds")


def one(job: tuple[int, str, str, str, float]) -> dict:
    seed, controller, mapper, noise, limit = job
    metrics = play(generate_arena(seed), controller, mapper, odometry_noise=noise,
                   time_limit_s=limit).metrics
    return {"arena": seed, **{k: metrics[k] for k in KEYS}}


def median_time(values) -> float:
    """Median of times where None (never reached) counts as infinitely late."""
    return statistics.median(math.inf if v is None else v for v in values)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=seeds, default="100-119")
    parser.add_argument("--time-limit", type=float, default=900.0)
    parser.add_argument("--controller", default="team7")
    parser.add_argument("--mapper", default="odometry")
    parser.add_argument("--odometry-noise", default="gazebo")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    jobs = [(s, args.controller, args.mapper, args.odometry_noise, args.time_limit)
            for s in args.seeds]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(one, jobs))
    for r in rows:
        t90 = "-" if r["t90_s"] is None else f"{r['t90_s']:.0f}"
        print(f"arena {r['arena']}: coverage {r['coverage']:.3f}  T90 {t90}  "
              f"violation {r['speed_violation_s']:.2f} s  collisions {r['visible_collisions']}  "
              f"bumps {r['invisible_bumps']}  accuracy {r['map_accuracy']}")
    cov = [r["coverage"] for r in rows]
    t90 = median_time(r["t90_s"] for r in rows)
    n_reached = sum(r["t90_s"] is not None for r in rows)
    print(f"\n{args.controller} on {len(rows)} arenas, {args.time_limit:.0f} s, {args.mapper} "
          f"mapper, {args.odometry_noise} odometry")
    print(f"coverage median {statistics.median(cov):.3f}, minimum {min(cov):.3f}")
    print(f"T90 median {'never' if math.isinf(t90) else f'{t90:.0f} s'} "
          f"({n_reached} of {len(rows)} arenas reached 90 %; the others count as never)")
    for key in ("speed_violation_s", "visible_collisions", "invisible_bumps"):
        print(f"mean {key}: {statistics.mean(r[key] for r in rows):.2f}")
    print(f"arenas with speed_violation_s > 0: "
          f"{sum(r['speed_violation_s'] > 0 for r in rows)} of {len(rows)}")


if __name__ == "__main__":
    main()
