"""Parallel speed-up of ``turtlescout bench``: the same 8 jobs on 1 and on 2 local workers.

    python3 benchmarks/bench_scaling.py [--jobs 8] [--time-limit 300] [--workers 1,2]

Each run is a fresh sweep into a temporary folder (worker start-up, results.jsonl and
all), timed from the call to the end of the last job. Prints, per worker count, the
wall time, the mean wall time of one job (it grows when the cores are shared with
other work) and the workers' utilization (job time / (workers x sweep time): what
start-up and scheduling leave), then the speed-up over the first count. Expect
>= 1.7x at 2 workers on 2 idle cores; the load average shows whether they were.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

from turtlescout.bench.jobs import cross_product, generated_arena
from turtlescout.bench.results import RESULTS_FILE
from turtlescout.bench.sweep import run_sweep


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=8, help="arenas 0..N-1 (default 8)")
    parser.add_argument("--time-limit", type=float, default=300.0,
                        help="sim seconds per job (default 300)")
    parser.add_argument("--controller", default="wander")
    parser.add_argument("--workers", default="1,2", help="worker counts (default 1,2)")
    args = parser.parse_args()
    jobs = cross_product([generated_arena(s) for s in range(args.jobs)], [args.controller],
                         ["odometry"], ["gazebo"], [0], args.time_limit)
    print(f"{len(jobs)} jobs of {args.time_limit:.0f} sim s ({args.controller}), "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}", flush=True)
    timings: list[tuple[int, float]] = []
    for workers in (int(w) for w in args.workers.split(",")):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            outcome = run_sweep(jobs, Path(tmp), workers=workers, progress=False)
            wall = time.perf_counter() - t0
            job_walls = [json.loads(line)["wall_time_s"]
                         for line in (Path(tmp) / RESULTS_FILE).read_text().splitlines()]
        assert outcome.finished and outcome.recorded == len(jobs), outcome
        timings.append((workers, wall))
        mean_job = statistics.fmean(job_walls)
        print(f"{workers} worker(s): {wall:.1f} s wall; one job {mean_job:.2f} s on average; "
              f"utilization {sum(job_walls) / (workers * wall):.0%}; "
              f"load average {os.getloadavg()[0]:.2f}", flush=True)
    base_workers, base = timings[0]
    for workers, wall in timings[1:]:
        print(f"speed-up at {workers} workers over {base_workers}: {base / wall:.2f}x")


if __name__ == "__main__":
    main()
