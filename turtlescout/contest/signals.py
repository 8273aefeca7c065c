"""SIGINT and SIGTERM end a contest as ``interrupted``, with every output written.

While a :class:`StopSignals` block is active (in the main thread), either signal
records its number and raises ``KeyboardInterrupt`` where the contest is, so the run
stops cleanly. A signal this process was set to ignore (a bench worker's SIGINT) stays
ignored, and so is any signal after the first, while the outputs are written.
``received`` tells a user's own ``KeyboardInterrupt`` (a controller fault)
from a real Ctrl-C.
"""

from __future__ import annotations

import signal
import threading

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopSignals:
    """A context manager: SIGINT/SIGTERM raise ``KeyboardInterrupt`` and are recorded."""

    def __init__(self) -> None:
        self.received: int | None = None
        self._previous: dict[int, object] = {}
        self._depth = 0  # re-entered by the runner inside play(): the outermost exit restores

    def _handle(self, signum, frame) -> None:
        if self.received is None:  # the first one stops the run; later ones are ignored,
            self.received = signum  # so that the outputs still get written
            raise KeyboardInterrupt

    def __enter__(self) -> StopSignals:
        self._depth += 1
        if threading.current_thread() is threading.main_thread() and self._depth == 1:
            for sig in STOP_SIGNALS:
                previous = signal.getsignal(sig)
                if previous is not signal.SIG_IGN:
                    self._previous[sig] = previous
                    signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        self._depth -= 1
        if self._depth:
            return
        for sig, previous in self._previous.items():
            signal.signal(sig, previous)
        self._previous.clear()
