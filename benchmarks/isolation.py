"""What running a controller in its own process costs, on a default-length contest.

    python3 benchmarks/isolation.py [--arena-seed 0] [--repeats 5] [--time-limit 900]

Plays the default run (frontier + the default mapper, 900 s) twice per repeat, each in
a fresh interpreter as ``turtlescout run`` plays it: with the built-in ``frontier`` in
the contest's process, and as ``turtlescout.robot.controllers.frontier:Frontier``,
which ``play()`` runs in a child process as it does every user's ``module:Class``
controller. Prints the median wall time of ``play()`` for each, their ratio (also run
by run, which holds when the machine's speed drifts), and whether the two runs agree
(they must: the child gets the same observations). Target: isolation costs at most
15 % of the wall time.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys

ISOLATED = "turtlescout.robot.controllers.frontier:Frontier"
# One contest in a fresh interpreter, as `turtlescout run` plays it: its wall time
# (play() alone, not the imports) and its metrics.
ONE_RUN = """
import json, sys, time
from turtlescout import play
started = time.perf_counter()
result = play(int(sys.argv[1]), sys.argv[2], time_limit_s=float(sys.argv[3]))
wall = time.perf_counter() - started
skip = ("wall_time_s", "realtime_factor", "controller")
print(json.dumps({"wall": wall, "metrics": {k: v for k, v in result.metrics.items()
                                            if k not in skip}}))
"""


def play_once(arena_seed: int, spec: str, time_limit: float) -> tuple[float, dict]:
    out = subprocess.run([sys.executable, "-c", ONE_RUN, str(arena_seed), spec,
                          str(time_limit)], check=True, capture_output=True, text=True)
    answer = json.loads(out.stdout.splitlines()[-1])
    return answer["wall"], answer["metrics"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arena-seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--time-limit", type=float, default=900.0)
    args = parser.parse_args()
    walls: dict[str, list[float]] = {"frontier": [], ISOLATED: []}
    metrics = {}
    for _ in range(args.repeats):
        for spec in walls:
            wall, metrics[spec] = play_once(args.arena_seed, spec, args.time_limit)
            walls[spec].append(wall)
    inside, outside = statistics.median(walls["frontier"]), statistics.median(walls[ISOLATED])
    print(f"in-process frontier: median {inside:.2f} s wall over {args.repeats} runs")
    print(f"isolated frontier:   median {outside:.2f} s wall over {args.repeats} runs")
    print(f"isolation costs {100 * (outside / inside - 1):+.1f} % of the wall time "
          f"(ratio {outside / inside:.3f})")
    pairs = [b / a for a, b in zip(walls["frontier"], walls[ISOLATED], strict=True)]
    print(f"run by run (each isolated run over the in-process run before it): median ratio "
          f"{statistics.median(pairs):.3f}, {min(pairs):.3f} to {max(pairs):.3f}")
    same = metrics["frontier"] == metrics[ISOLATED]
    print("the two runs agree metric for metric" if same else "THE RUNS DIFFER")


if __name__ == "__main__":
    main()
