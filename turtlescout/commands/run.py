"""``turtlescout run``: play one contest and write its report."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from turtlescout.commands.common import (
    DEFAULT_TIME_LIMIT_S,
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    add_gazebo_arguments,
    for_flag,
    load_world_file,
    non_negative_int,
    port,
    positive_float,
    with_start,
)
from turtlescout.contest.records import RunStatus, mapper_label
from turtlescout.descriptions import ROBOTS
from turtlescout.errors import InputError
from turtlescout.rulebook import CONTESTS, DEFAULT_CONTEST, contest_profile

if TYPE_CHECKING:
    from turtlescout.api import Result
    from turtlescout.commands.common import Subcommands
    from turtlescout.contest.observers import RunObserver
    from turtlescout.world.model import World


def register(sub: Subcommands) -> None:
    """Add ``run`` to the subcommand parsers ``sub``."""
    from turtlescout.robot.controllers.base import DEFAULT_CONTROLLER

    run = sub.add_parser("run", help="play one contest and write its report")
    add_contest_arguments(run)
    run.add_argument("--controller", default=DEFAULT_CONTROLLER,
                     help=f"built-in name or module:Class (default {DEFAULT_CONTROLLER})")
    add_live_arguments(run, speed_default="1 with --live, else max")
    run.set_defaults(func=cmd_run)


def add_contest_arguments(run: argparse.ArgumentParser, governor_default: str = "strict"
                          ) -> None:
    """The flags of a contest (world, mapper, noise, governor, outputs), shared by
    ``run`` and ``ros sim``."""
    from turtlescout.contest.runner import GOVERNOR_MODES
    from turtlescout.robot.mapping.base import DEFAULT_MAPPER, MAPPERS
    from turtlescout.sandbox import SANDBOX_MODES
    from turtlescout.sim.odometry import NOISE_PROFILES
    from turtlescout.world.families import DEFAULT_FAMILY, FAMILIES

    add_contest_choice(run)
    where = run.add_mutually_exclusive_group()
    where.add_argument("--world", type=Path,
                       help="a turtlescout-world/1 YAML file or a Gazebo .world file")
    where.add_argument("--arena-seed", type=non_negative_int, default=None,
                       help="a generated arena (default 0)")
    run.add_argument("--family", default=None, metavar="NAME",
                     help=f"family of the generated arena: {', '.join(FAMILIES)} "
                          f"(default {DEFAULT_FAMILY})")
    add_gazebo_arguments(run)
    run.add_argument("--mapper", default=None,
                     help=f"{', '.join(MAPPERS)} or module:Class (default: the contest's, "
                          f"{DEFAULT_MAPPER} for both)"),
    run.add_argument("--odometry-noise", default="gazebo", choices=list(NOISE_PROFILES),
                     help="odometry noise profile (default gazebo)")
    run.add_argument("--scan-noise", type=float, default=0.0, metavar="STD",
                     help="Gaussian range noise of the scan, m (default 0)")
    run.add_argument("--governor", default=governor_default, choices=GOVERNOR_MODES,
                     help=f"speed governor (default {governor_default}): strict (unseen low "
                          "walls may hide anywhere, so 0.1 m/s), scan (trust the robot's "
                          "data, up to 0.25 m/s) or off")
    run.add_argument("--seed", type=non_negative_int, default=0, help="run seed (default 0)")
    run.add_argument("--sandbox", default="auto", choices=SANDBOX_MODES,
                     help="contain user code (a module:Class controller or mapper, a ROS "
                          "node) in the OS-level sandbox: auto (default: where bubblewrap "
                          "works, else a warning), require, or off")
    run.add_argument("--time-limit", type=positive_float, default=None, metavar="S",
                     help="contest length in sim seconds (default: the contest's, "
                          f"{DEFAULT_TIME_LIMIT_S:.0f} s in {DEFAULT_CONTEST.name})")
    run.add_argument("--out", type=Path, default=None,
                     help="output folder (default runs/<timestamp>/)")
    run.add_argument("--json", action="store_true", help="print metrics.json as the last line")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument("--record", type=Path, default=None, metavar="PATH",
                     help="also record the run, in the format of PATH's suffix: .mcap: "
                          "Foxglove channels (protobuf, for Foxglove Studio); .bag: ROS 1 "
                          "bag; DIR.rosbag2 (or DIR): ROS 2 bag (MCAP, ros2msg)")


def add_contest_choice(parser: argparse.ArgumentParser,
                       robot_help: str = "another robot than the contest's") -> None:
    """``--contest`` and ``--robot`` (shared by ``run``, ``ros sim`` and ``ros drive``);
    :func:`apply_contest` fills in what they leave to the contest."""
    parser.add_argument("--contest", default=DEFAULT_CONTEST.name, choices=list(CONTESTS),
                        help=f"the contest: its robot, rules, time limit and default mapper "
                             f"(default {DEFAULT_CONTEST.name}; mie443-2026: the TurtleBot "
                             f"4, 480 s)")
    parser.add_argument("--robot", default=None, choices=list(ROBOTS), help=robot_help)


def add_live_arguments(parser: argparse.ArgumentParser, speed_default: str) -> None:
    """``--live``, ``--host``, ``--port`` and ``--speed`` (shared with ``replay``)."""
    parser.add_argument("--live", action="store_true",
                        help="serve a live view to Foxglove over WebSocket")
    parser.add_argument("--host", default="127.0.0.1",
                        help="address the live view listens on (default 127.0.0.1)")
    parser.add_argument("--port", type=port,
                        default=8765,
                        help="port of the live view (default 8765; 0 picks a free one)")
    parser.add_argument("--speed", default=None, metavar="X|max",
                        help=f"pace at X times real time, or max (default {speed_default})")


def contest_observers(args: argparse.Namespace, out: Path) -> list[RunObserver]:
    """Pacing, live view and recording, from the flags (servers start here, fail fast)."""
    from turtlescout.outputs.live import LiveObserver, Pacer, parse_speed

    default = 1.0 if args.live else None
    with for_flag("--speed"):
        speed = parse_speed(args.speed) if args.speed is not None else default
    observers: list[RunObserver] = [Pacer(speed)] if speed is not None else []
    if args.record is not None:
        from turtlescout.outputs.mcap_record import check_record_path

        if args.record.resolve().is_relative_to(out.resolve()):
            out.mkdir(parents=True, exist_ok=True)  # --record inside --out (checked writable)
        with for_flag("--record"):
            check_record_path(args.record)
    with for_flag("--live"):
        live = LiveObserver(args.host, args.port) if args.live else None
    if live is not None:
        observers.append(live)
    if args.record is not None:
        try:
            with for_flag("--record"):
                observers.append(_recorder(args.record))
        except BaseException:
            if live is not None:
                live.server.stop()
            raise
    return observers


def _recorder(path: Path) -> RunObserver:
    """The recorder of ``--record PATH``, by its suffix: Foxglove MCAP or a ROS bag."""
    if path.suffix.lower() == ".mcap":
        from turtlescout.outputs.mcap_record import McapRecorder

        return McapRecorder(path)
    from turtlescout.outputs.rosbag_record import RosbagRecorder

    return RosbagRecorder(path)


def run_world(args: argparse.Namespace) -> World:
    """The arena of the flags: ``--world`` or a generated ``--arena-seed``/``--family``,
    starting at ``--start`` if given (any kind of world)."""
    from turtlescout.api import resolve_world

    if args.world is not None:
        if args.family is not None:
            raise InputError("--family: only for a generated arena (--arena-seed), not --world")
        return load_world_file(args.world, args.model_path, args.start)
    if args.model_path:
        raise InputError("--model-path: only for a Gazebo world (--world FILE.world)")
    with for_flag("--family"):
        world = resolve_world(0 if args.arena_seed is None else args.arena_seed, args.family)
    return with_start(world, args.start)


def cmd_run(args: argparse.Namespace) -> int:
    """Play one contest from the flags, write its run folder and print a summary.

    Returns 0, 2 when the controller failed (traceback in the run folder) or the run
    was tampered with, 130 or 143 when interrupted by SIGINT or SIGTERM, 1 when the run
    crashed; bad flags raise
    :class:`~turtlescout.errors.InputError`.
    """
    from turtlescout.api import check_controller, close_parts, play
    from turtlescout.sandbox import check_sandbox

    apply_contest(args)
    world = run_world(args)
    with for_flag("--sandbox"):
        check_sandbox(args.sandbox)
    with for_flag("--controller"):  # fail fast, before any work, on a bad name
        controller = check_controller(args.controller, keep=True,
                                      sandbox=args.sandbox)  # loaded once
    bar: progress_bar | None = None
    result: Result | None = None
    mapper: object = None
    try:
        out, mapper = check_contest_flags(args)
        observers = contest_observers(args, out)
        bar = None if args.quiet else progress_bar(args.time_limit)
        result = play(
            world, controller, mapper, seed=args.seed, contest=args.contest,
            robot=args.robot, time_limit_s=args.time_limit,
            odometry_noise=args.odometry_noise, scan_noise_std=args.scan_noise,
            governor=args.governor, out=out, observers=observers,
            progress=bar.update if bar else None, sandbox=args.sandbox,
        )
    finally:
        if bar:
            bar.close(result.record.sim_time_s if result else None)
        close_parts(controller, mapper)  # (play() closes them too; not if it never started)
    return report_result(result, args, out, who=f"controller {args.controller}")


def apply_contest(args: argparse.Namespace) -> None:
    """Fill what the flags left to the contest: ``--robot``, ``--mapper`` and
    ``--time-limit`` from ``--contest``'s profile."""
    profile = contest_profile(args.contest)
    args.robot = args.robot or profile.robot.name
    args.mapper = args.mapper or profile.mapper
    if args.time_limit is None:
        args.time_limit = profile.rules.time_limit_s


