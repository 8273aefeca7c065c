"""team7 as Team 7 ran it (no governor, their 0.2 m/s) beside team7 under the strict governor.

    python3 benchmarks/team7.py [--seeds 100-119] [--families all] [--family-seeds 3000-3009]
                                [--time-limit 900] [--mapper odometry] [--workers 2] [--quick]

Plays generated arenas: ``classic`` seeds ``--seeds`` (default 100-119), then every arena
family of ``turtlescout.world.families.FAMILIES`` on ``--family-seeds``, each once with
``governor="off"`` ("as run") and once with ``governor="strict"``, 900 s, gazebo odometry.
Prints one table row per arena set and mode: coverage mean and minimum, T90 and T95
medians (never reached counts as infinitely late; "never" when half the arenas did not
get there) and how many arenas reached 90 % and 95 %, with the report's claim beside it.
``--quick`` plays 2 arenas per set for 120 s.
"""

from __future__ import annotations

import argparse
import math
import statistics
from concurrent.futures import ProcessPoolExecutor

from turtlescout import play
from turtlescout.bench.jobs import parse_names, parse_seed_range
from turtlescout.world.families import FAMILIES, get_family

MODES = (("as run", "off"), ("strict", "strict"))
# Report 3.2.5: "the new algorithm that allows the Turtlebot to explore 90% of the map";
# the README calls it "about 90 %".
CLAIM = "about 90 % (report 3.2.5)"


def one(job: tuple) -> dict:
    label, family, seed, governor, mapper, noise, limit = job
    m = play(seed, "team7", mapper, family=family, governor=governor, odometry_noise=noise,
             time_limit_s=limit).metrics
    return {"set": label, "family": family, "seed": seed, "governor": governor,
            "coverage": m["coverage"], "t90_s": m["t90_s"], "t95_s": m["t95_s"],
            "collisions": m["visible_collisions"], "bumps": m["invisible_bumps"]}


def median_time(values) -> float:
    return statistics.median(math.inf if v is None else v for v in values)


def fmt_s(v: float) -> str:
    return "never" if math.isinf(v) else f"{v:.0f} s"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="100-119", help="classic arenas (default 100-119)")
    parser.add_argument("--families", default="all", help="comma list or 'all' or 'none'")
    parser.add_argument("--family-seeds", default="3000-3009")
    parser.add_argument("--time-limit", type=float, default=900.0)
    parser.add_argument("--mapper", default="odometry")
    parser.add_argument("--odometry-noise", default="gazebo")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--quick", action="store_true",
                        help="2 arenas per set, 120 s: a smoke run")
    args = parser.parse_args()
    seeds = parse_seed_range(args.seeds, "--seeds")
    fam_seeds = parse_seed_range(args.family_seeds, "--family-seeds")
    if args.families == "none":
        families = []
    elif args.families == "all":
        families = list(FAMILIES)
    else:
        families = [get_family(n).name for n in parse_names(args.families, "--families")]
    if args.quick:
        seeds, fam_seeds, args.time_limit = seeds[:2], fam_seeds[:2], 120.0
    sets = [(f"seeds {seeds[0]}-{seeds[-1]}", "classic", seeds)] if seeds else []
    sets += [(fam, fam, fam_seeds) for fam in families]
    jobs = [(label, fam, s, gov, args.mapper, args.odometry_noise, args.time_limit)
            for label, fam, ss in sets for s in ss for _, gov in MODES]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(one, jobs))

    print(f"team7, {args.time_limit:.0f} s, {args.mapper} mapper, {args.odometry_noise} "
          f"odometry; family arenas {args.family_seeds}; claim: {CLAIM}\n")
    print("| arenas | mode | n | coverage mean | coverage min | T90 median | T95 median "
          "| reached 90 % | reached 95 % | collisions mean | bumps mean | claim |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for label, _, _ in sets:
        for mode, gov in MODES:
            rs = [r for r in rows if r["set"] == label and r["governor"] == gov]
            cov = [r["coverage"] for r in rs]
            n90 = sum(r["t90_s"] is not None for r in rs)
            n95 = sum(r["t95_s"] is not None for r in rs)
            print(f"| {label} | {mode} | {len(rs)} | {statistics.mean(cov):.3f} "
                  f"| {min(cov):.3f} | {fmt_s(median_time(r['t90_s'] for r in rs))} "
                  f"| {fmt_s(median_time(r['t95_s'] for r in rs))} | {n90}/{len(rs)} "
                  f"| {n95}/{len(rs)} | {statistics.mean(r['collisions'] for r in rs):.2f} "
                  f"| {statistics.mean(r['bumps'] for r in rs):.1f} | {CLAIM} |")


if __name__ == "__main__":
    main()
