"""Argument types and exit codes shared by the subcommands."""

from __future__ import annotations

import argparse
import math
from collections.abc import Iterator
from contextlib import contextmanager

from turtlescout.errors import InputError

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


def non_negative_int(text: str) -> int:
    """``argparse`` type: an integer >= 0."""
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError("must be >= 0")
    return value


def positive_float(text: str) -> float:
    """``argparse`` type: a finite number > 0."""
    value = float(text)
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError("must be a positive number")
    return value


def positive_int(text: str) -> int:
    """``argparse`` type: an integer >= 1."""
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError("must be >= 1")
    return value


def non_negative_float(text: str) -> float:
    """``argparse`` type: a number >= 0 (``inf`` included, NaN not)."""
    value = float(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError("must be a number >= 0")
    return value


@contextmanager
def for_flag(flag: str) -> Iterator[None]:
    """Name the command-line flag in an :class:`InputError` raised inside the block."""
    try:
        yield
    except InputError as exc:
        raise InputError(f"{flag}: {exc}") from None
