"""Real-time factor of the default TurtleBot 4 and TurtleBot 2 runs, and the TurtleBot 4's
profile.

    python3 benchmarks/tb4_speed.py [--repeats 3] [--top 20] [--no-profile]

Every run is a fresh process, ``turtlescout run --quiet --out DIR --contest C``
(``mie443-2026``: the TurtleBot 4, ``mie443-2021``: the TurtleBot 2), the two
alternating so that a busy machine slows both alike; each run's real-time factor is
its ``metrics.json``'s ``realtime_factor`` (simulated s / wall s). Then one more
TurtleBot 4 run under cProfile prints its top entries by internal time, the cost per
simulated second of the big parts, and what fraction is ray casting (the simulator's
scan: ``sim/scan.py``, MuJoCo's ``mj_multiRay``). The issue's target: >= 60x for
both on one core. Not a test: timings depend on the machine.
"""

from __future__ import annotations

import argparse
import json
import os
import pstats
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from turtlescout.rulebook import contest_profile

CONTESTS = {"turtlebot4": "mie443-2026", "turtlebot2": "mie443-2021"}
# Parts of the profile reported per simulated second: (label, function-name matcher)
PARTS = (
    ("ray casting (sim/scan.py scan)", ("sim/scan.py", "scan")),
    ("  of which mj_multiRay", ("~", "<built-in method mujoco._functions.mj_multiRay>")),
    ("physics (mj_step)", ("~", "<built-in method mujoco._functions.mj_step>")),
    ("mapper update (gmapping)", ("mapping/gmapping.py", "update")),
    ("  map integration", ("mapping/gmapping.py", "_integrate")),
    ("  scan matching", ("mapping/gmapping.py", "_match")),
    ("mapper update (graph)", ("mapping/graph_slam.py", "update")),
    ("  scan matching (link)", ("mapping/graph_slam.py", "_link_match")),
    ("  loop closing", ("mapping/graph_slam.py", "_close_loops")),
    ("  map rendering", ("mapping/graph_slam.py", "_publish")),
    ("controller (frontier step)", ("controllers/frontier.py", "step")),
    ("  planning (_plan)", ("controllers/frontier.py", "_plan")),
)


def run(contest: str, out: Path, profile: Path | None = None) -> dict:
    """One default run of ``contest`` in a fresh process; its metrics."""
    args = ["run", "--quiet", "--out", str(out), "--contest", contest]
    cli = ["-m", "turtlescout.cli", *args]
    if profile is not None:
        cli = ["-m", "cProfile", "-o", str(profile), *cli]
    cmd = [sys.executable, *cli]
    subprocess.run(cmd, check=True, env=os.environ.copy())
    return json.loads((out / "metrics.json").read_text())


def cumulative(stats: pstats.Stats, file_part: str, name: str) -> float:
    """Cumulative time (s) of the functions ``name`` in files ending with ``file_part``
    (``~``: built-ins)."""
    total = 0.0
    for (file, _, func), (_, _, _, ct, _) in stats.stats.items():  # type: ignore[attr-defined]
        if func == name and (file == file_part or file.endswith(file_part)):
            total += ct
    return total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--top", type=int, default=20)
    parser.add_argument("--no-profile", action="store_true")
    args = parser.parse_args()
    factors: dict[str, list[float]] = {robot: [] for robot in CONTESTS}
    with tempfile.TemporaryDirectory(prefix="tb4-speed-") as tmp:
        for k in range(args.repeats):
            for robot, contest in CONTESTS.items():
                m = run(contest, Path(tmp) / f"{robot}-{k}")
                factors[robot].append(m["realtime_factor"])
                print(f"{robot} ({contest}) run {k + 1}: {m['realtime_factor']:.1f}x real "
                      f"time, coverage {100 * m['coverage']:.1f}%, "
                      f"map accuracy {m['map_accuracy']:.3f}", flush=True)
        for robot, f in factors.items():
            print(f"{robot}: median {statistics.median(f):.1f}x over {len(f)} runs "
                  f"({', '.join(f'{x:.1f}' for x in f)})")
        tb4 = statistics.median(factors["turtlebot4"])
        tb2 = statistics.median(factors["turtlebot2"])
        print(f"turtlebot4 / turtlebot2 real-time factor: {tb4 / tb2:.2f}")
        rays = {robot: contest_profile(c).robot.scan for robot, c in CONTESTS.items()}
        per_s = {robot: spec.beams * spec.rate_hz for robot, spec in rays.items()}
        print("rays per simulated second at each scan's rate (the simulator casts one scan "
              "per control step): " + ", ".join(
            f"{robot} {spec.beams} x {spec.rate_hz:g} Hz = {per_s[robot]:,.0f}"
            for robot, spec in rays.items())
            + f" ({per_s['turtlebot4'] / per_s['turtlebot2']:.1f}x)")
        if args.no_profile:
            return
        prof = Path(tmp) / "tb4.prof"
        m = run(CONTESTS["turtlebot4"], Path(tmp) / "tb4-profiled", prof)
        stats = pstats.Stats(str(prof))
        sim_s = m["sim_time_s"]
        total = stats.total_tt  # type: ignore[attr-defined]
        print(f"\nturtlebot4 under cProfile: {total:.1f} s "
              f"({m['realtime_factor']:.1f}x real time with the profiler's overhead)")
        stats.sort_stats("tottime").print_stats(args.top)
        for label, (file_part, name) in PARTS:
            t = cumulative(stats, file_part, name)
            per = f", {1000 * t / sim_s:.1f} ms per simulated s"
            print(f"{label:32s} {t:7.2f} s = {100 * t / total:5.1f}%{per}")


if __name__ == "__main__":
    main()