def check_contest_flags(args: argparse.Namespace) -> tuple[Path, object]:
    """Check ``--scan-noise``, ``--mapper`` and ``--out`` before the contest; the run
    folder (``--out``, default ``runs/<timestamp>/``) and the mapper to play (a user's
    ``module:Class`` loaded once, in its sandbox, here)."""
    from turtlescout.outputs.run_files import check_out_dir
    from turtlescout.robot.mapping.base import check_mapper

    with for_flag("--scan-noise"):
        if not (math.isfinite(args.scan_noise) and args.scan_noise >= 0):
            raise InputError("must be a number >= 0")
    out = args.out or Path("runs") / time.strftime("%Y%m%d-%H%M%S")
    with for_flag("--out"):
        check_out_dir(out)  # now, not after the contest; and --record may go inside it
    with for_flag("--mapper"):
        mapper = check_mapper(args.mapper, seed=args.seed, keep=True, sandbox=args.sandbox,
                              robot=ROBOTS[args.robot])
    return out, mapper


def report_result(result: Result, args: argparse.Namespace, out: Path, who: str) -> int:
    """Print the summary (and ``--json``) of a played contest; its exit code.

    ``who`` names what drove the robot, for the error line.
    """
    m = result.metrics
    _print_summary(m, out)
    if m.get("enclosed") is False:
        _warn_unenclosed(m)
    if args.json:
        print(json.dumps(m))
    if result.status == RunStatus.CONTROLLER_ERROR:
        print(f"turtlescout: error: {who}: {result.error} "
              f"(traceback in {out / 'traceback.txt'})", file=sys.stderr)
        return EXIT_BAD_INPUT
    if result.status == RunStatus.TAMPERED:
        print(f"turtlescout: error: {who}: {result.error} "
              f"(the run is not scored)", file=sys.stderr)
        return EXIT_BAD_INPUT
    if result.status == RunStatus.INTERRUPTED:
        return 128 + result.record.stop_signal if result.record.stop_signal else EXIT_INTERRUPTED
    if result.status == RunStatus.CRASHED:
        print(f"turtlescout: internal error: {result.error} (see {out / 'traceback.txt'})",
              file=sys.stderr)
        return 1
    return 0


