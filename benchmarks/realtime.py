"""Real-time factor of full contests, 900 s on 5 generated arenas, one at a time.

    python3 benchmarks/realtime.py [--seeds 0-4] [--time-limit 900]
                                   [--controller wander] [--mapper odometry]
                                   [--odometry-noise gazebo]

Prints each arena's figure and the median. Targets on a 2-core machine: >= 100x for
wander + odometry (the defaults here), >= 30x for gmapping at 30 particles.
"""

from __future__ import annotations

import argparse
import statistics
import time

from turtlescout import play
from turtlescout.bench.jobs import parse_seed_range
from turtlescout.world.generator import generate_arena


def seeds(text: str) -> list[int]:
    return parse_seed_range(text, "--seeds")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=seeds, default="0-4")
    parser.add_argument("--time-limit", type=float, default=900.0)
    parser.add_argument("--controller", default="wander")
    parser.add_argument("--mapper", default="odometry")
    parser.add_argument("--odometry-noise", default="gazebo")
    args = parser.parse_args()
    factors = []
    for seed in args.seeds:
        world = generate_arena(seed)
        t0 = time.perf_counter()
        rec = play(world, args.controller, args.mapper, odometry_noise=args.odometry_noise,
                   time_limit_s=args.time_limit).record
        wall = time.perf_counter() - t0
        factor = rec.sim_time_s / wall
        factors.append(factor)
        print(f"arena {seed}: {rec.sim_time_s:.0f} s simulated in {wall:.2f} s wall "
              f"= {factor:.0f}x real time (coverage {100 * rec.metrics['coverage']:.1f}%)",
              flush=True)
    print(f"median real-time factor over {len(factors)} arenas: "
          f"{statistics.median(factors):.0f}x ({args.controller} + {args.mapper})")


if __name__ == "__main__":
    main()
