"""Local worker processes: each runs one job at a time; a hung or dead one is replaced.

Workers are started with ``multiprocessing``'s ``spawn`` (a fresh interpreter with
the parent's ``sys.path``, so ``module:Class`` controllers import there as in the
parent) and talk to the parent over a pipe. The parent alone writes results. A job
that exceeds the timeout has its worker killed and replaced; a worker that dies
(a segfault, the OOM killer) is reported as ``worker-died`` and replaced as well.

Workers run their math single-threaded (``OMP_NUM_THREADS`` and the like are 1
unless set): one process per core is the parallelism. They ignore SIGINT and
SIGTERM: Ctrl-C in a terminal signals the whole process group, and only the parent
decides what happens then. It stops them with SIGKILL.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any

from turtlescout.bench.jobs import SweepJob, failure_row, timeout_row
from turtlescout.contest.records import RunStatus
from turtlescout.contest.signals import OTHER_SIGNALS, STOP_SIGNALS, signal_name

READY = "ready"
POLL_S = 0.2  # how often the parent looks at the stop flag and the timeouts
MAX_FAILED_STARTS = 3  # workers that die before they are ready: give up
START_TIMEOUT_S = 120.0  # wall seconds for a worker to import and say it is ready
STOPPED_LIMIT_S = 30.0  # wall seconds a worker may stay stopped (SIGSTOP) before it is killed
MATH_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def _worker_main(conn: Connection, runs_dir: str | None) -> None:
    for sig in STOP_SIGNALS + OTHER_SIGNALS:  # the parent decides (see the docstring)
        signal.signal(sig, signal.SIG_IGN)
    import turtlescout.contest.runner  # noqa: F401  (import MuJoCo before the clock starts)

    conn.send(READY)
    while True:
        try:
            job = conn.recv()
        except EOFError:
            return
        if job is None:
            return
        conn.send(job.run(runs_dir))


@dataclass
class _Worker:
    process: multiprocessing.process.BaseProcess
    conn: Connection
    ready: bool = False
    job: SweepJob | None = None
    started: float = 0.0  # when its job was sent (or, until it is ready, when it started)
    stopped_since: float | None = None  # when it was first seen stopped (SIGSTOP)

    def stop(self, graceful: bool) -> None:
        if graceful and self.process.is_alive():
            with contextlib.suppress(OSError):
                self.conn.send(None)
            self.process.join(5.0)
        if self.process.is_alive():
            self.process.kill()
        self.process.join()
        self.conn.close()
        self.process.close()


def run_local(
    jobs: Sequence[SweepJob],
    workers: int,
    on_result: Callable[[dict[str, Any]], None],
    should_stop: Callable[[], bool] = lambda: False,
    job_timeout_s: float | None = None,
    runs_dir: str | None = None,
) -> bool:
    """Run ``jobs`` on ``workers`` local processes, in order, handing each row to ``on_result``.

    Parameters
    ----------
    jobs : sequence of SweepJob
    workers : int
        At most this many processes (never more than there are jobs).
    on_result : callable
        Called in this process with each finished job's row, in completion order.
    should_stop : callable
        Polled about every 0.2 s; when true, no further job is sent, the workers are
        killed, and their unfinished jobs are not reported.
    job_timeout_s : float or None
        Wall-time limit of one job; past it the job's row has status ``timeout``.
    runs_dir : str or None
        Passed to :func:`~turtlescout.bench.jobs.run_job` (``--keep-runs``).

    Returns
    -------
    bool
        True when every job was reported, False when stopped early.
    """
    ctx = multiprocessing.get_context("spawn")
    queue = deque(jobs)
    pool: list[_Worker] = []

    def start() -> _Worker:
        parent, child = ctx.Pipe()
        proc = ctx.Process(target=_worker_main, args=(child, runs_dir), daemon=True,
                           name="turtlescout-bench-worker")
        with _single_threaded_math():
            proc.start()
        child.close()
        return _Worker(proc, parent, started=time.monotonic())

    def replace(w: _Worker) -> None:  # by a new worker, while there is work for it
        w.stop(graceful=False)
        if queue:
            pool[pool.index(w)] = start()
        else:
            pool.remove(w)

    stopped = False
    failed_starts = 0
    try:
        pool.extend(start() for _ in range(min(workers, len(queue))))
        while queue or any(w.job is not None for w in pool):
            if should_stop():
                stopped = True
                return False
            for w in pool:
                if w.ready and w.job is None and queue:
                    w.job, w.started = queue.popleft(), time.monotonic()
                    w.conn.send(w.job)
            wait([w.conn for w in pool] + [w.process.sentinel for w in pool], POLL_S)
            now = time.monotonic()
            for w in list(pool):
                row = _poll(w)
                if row is not None:
                    on_result(row)
                    continue
                stopped_s = _stopped_for(w, now)
                if not w.process.is_alive() or (not w.ready and now - w.started
                                                > START_TIMEOUT_S):
                    if not w.ready:  # died (or hung) before it could take a job
                        failed_starts += 1
                        if failed_starts >= MAX_FAILED_STARTS:
                            raise RuntimeError("bench workers fail to start: "
                                               f"{death_reason(w.process.exitcode)}")
                    if w.job is not None:  # died: report its job
                        on_result(failure_row(w.job, RunStatus.WORKER_DIED,
                                              death_reason(w.process.exitcode)))
                    replace(w)
                elif (w.job is not None and job_timeout_s is not None
                      and now - w.started > job_timeout_s):
                    row = timeout_row(w.job, job_timeout_s)
                    if stopped_s is not None:
                        row["error"] += " (its worker was stopped by a signal, SIGSTOP or the like)"
                    on_result(row)
                    replace(w)
                elif stopped_s is not None and stopped_s > STOPPED_LIMIT_S:
                    if w.job is not None:
                        on_result(failure_row(
                            w.job, RunStatus.WORKER_DIED,
                            f"the worker process was stopped by a signal (SIGSTOP or the "
                            f"like) for {STOPPED_LIMIT_S:g} s; it was killed"))
                    replace(w)
        return True
    finally:
        for w in pool:
            w.stop(graceful=not stopped)


def death_reason(exitcode: int | None) -> str:
    """Why a worker process ended, from its exit code: ``the worker process was killed by
    SIGKILL`` (a negative code is the signal) or ``... exited with code 1``."""
    if exitcode is None:
        return "the worker process stopped answering and was killed"
    if exitcode < 0:
        return f"the worker process was killed by {signal_name(-exitcode)}"
    return f"the worker process exited with code {exitcode}"


def _stopped_for(w: _Worker, now: float) -> float | None:
    """How long ``w`` has been seen stopped by a signal (state ``T``), else None."""
    try:
        stat = Path(f"/proc/{w.process.pid}/stat").read_text()
        state = stat.rpartition(")")[2].split()[0]
    except (OSError, IndexError, ValueError):  # gone, or not Linux
        state = ""
    if state != "T":  # "t" (a debugger's stop) is left alone
        w.stopped_since = None
        return None
    if w.stopped_since is None:
        w.stopped_since = now
    return now - w.stopped_since


@contextlib.contextmanager
def _single_threaded_math() -> Iterator[None]:
    """Spawned workers inherit one BLAS/OpenMP thread each, unless the user chose otherwise.

    A precaution: the workers are the parallelism (one per core), and a thread pool
    per worker could only oversubscribe the cores (a contest barely uses BLAS today).
    """
    saved = {k: os.environ.get(k) for k in MATH_THREAD_VARS}
    for k in MATH_THREAD_VARS:
        os.environ.setdefault(k, "1")
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)


def _poll(w: _Worker) -> dict[str, Any] | None:
    """The worker's finished row, if it has sent one (READY is noted, not returned)."""
    try:
        if not w.conn.poll():
            return None
        msg = w.conn.recv()
    except (EOFError, OSError):
        return None
    if msg == READY:
        w.ready = True
        return None
    w.job = None
    return msg
