"""Run a sweep into a folder: skip what is done, record each job at once, stop cleanly.

The folder's ``results.jsonl`` is the sweep's only state. A rerun with the same
folder runs only the jobs whose key is not in it (and, with ``retry_failed``, those
recorded as failed). On SIGINT or SIGTERM no further job starts, the workers are
stopped, and their unfinished jobs are simply not recorded.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from turtlescout.bench.jobs import Job
from turtlescout.bench.results import RESULTS_FILE, ResultsWriter, read_results
from turtlescout.contest.records import RunStatus

RUNS_FOLDER = "runs"


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


class StopOnSignals:
    """While active, SIGINT and SIGTERM only set a flag; calling the object reads it.

    Outside the main thread (where handlers cannot be installed) it does nothing.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict[int, Any] = {}

    def _handler(self, signum, frame) -> None:
        self.signum = self.signum or signum

    def __call__(self) -> bool:
        return self.signum is not None

    def __enter__(self) -> StopOnSignals:
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        for sig, previous in self._previous.items():
            signal.signal(sig, previous)
        self._previous.clear()


@dataclass
class SweepOutcome:
    """What a call of :func:`run_sweep` did."""

    total: int
    done_before: int
    recorded: int
    failed: int
    stopped_by: int | None = None

    @property
    def finished(self) -> bool:
        return self.stopped_by is None


def pending_jobs(jobs: list[Job], out_dir: Path, retry_failed: bool = False) -> list[Job]:
    """The jobs of ``jobs`` that ``out_dir/results.jsonl`` does not have yet."""
    return _pending(jobs, _recorded(out_dir), retry_failed)


def _recorded(out_dir: Path) -> dict[str, dict[str, Any]]:
    return {r["key"]: r for r in read_results(out_dir / RESULTS_FILE).rows}


def _pending(jobs: list[Job], done: dict[str, dict[str, Any]], retry_failed: bool) -> list[Job]:
    return [
        j for j in jobs
        if j.key not in done or (retry_failed and done[j.key].get("status") != RunStatus.COMPLETED)
    ]


def run_sweep(
    jobs: list[Job],
    out_dir: Path,
    *,
    workers: int | None = None,
    scheduler: Any = None,
    job_timeout_s: float | None = None,
    keep_runs: bool = False,
    retry_failed: bool = False,
    progress: bool = True,
    stream: TextIO | None = None,
) -> SweepOutcome:
    """Run the jobs of ``jobs`` not yet in ``out_dir/results.jsonl`` and append theirs.

    Parameters
    ----------
    jobs : list of Job
        The whole sweep; those already recorded are skipped.
    out_dir : Path
        The sweep's folder (created if needed).
    workers : int, optional
        Local worker processes (default: the cores). Ignored with ``scheduler``.
    scheduler : str or distributed.Client, optional
        Run on this Dask cluster instead.
    job_timeout_s : float, optional
        Wall-time limit of one job (status ``timeout`` past it).
    keep_runs : bool
        Also write each job's run folder under ``out_dir/runs/``.
    retry_failed : bool
        Run again the jobs recorded with a status other than ``completed``.
    progress : bool
        Draw a progress bar (jobs done / total, ETA, failures) on ``stream``.

    Returns
    -------
    SweepOutcome
        ``stopped_by`` is the signal number when SIGINT/SIGTERM stopped it.
    """
    from tqdm import tqdm

    out_dir.mkdir(parents=True, exist_ok=True)
    before = _recorded(out_dir)
    todo = _pending(jobs, before, retry_failed)
    retried = {j.key for j in todo}
    failed_before = sum(
        1 for j in jobs
        if j.key in before and j.key not in retried
        and before[j.key].get("status") != RunStatus.COMPLETED
    )
    outcome = SweepOutcome(len(jobs), len(jobs) - len(todo), 0, 0)
    runs_dir = str(out_dir / RUNS_FOLDER) if keep_runs else None
    fmt = "{l_bar}{bar}| {n_fmt}/{total_fmt} jobs [{elapsed}<{remaining}{postfix}]"

    with ResultsWriter(out_dir / RESULTS_FILE) as writer, StopOnSignals() as stop:
        bar = tqdm(total=len(jobs), initial=outcome.done_before, file=stream or sys.stderr,
                   bar_format=fmt, disable=not progress, dynamic_ncols=True)
        bar.set_postfix_str(f"{failed_before} failed", refresh=False)

        def on_result(row: dict[str, Any]) -> None:
            if row.get("status") == RunStatus.INTERRUPTED:  # not a result: run it again next time
                return
            writer.append(row)
            outcome.recorded += 1
            outcome.failed += row.get("status") != RunStatus.COMPLETED
            bar.set_postfix_str(f"{failed_before + outcome.failed} failed", refresh=False)
            bar.update(1)

        finished = True
        try:
            if todo and scheduler is not None:
                from turtlescout.bench.dask_backend import run_dask

                finished = run_dask(todo, scheduler, on_result, stop, job_timeout_s, runs_dir)
            elif todo:
                from turtlescout.bench.local import run_local

                finished = run_local(todo, workers or default_workers(), on_result, stop,
                                     job_timeout_s, runs_dir)
        finally:
            bar.close()
        outcome.stopped_by = None if finished else stop.signum
    return outcome
