"""A grading job: one team's submission on one world and seed, played by the command
line in a process of its own (``turtlescout run`` for a Python controller, ``turtlescout
ros sim -- NODE`` for a ROS node), under a wall-clock limit.

The job holds no state and pickles, so that local workers and Dask workers run it
alike (:meth:`GradeJob.run`). Its row names the team, the world, the seed, a status
and the reason of any failure, the scores, and where the run's folder and log are.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import json
import os
import signal
import subprocess
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from turtlescout.bench.jobs import Arena, clean_json
from turtlescout.grade.build import first_error

CLI = "import sys; from turtlescout.cli import main; sys.exit(main(sys.argv[1:]))"
TERM_GRACE_S = 15.0  # from SIGTERM (outputs are written) to SIGKILL at the wall limit
LOG_TAIL_LINES = 50
WORLDS_FOLDER = ".worlds"
LOGS_FOLDER = "logs"
RUNS_FOLDER = "runs"
# metrics.json fields a leaderboard row keeps
SCORES = ("coverage", "t95_s", "speed_violation_s", "visible_collisions", "map_accuracy",
          "sim_time_s", "realtime_factor", "wall_time_s")
_PR_SET_PDEATHSIG = 1


@dataclass(frozen=True)
class GradeJob:
    """One run of a team's submission (see the module docstring).

    ``argv`` is the player's command line after ``turtlescout`` (``run ...`` or ``ros sim
    ... --``, the node last) without the world, seed, governor and output options, which
    the job adds; ``python`` the interpreter that runs it (a ROS node's bridge needs rospy or
    rclpy); ``env`` what it adds to the environment; ``cwd`` its working folder (the
    submission's).
    """

    team: str
    slug: str
    kind: str
    digest: str  # of the submission's files: an edited submission plays anew
    arena: Arena
    seed: int
    contest: str
    time_limit_s: float
    python: str
    argv: tuple[str, ...]
    cwd: str
    env: tuple[tuple[str, str], ...] = ()
    wall_limit_s: float = 600.0
    out_dir: str = ""
    governor: str = "off"

    @property
    def key(self) -> str:
        """``team=SLUG@DIGEST ARENA-KEY seed=N contest=C time-limit=T`` (and
        ``governor=G`` unless it is off)."""
        key = (f"team={self.slug}@{self.digest} {self.arena.key} seed={self.seed} "
               f"contest={self.contest} time-limit={self.time_limit_s:g}")
        return key if self.governor == "off" else f"{key} governor={self.governor}"

    @property
    def name(self) -> str:
        """The run's folder name: the team, the world and the seed, and a hash of the key."""
        world = "".join(c if c.isascii() and c.isalnum() else "-" for c in self.arena.key)
        digest = hashlib.sha1(self.key.encode()).hexdigest()[:8]
        return f"{self.slug}__{world[:60]}__seed{self.seed}__{digest}"

    def fields(self) -> dict[str, Any]:
        """The row's first fields."""
        return {"key": self.key, "team": self.team, "slug": self.slug, "kind": self.kind,
                "world": self.arena.label, "world_key": self.arena.key,
                "family": self.arena.family, "seed": self.seed, "contest": self.contest,
                "time_limit_s": self.time_limit_s}

    def run(self, runs_dir: str | None = None) -> dict[str, Any]:
        """Play it; its row. Never raises."""
        try:
            return self._run()
        except Exception as exc:  # a fault of the grader's: still a row
            return {**self.fields(), "status": "grader-error",
                    "reason": f"{type(exc).__name__}: {exc}"}

    def _run(self) -> dict[str, Any]:
        out_dir = Path(self.out_dir)
        run_dir = out_dir / RUNS_FOLDER / self.name
        log = out_dir / LOGS_FOLDER / f"{self.name}.log"
        log.parent.mkdir(parents=True, exist_ok=True)
        row = {**self.fields(), "run": f"{RUNS_FOLDER}/{self.name}",
               "log": f"{LOGS_FOLDER}/{self.name}.log"}
        if self.arena.error is not None:
            return {**row, "status": "bad-world", "reason": self.arena.error}
        if self.arena.seed is not None:
            where = ["--arena-seed", str(self.arena.seed),
                     "--family", self.arena.family or "classic"]
        else:
            world = out_dir / WORLDS_FOLDER / f"{self.arena.key.replace('/', '_')[:120]}.yaml"
            world.parent.mkdir(parents=True, exist_ok=True)
            if not world.is_file():
                tmp = world.with_suffix(f".{os.getpid()}.tmp")
                tmp.write_text(self.arena.world_text or "")
                tmp.replace(world)
            where = ["--world", str(world)]
        verb, node = _split_node(self.argv)
        # -E -P: the run's process (simulator, referee) takes neither the submission's
        # folder (the cwd) nor its PYTHON* variables (a catkin workspace's PYTHONPATH) on
        # its sys.path, so a team's numpy.py or yaml/ never stands in for the grader's own
        # modules; the node gets them as before. The grader's own PYTHONPATH still holds.
        trusted = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
        script = f"import sys; sys.path[:0] = {trusted!r}; {CLI}"
        command = [self.python, "-E", "-P", "-c", script, *verb, *where, "--seed", str(self.seed),
                   "--contest", self.contest, "--time-limit", f"{self.time_limit_s:g}",
                   "--governor", self.governor, "--out", str(run_dir), "--quiet", *node]
        started = time.monotonic()
        with log.open("wb") as err:
            proc = subprocess.Popen(command, cwd=self.cwd, env={**os.environ, **dict(self.env)},
                                    stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                    stderr=err, start_new_session=True,
                                    preexec_fn=_die_with_parent)
            limit_hit = False
            code: int | None
            try:
                code = proc.wait(self.wall_limit_s)
            except subprocess.TimeoutExpired:
                limit_hit = True
                code = _end(proc)
            finally:
                _kill_group(proc.pid)
        wall = round(time.monotonic() - started, 2)
        metrics = _metrics(run_dir / "metrics.json")
        text = log.read_text(errors="replace")
        status, reason = judge(metrics, code, text, self.wall_limit_s if limit_hit else None)
        row.update(status=status, reason=reason, exit_code=code, job_wall_s=wall,
                   stderr_tail="\n".join(text.splitlines()[-LOG_TAIL_LINES:]))
        for name in SCORES:
            if metrics and name in metrics:
                row[name] = metrics[name]
        if metrics:
            row["run_status"] = metrics.get("status")
        return clean_json(row)


def _split_node(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """``argv`` cut before ``--`` (the node's command goes last, after the options)."""
    argv = list(argv)
    if "--" in argv:
        cut = argv.index("--")
        return argv[:cut], argv[cut:]
    return argv, []


def _die_with_parent() -> None:  # pragma: no cover - runs in the child
    """SIGTERM this process when the worker that started it dies, and let it handle the
    signals a bench worker ignores (an ignored signal stays ignored across exec)."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)
    with contextlib.suppress(Exception):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


def _end(proc: subprocess.Popen[bytes]) -> int | None:
    """SIGTERM (the run ends as interrupted, its outputs written), then SIGKILL."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGTERM)
    try:
        return proc.wait(TERM_GRACE_S)
    except subprocess.TimeoutExpired:
        _kill_group(proc.pid)
        return proc.wait()


def _kill_group(pgid: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(pgid, signal.SIGKILL)


def _metrics(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


LIMIT_WORDS = ("memory limit", "CPU time limit", "process limit")


def judge(metrics: dict[str, Any] | None, code: int | None, stderr: str,
          wall_limit_s: float | None) -> tuple[str, str]:
    """A row's status and reason from the run's metrics, exit code and stderr.

    ``ok`` for a completed run; ``wall-clock limit (N s)``; a sandbox limit as the
    sandbox words it (``memory limit (2 GiB)``); ``tampered``, ``controller-error``,
    ``crashed`` and the like as the run's status; ``failed-to-start`` when the
    submission could not be loaded or started (exit code 2 before the contest), and
    ``no-result`` when the player wrote no metrics otherwise. The reason is the run's
    error line, else the first error line of its stderr: never blank for a failure.
    """
    error = str(metrics.get("error") or "") if metrics else ""
    first = error.splitlines()[0] if error else ""
    reason = first or first_error(stderr)
    if wall_limit_s is not None:
        return (f"wall-clock limit ({wall_limit_s:g} s)",
                reason or f"the job ran past {wall_limit_s:g} s of wall time and was ended")
    if metrics is None:  # it never started: the submission's fault when the CLI says so
        if code == 2 and reason:
            return "failed-to-start", reason.removeprefix("turtlescout: error: ")
        return "no-result", reason or f"the player exited with code {code} and wrote no metrics"
    status = str(metrics.get("status") or "unknown")
    if status == "completed":
        return "ok", ""
    for words in LIMIT_WORDS:
        at = error.find(words)
        if at >= 0:
            end = error.find(")", at)
            return error[at:end + 1 if end > 0 else len(error)], reason
    return status, reason or f"the run ended as {status} (exit code {code})"
