"""Jobs on a Dask ``distributed`` cluster (``pip install 'turtlescout[cluster]'``).

Each job is one task. Its row comes back to this process, which alone writes
results. Workers need turtlescout installed and any ``module:Class`` controller
importable. A task that outlives the job timeout returns a ``timeout`` row at once;
its stuck thread cannot be stopped from inside, so the worker is then restarted
through its nanny. A task lost with its worker (Dask gives up after its retries)
is reported as ``worker-died``.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from turtlescout.bench.jobs import SweepJob, failure_row, timeout_row
from turtlescout.contest.records import RunStatus
from turtlescout.errors import InputError

if TYPE_CHECKING:  # an optional dependency (the [cluster] extra), imported when used
    from distributed import Client, Future

POLL_S = 0.2
RESTART_FIELD = "_restart_worker"  # in a row from a timed-out task; never written


def _task(job: SweepJob, job_timeout_s: float | None, runs_dir: str | None) -> dict[str, Any]:
    """Run on a Dask worker: the job in a thread, abandoned at the timeout."""
    if job_timeout_s is None:
        return job.run(runs_dir)
    box: dict[str, Any] = {}
    thread = threading.Thread(target=lambda: box.update(row=job.run(runs_dir)),
                              daemon=True, name="turtlescout-job")
    thread.start()
    thread.join(job_timeout_s)
    if "row" in box:
        return box["row"]
    from distributed import get_worker

    return {**timeout_row(job, job_timeout_s), RESTART_FIELD: get_worker().address}


def connect(scheduler: Any) -> tuple[Client, bool]:
    """A ``distributed.Client`` for an address such as ``tcp://host:8786`` (or the client).

    Returns
    -------
    (client, owned) : the client, and whether it was made here (and so is closed here).

    Raises
    ------
    InputError
        Dask is not installed, or the scheduler cannot be reached.
    """
    try:
        from distributed import Client
    except ImportError:
        raise InputError(
            "needs Dask; install it with pip install 'turtlescout[cluster]'"
        ) from None
    if isinstance(scheduler, Client):
        return scheduler, False
    try:
        return Client(scheduler, timeout="10s"), True
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"cannot connect to {scheduler}: {exc}") from None


def run_dask(
    jobs: Sequence[SweepJob],
    scheduler: Any,
    on_result: Callable[[dict[str, Any]], None],
    should_stop: Callable[[], bool] = lambda: False,
    job_timeout_s: float | None = None,
    runs_dir: str | None = None,
) -> bool:
    """Run ``jobs`` on a Dask cluster, handing each row to ``on_result`` as it arrives.

    Parameters
    ----------
    jobs : sequence of SweepJob
    scheduler : str or distributed.Client
        The scheduler's address, or a connected client (left open).
    on_result, should_stop, job_timeout_s, runs_dir
        As for :func:`~turtlescout.bench.local.run_local`. When stopped, the tasks
        still queued or running are cancelled and not reported.

    Returns
    -------
    bool
        True when every job was reported, False when stopped early.
    """
    from distributed import as_completed

    client, owned = connect(scheduler)
    futures: dict[Future, SweepJob] = {}
    try:
        for job in jobs:
            fut = client.submit(_task, job, job_timeout_s, runs_dir, pure=False)
            futures[fut] = job
        pending = as_completed(futures)
        remaining = len(futures)
        while remaining:
            if should_stop():
                client.cancel([f for f in futures if not f.done()])
                return False
            if not pending.has_ready():
                time.sleep(POLL_S)
                continue
            for fut in pending.next_batch(block=False):
                remaining -= 1
                on_result(_row(client, fut, futures[fut]))
        return True
    finally:
        if owned:
            client.close()


def _row(client: Client, fut: Future, job: SweepJob) -> dict[str, Any]:
    if fut.status == "finished":
        row = fut.result()
        worker = row.pop(RESTART_FIELD, None)
        if worker:
            # a worker without a nanny cannot be restarted: it keeps the stuck thread
            with contextlib.suppress(Exception):
                client.restart_workers([worker], raise_for_error=False)
        return row
    try:
        exc = fut.exception()
    except Exception as lost:  # cancelled from elsewhere
        exc = lost
    return failure_row(job, RunStatus.WORKER_DIED, f"dask task failed: {exc!r}")
