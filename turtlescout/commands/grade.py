"""``turtlescout grade``: a class's submissions (Python controllers and ROS 1 and ROS 2
nodes) built once, played on worlds they never saw, ranked on a leaderboard.

Exit codes: 0 the grading is finished (a team's failure is its row, not an error), 2
bad input, 128 + the signal's number when a signal stopped it (run it again to
resume).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from turtlescout.commands.common import EXIT_INTERRUPTED, for_flag, positive_float, positive_int
from turtlescout.errors import InputError
from turtlescout.rulebook import CONTESTS, DEFAULT_CONTEST, contest_profile
from turtlescout.world.families import DEFAULT_FAMILY, get_family

if TYPE_CHECKING:
    from turtlescout.bench.jobs import Arena
    from turtlescout.commands.common import Subcommands


def register(sub: Subcommands) -> None:
    """Add ``grade`` to the subcommand parsers ``sub``."""
    from turtlescout.sandbox import SANDBOX_MODES

    grade = sub.add_parser(
        "grade", help="grade a class: every team's controller or ROS node, on hidden "
                      "worlds, with a leaderboard",
        description="SUBMISSIONS_DIR holds a folder per team, each with a submission.yaml "
                    "(team, kind: python|ros1|ros2, and what to run). Each is built once, "
                    "played on every world x seed, and ranked in OUT/leaderboard.html "
                    "(and .csv, and a page per team). A stopped grading resumes.")
    grade.add_argument("submissions", type=Path, metavar="SUBMISSIONS_DIR",
                       help="the class's folder: one sub-folder per team")
    grade.add_argument("--worlds", nargs="+", metavar="DIR_OR_FILE",
                       help="world files, or folders of them (hidden from the submissions)")
    grade.add_argument("--model-path", type=Path, action="append", default=[],
                       metavar="DIR", help="models the Gazebo worlds include")
    grade.add_argument("--arena-seeds", metavar="N-M", help="generated arenas instead")
    grade.add_argument("--family", "--families", dest="families", default=None,
                       metavar="LIST", help=f"their families (default {DEFAULT_FAMILY})")
    grade.add_argument("--seeds", default="0", metavar="N-M",
                       help="run seeds for every world (default 0)")
    grade.add_argument("--contest", default=DEFAULT_CONTEST.name, choices=list(CONTESTS),
                       help=f"the contest: robot, rules, time limit (default "
                            f"{DEFAULT_CONTEST.name})")
    grade.add_argument("--time-limit", type=positive_float, default=None, metavar="S",
                       help="sim seconds per run (default: the contest's)")
    grade.add_argument("--rubric", type=Path, metavar="RULE.yaml",
                       help="the scoring rule (default: mean coverage, then mean T95)")
    grade.add_argument("--workers", type=positive_int, default=None, metavar="N",
                       help="runs side by side on this machine (default: the cores)")
    grade.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="grade on this Dask cluster's workers instead (they need "
                            "turtlescout, ROS for ROS submissions, and these paths)")
    grade.add_argument("--wall-limit", type=positive_float, default=None, metavar="S",
                       help="wall seconds one run may take (default: the time limit + 300)")
    grade.add_argument("--governor", default="off", choices=("off", "scan", "strict"),
                       help="turtlescout's speed governor for every team (default off: "
                            "keeping the speed rules is the team's own job, as on the real "
                            "robot; the referee counts violations)")
    grade.add_argument("--sandbox", default="auto", choices=SANDBOX_MODES,
                       help="contain submissions in the OS sandbox: auto (default), "
                            "require (an instructor's choice) or off")
    grade.add_argument("--ros1-python", metavar="PYTHON",
                       help="the Python with rospy that plays ROS 1 nodes (default: "
                            "$TURTLESCOUT_ROS1_PYTHON, else this one)")
    grade.add_argument("--ros2-python", metavar="PYTHON",
                       help="the Python with rclpy that plays ROS 2 nodes (default: "
                            "$TURTLESCOUT_ROS2_PYTHON, else this one)")
    grade.add_argument("--out", type=Path, required=True, metavar="DIR",
                       help="the grading's folder (results, builds, runs, leaderboard)")
    grade.add_argument("--quiet", action="store_true", help="no progress bar")
    grade.set_defaults(func=cmd_grade)


def _arenas(args: argparse.Namespace) -> list[Arena]:
    from turtlescout.bench.jobs import (
        generated_arena,
        parse_names,
        parse_seed_range,
        world_file_arenas,
    )

    if (args.arena_seeds is None) == (not args.worlds):
        raise InputError("--worlds or --arena-seeds: give one of them")
    if args.worlds:
        with for_flag("--worlds"):
            return world_file_arenas(args.worlds, args.model_path, keep_bad=True)
    families = parse_names(args.families or DEFAULT_FAMILY, "--family")
    with for_flag("--family"):
        for name in families:
            get_family(name)
    seeds = parse_seed_range(args.arena_seeds, "--arena-seeds")
    return [generated_arena(s, f) for f in families for s in seeds]


def cmd_grade(args: argparse.Namespace) -> int:
    """Grade the class; 0 when finished, 128 + the signal when stopped."""
    from tqdm import tqdm

    from turtlescout.bench.jobs import parse_seed_range
    from turtlescout.bench.sweep import StopOnSignals, default_workers
    from turtlescout.grade.grader import grade_class
    from turtlescout.grade.leaderboard import LEADERBOARD_CSV, LEADERBOARD_HTML, summary
    from turtlescout.grade.rubric import load_rubric
    from turtlescout.sandbox import check_sandbox

    if args.scheduler and args.workers:
        raise InputError("--workers: not used with --scheduler (the cluster's workers run)")
    if args.out.exists() and not args.out.is_dir():
        raise InputError(f"--out: {args.out}: exists and is not a folder")
    arenas = _arenas(args)
    seeds = parse_seed_range(args.seeds, "--seeds")
    with for_flag("--rubric"):
        rubric = load_rubric(args.rubric)
    with for_flag("--sandbox"):
        check_sandbox(args.sandbox)
    profile = contest_profile(args.contest)
    hide = [Path(w) for w in args.worlds or ()] + list(args.model_path)
    bars: dict[str, tqdm] = {}

    def progress(done: int, total: int, what: str) -> None:
        stage = "builds" if what.startswith("built ") else "runs"
        bar = bars.get(stage)
        if stage == "runs" and "builds" in bars:
            bars.pop("builds").close()
        if bar is None:
            bar = bars[stage] = tqdm(total=total, desc=f"grade: {stage}", file=sys.stderr,
                                     disable=args.quiet, dynamic_ncols=True,
                                     bar_format="{desc} {bar} {n_fmt}/{total_fmt} "
                                                "[{elapsed}<{remaining}] {postfix}")
            bar.n = done - 1
        bar.set_postfix_str(what[:60], refresh=False)
        bar.update(done - bar.n)

    with StopOnSignals() as stop:
        try:
            with for_flag("--out"):
                result = grade_class(
                    args.submissions, args.out, arenas, seeds=seeds, contest=args.contest,
                    time_limit_s=args.time_limit or profile.rules.time_limit_s,
                    workers=args.workers or default_workers(), scheduler=args.scheduler,
                    rubric=rubric, sandbox=args.sandbox, governor=args.governor,
                    ros1_python=args.ros1_python,
                    ros2_python=args.ros2_python, wall_limit_s=args.wall_limit, hide=hide,
                    progress=progress, should_stop=stop)
        finally:
            for bar in bars.values():
                bar.close()
    print(f"rule: {rubric.describe()}")
    for rank, team in enumerate(result.standings, 1):
        s = summary(team)
        cov = "" if s["coverage"] is None else f", coverage {100 * s['coverage']:.1f}%"
        print(f"{rank:3d}. {team.team}: {team.score:.2f}{cov} ({team.status})")
    print(f"wrote {args.out / LEADERBOARD_HTML} and {args.out / LEADERBOARD_CSV} "
          f"({result.jobs_run} runs now, {result.jobs_skipped} from before)")
    if not result.complete:
        print("turtlescout: stopped: run the same command again to resume", file=sys.stderr)
        return 128 + stop.signum if stop.signum else EXIT_INTERRUPTED
    return 0
