"""Helpers for tests that start the CLI as a child process."""

import signal


def sigint_default() -> None:
    """Give the child the default Ctrl-C handling.

    A test suite started in the background by a non-interactive shell inherits
    SIGINT as ignored, and so would every child; the Ctrl-C tests need it live.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)
