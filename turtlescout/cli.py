"""The ``turtlescout`` command line: dispatches to :mod:`turtlescout.commands`."""

from __future__ import annotations

import argparse
import importlib
import sys

from turtlescout.commands import COMMANDS
from turtlescout.commands.common import EXIT_BAD_INPUT, EXIT_INTERRUPTED
from turtlescout.errors import InputError


def build_parser() -> argparse.ArgumentParser:
    """The ``turtlescout`` argument parser, every subcommand of ``COMMANDS`` registered."""
    parser = argparse.ArgumentParser(
        prog="turtlescout", description="A TurtleBot 2 exploration contest in a box."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``); return the exit code.

    A bad input (:class:`~turtlescout.errors.InputError`) prints a one-line error and
    returns 2; Ctrl-C returns 130.
    """
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except InputError as exc:
        print(f"turtlescout: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("turtlescout: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
