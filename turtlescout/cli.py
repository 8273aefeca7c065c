"""The ``turtlescout`` command line: dispatches to :mod:`turtlescout.commands`."""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from turtlescout.commands import COMMANDS
from turtlescout.commands.common import EXIT_BAD_INPUT, EXIT_BROKEN_PIPE, EXIT_INTERRUPTED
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
    returns 2; Ctrl-C returns 130; a reader that stops reading (``| head``) ends it
    quietly with 141, as it would a Unix tool.
    """
    args = build_parser().parse_args(argv)
    try:
        code = args.func(args)
        sys.stdout.flush()  # here, so that a closed pipe is caught below
        return code
    except BrokenPipeError:
        # Nothing more can be said to it; silence the flush at exit too.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except InputError as exc:
        print(f"turtlescout: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("turtlescout: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
