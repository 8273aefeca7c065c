"""``turtlescout replay FILE.mcap|RUN_DIR [--live]``: look at a recording again."""

from __future__ import annotations

from pathlib import Path

from turtlescout.commands.common import for_flag
from turtlescout.commands.run import add_live_arguments


def register(sub) -> None:
    """Add ``replay`` to the subcommand parsers ``sub``."""
    replay = sub.add_parser("replay", help="summarise a recording, or serve it to Foxglove")
    replay.add_argument("source", type=Path, metavar="FILE.mcap|RUN_DIR",
                        help="an MCAP recording, or a run folder holding one")
    add_live_arguments(replay, speed_default="1")
    replay.add_argument("--no-hold", dest="hold", action="store_false",
                        help="with --live: stop after the last message instead of serving "
                             "the final state until Ctrl-C")
    replay.set_defaults(func=cmd_replay)


def cmd_replay(args) -> int:
    """Summarise a recording (topics, schemas, message counts); exit code 0.

    The recording is ``args.source``, or the newest ``.mcap`` in that folder. With
    ``--live`` it is served to Foxglove instead of listed, at ``--speed`` (default 1).
    """
    from turtlescout.outputs.live import parse_speed
    from turtlescout.outputs.mcap_record import (
        find_recording,
        read_recording_info,
        serve_recording,
    )

    with for_flag("--speed"):
        speed = parse_speed(args.speed) if args.speed is not None else 1.0
    path = find_recording(args.source)
    info = read_recording_info(path)
    cut = "" if info.complete else " (cut short: no summary, read up to the cut)"
    n = sum(t.count for t in info.topics.values())
    print(f"{path}: {n} messages on {len(info.topics)} topics, "
          f"{info.duration_s:.1f} s{cut}")
    if not args.live:
        for t in sorted(info.topics.values(), key=lambda t: t.topic):
            print(f"  {t.topic:<14} {t.schema or '(no schema)':<24} {t.count:>7}")
        return 0
    sent = serve_recording(path, args.host, args.port, speed, hold=args.hold)
    print(f"replayed {sent} messages")
    return 0
