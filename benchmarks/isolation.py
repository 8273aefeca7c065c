"""What running a controller in its own process, and in the sandbox, costs on a
default-length contest.

    python3 benchmarks/isolation.py [--arena-seed 0] [--repeats 5] [--time-limit 900]

Plays the default run (frontier + the default mapper, 900 s) three ways per repeat, each
in a fresh interpreter as ``turtlescout run`` plays it: the built-in ``frontier`` in the
contest's process; ``turtlescout.robot.controllers.frontier:Frontier`` in a plain child
process (``sandbox="off"``, the isolation every user's ``module:Class`` had before the
sandbox); and the same in the OS-level sandbox (``sandbox="require"``: bubblewrap,
seccomp, limits). Prints the median wall time of ``play()`` (starting the child
included) for each, the sandbox's cost against the plain child (the target: at most
15 % of the wall time), also run by run (which holds when the machine's speed drifts),
the plain child's against the in-process run, and whether the three runs agree (they
must: the child gets the same observations).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys

SPEC = "turtlescout.robot.controllers.frontier:Frontier"
VARIANTS = {"in-process": None, "plain child": "off", "sandboxed": "require"}
# One contest in a fresh interpreter, as `turtlescout run` plays it: its wall time
# (play() and the child's start, not the imports) and its metrics.
ONE_RUN = """
import json, sys, time
from turtlescout import play
from turtlescout.robot.controllers.isolated import IsolatedController
seed, mode, limit = int(sys.argv[1]), sys.argv[2], float(sys.argv[3])
started = time.perf_counter()
controller = "frontier" if mode == "none" else IsolatedController(sys.argv[4], sandbox=mode)
result = play(seed, controller, time_limit_s=limit)  # play() closes the child
wall = time.perf_counter() - started
skip = ("wall_time_s", "realtime_factor", "controller")
print(json.dumps({"wall": wall, "status": result.status.value,
                  "metrics": {k: v for k, v in result.metrics.items() if k not in skip}}))
"""


def play_once(arena_seed: int, mode: str | None, time_limit: float) -> tuple[float, dict]:
    out = subprocess.run([sys.executable, "-c", ONE_RUN, str(arena_seed), mode or "none",
                          str(time_limit), SPEC], check=True, capture_output=True, text=True)
    answer = json.loads(out.stdout.splitlines()[-1])
    if answer["status"] != "completed":
        sys.exit(f"{mode or 'in-process'}: the run ended {answer['status']}")
    return answer["wall"], answer["metrics"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arena-seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--time-limit", type=float, default=900.0)
    args = parser.parse_args()
    walls: dict[str, list[float]] = {name: [] for name in VARIANTS}
    metrics = {}
    for _ in range(args.repeats):
        for name, mode in VARIANTS.items():
            wall, metrics[name] = play_once(args.arena_seed, mode, args.time_limit)
            walls[name].append(wall)
    median = {name: statistics.median(w) for name, w in walls.items()}
    for name in VARIANTS:
        print(f"{name + ':':13} median {median[name]:.2f} s wall over {args.repeats} runs "
              f"({', '.join(f'{w:.2f}' for w in walls[name])})")
    ratio = median["sandboxed"] / median["plain child"]
    print(f"the sandbox costs {100 * (ratio - 1):+.1f} % of the wall time against the plain "
          f"child (ratio {ratio:.3f}; target <= 1.15)")
    pairs = [b / a for a, b in zip(walls["plain child"], walls["sandboxed"], strict=True)]
    print(f"run by run (each sandboxed run over the plain-child run before it): median "
          f"ratio {statistics.median(pairs):.3f}, {min(pairs):.3f} to {max(pairs):.3f}")
    isolation = median["plain child"] / median["in-process"]
    print(f"the plain child costs {100 * (isolation - 1):+.1f} % against the in-process "
          f"run (ratio {isolation:.3f})")
    same = metrics["in-process"] == metrics["plain child"] == metrics["sandboxed"]
    print("the three runs agree metric for metric" if same else "THE RUNS DIFFER")


if __name__ == "__main__":
    main()