def _warn_unenclosed(m: Mapping[str, Any]) -> None:
    """Say on stderr, in one line, that the world's free space is open to the outside
    (``"enclosed": false`` in ``metrics.json``): its explorable area, and so its
    coverage, is a clipped box, not a room."""
    from turtlescout.world.visibility import UNENCLOSED_MARGIN

    sys.stdout.flush()  # after the summary, where both go to one terminal
    print(f"turtlescout: warning: {m['world']} is not enclosed: the free space around the "
          f"start is open to the outside, so the explorable area is clipped to "
          f"{UNENCLOSED_MARGIN:g} m around the obstacles and the start "
          f"(\"enclosed\": false in metrics.json)", file=sys.stderr)


def _fmt_time(v: float | None) -> str:
    return "—" if v is None else f"{v:.0f} s"


def _print_summary(m: Mapping[str, Any], out: Path) -> None:
    acc = m.get("map_accuracy")
    print(f"{m['status']}: {m['controller']} on {m['world']} ({m['robot']}, {m['contest']}; "
          f"{mapper_label(m)} mapper, {m['odometry_noise']} odometry, seed {m['seed']})")
    print(f"coverage {100 * m['coverage']:.1f}% of {m['explorable_m2']:.1f} m² explorable, "
          f"map accuracy {'n/a' if acc is None else f'{acc:.3f}'}")
    print(f"T90 {_fmt_time(m['t90_s'])}, T95 {_fmt_time(m['t95_s'])}, "
          f"T99 {_fmt_time(m['t99_s'])}, path {m['path_length_m']:.1f} m")
    print(f"speed violations {m['speed_violation_s']:.1f} s, collisions "
          f"{m['visible_collisions']}, low-wall bumps {m['invisible_bumps']}, "
          f"{m['sim_time_s']:.0f} s simulated at {m['realtime_factor']:.0f}x real time")
    print(f"report: {out / 'report.png'}")


class progress_bar:
    """A tqdm bar over simulated seconds with coverage and real-time factor."""

    def __init__(self, total_s: float) -> None:
        from tqdm import tqdm

        fmt = "{l_bar}{bar}| {n:.0f}/{total:.0f} sim s [{elapsed}<{remaining}{postfix}]"
        self._bar = tqdm(total=round(total_s), unit="sim s", file=sys.stderr, bar_format=fmt)
        self._done = 0.0

    def update(self, sim_time: float, coverage: float, rtf: float) -> None:
        self._bar.update(sim_time - self._done)
        self._done = sim_time
        self._bar.set_postfix_str(f"coverage {100 * coverage:.1f}%, {rtf:.0f}x", refresh=False)

    def close(self, sim_time: float | None = None) -> None:
        if sim_time is not None:
            self._bar.update(sim_time - self._done)
        self._bar.close()
