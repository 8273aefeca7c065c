"""What running a controller in its own process costs, on a default-length contest.

    python3 benchmarks/isolation.py [--arena-seed 0] [--repeats 3] [--time-limit 900]

Plays the default run (frontier + the default mapper, 900 s) twice per repeat: with the built-in
``frontier`` in the contest's process, and as ``turtlescout.robot.controllers.frontier:
Frontier``, which ``play()`` runs in a child process as it does every user's
``module:Class`` controller. Prints the median wall time of each, their ratio, and
whether the two runs agree (they must: the child gets the same observations).
"""

from __future__ import annotations

import argparse
import statistics
import time

from turtlescout import play

ISOLATED = "turtlescout.robot.controllers.frontier:Frontier"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arena-seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--time-limit", type=float, default=900.0)
    args = parser.parse_args()
    walls: dict[str, list[float]] = {"frontier": [], ISOLATED: []}
    metrics = {}
    for _ in range(args.repeats):
        for spec in walls:
            started = time.perf_counter()
            result = play(args.arena_seed, spec, time_limit_s=args.time_limit)
            walls[spec].append(time.perf_counter() - started)
            metrics[spec] = {k: v for k, v in result.metrics.items()
                             if k not in ("wall_time_s", "realtime_factor", "controller")}
    inside, outside = statistics.median(walls["frontier"]), statistics.median(walls[ISOLATED])
    print(f"in-process frontier: median {inside:.2f} s wall over {args.repeats} runs")
    print(f"isolated frontier:   median {outside:.2f} s wall over {args.repeats} runs")
    print(f"isolation costs {100 * (outside / inside - 1):+.1f} % of the wall time "
          f"(ratio {outside / inside:.3f})")
    same = metrics["frontier"] == metrics[ISOLATED]
    print("the two runs agree metric for metric" if same else "THE RUNS DIFFER")


if __name__ == "__main__":
    main()
