"""Sweep jobs: picklable descriptions of one contest each, their keys, and running one.

A :class:`Job` holds no simulator state, only what a worker needs to build the arena
and play: a generated arena's seed, or a world file's text, plus the run settings.
Its :attr:`Job.key` names it in ``results.jsonl``; a rerun skips keys already there.
"""

from __future__ import annotations

import hashlib
import itertools
import math
import traceback
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from turtlescout.contest.records import RunStatus
from turtlescout.errors import InputError
from turtlescout.robot.mapping.base import DEFAULT_MAPPER
from turtlescout.world.families import DEFAULT_FAMILY
from turtlescout.rulebook import DEFAULT_CONTEST

if TYPE_CHECKING:
    from turtlescout.world.model import World

# The governor of every job before it was a setting: a job key names any other one.
DEFAULT_GOVERNOR = "strict"
WORLD_SUFFIXES = (".yaml", ".yml", ".world", ".sdf")
MAX_JOBS = 100_000  # in one sweep: more is a typo (0-100000000), or a sweep to split
RUN_FOLDER_CHARS = 200  # of a --keep-runs folder's readable part (then its key's hash)


class SweepJob(Protocol):
    """What the workers run: a :class:`Job`, or a grading job. It pickles."""

    @property
    def key(self) -> str: ...

    def fields(self) -> dict[str, Any]: ...

    def run(self, runs_dir: str | None = None) -> dict[str, Any]: ...


@dataclass(frozen=True)
class Arena:
    """Where a job plays: a generated arena (``seed``) or a world file (``world_text``).

    Attributes
    ----------
    label : str
        For people: ``arena-seed 3``, ``arena-seed 3 (corridors)`` or the world file's
        path as given.
    key : str
        For resuming: ``arena-seed=3`` (a classic arena), ``family=corridors
        arena-seed=3`` or ``world=NAME@SHA`` (file name and the first 12 hex digits of
        the SHA-1 of its contents, so an edited file is played anew).
    seed : int or None
        The generator seed of a generated arena.
    world_text : str or None
        A world file's YAML, parsed again by the worker (no shared file system needed).
    family : str or None
        The generator family of a generated arena; None for a world file.
    error : str or None
        Why a world file could not be loaded (one line): its jobs are recorded as
        ``bad-world`` with it, and not played.
    """

    label: str
    key: str
    seed: int | None = None
    world_text: str | None = None
    family: str | None = None
    error: str | None = None

    def build(self) -> World:
        """The :class:`~turtlescout.world.model.World` (done by the worker).

        Raises :class:`InputError` (its ``error``) for a world file that failed to load.
        """
        if self.error is not None:
            raise InputError(self.error)
        if self.seed is not None:
            from turtlescout.world.generator import generate_arena

            return generate_arena(self.seed, self.family or DEFAULT_FAMILY)
        import yaml

        from turtlescout.world.files import parse_world

        return parse_world(yaml.safe_load(self.world_text or ""), self.label)


@dataclass(frozen=True)
class Job:
    """One contest of a sweep: where, who, and the settings :func:`turtlescout.play` takes."""

    arena: Arena
    controller: str
    mapper: str = DEFAULT_MAPPER
    odometry_noise: str = "gazebo"
    seed: int = 0
    time_limit_s: float = DEFAULT_CONTEST.rules.time_limit_s
    governor: str = DEFAULT_GOVERNOR
    scan_noise_std: float = 0.0
    # How user code is contained: not part of the key, as it never changes a result.
    sandbox: str = "auto"
    contest: str = DEFAULT_CONTEST.name

    @property
    def key(self) -> str:
        """A stable, readable identity, e.g. ``arena-seed=3 controller=wander ... seed=0``.

        The governor and the scan noise are named only when not the defaults
        (``... time-limit=60 governor=scan scan-noise=0.02``), so that the keys of
        ``results.jsonl`` files from before they were settings still match.
        """
        key = (
            f"{self.arena.key} controller={self.controller} mapper={self.mapper} "
            f"odometry-noise={self.odometry_noise} seed={self.seed} "
            f"time-limit={self.time_limit_s:g}"
        )
        if self.governor != DEFAULT_GOVERNOR:
            key += f" governor={self.governor}"
        if self.scan_noise_std != 0.0:
            key += f" scan-noise={float(self.scan_noise_std):.12g}"
        if self.contest != DEFAULT_CONTEST.name:
            key += f" contest={self.contest}"
        return key

    def run(self, runs_dir: str | None = None) -> dict[str, Any]:
        """Play it: :func:`run_job`."""
        return run_job(self, runs_dir)

    def fields(self) -> dict[str, Any]:
        """The job's description as the first fields of its ``results.jsonl`` row."""
        return {
            "key": self.key,
            "arena": self.arena.label,
            "family": self.arena.family,
            "controller": self.controller,
            "mapper": self.mapper,
            "odometry_noise": self.odometry_noise,
            "governor": self.governor,
            "scan_noise_std": self.scan_noise_std,
            "seed": self.seed,
            "time_limit_s": self.time_limit_s,
            "contest": self.contest,
        }


def generated_arena(seed: int, family: str = DEFAULT_FAMILY) -> Arena:
    """The generated arena of ``seed`` in ``family``.

    A classic arena keeps the key and label it had before families existed
    (``arena-seed=3``, ``arena-seed 3``), so older ``results.jsonl`` files resume.
    """
    if family == DEFAULT_FAMILY:
        return Arena(label=f"arena-seed {seed}", key=f"arena-seed={seed}", seed=seed,
                     family=family)
    return Arena(label=f"arena-seed {seed} ({family})", key=f"family={family} arena-seed={seed}",
                 seed=seed, family=family)


def world_file_arenas(paths: list[str], model_path: list[Path] | None = None,
                      keep_bad: bool = False) -> list[Arena]:
    """Arenas from world files and folders of them (``*.yaml``, ``*.yml`` and Gazebo
    ``*.world``, ``*.sdf``, sorted).

    Every file is loaded once here so that a bad one is known before any work: it
    raises, or with ``keep_bad`` becomes an arena whose ``error`` says why (its jobs
    are recorded as ``bad-world``, so that one bad file in a folder does not stop the
    others). A Gazebo world travels to the workers as the equivalent
    ``turtlescout-world/1`` YAML (its includes resolved through ``model_path`` here);
    its key hashes the ``.world`` file.

    Raises
    ------
    InputError
        A missing path or an empty folder; an invalid world file, unless ``keep_bad``.
    """
    arenas = []
    for given in paths:
        path = Path(given)
        if path.is_dir():
            files = sorted(p for p in path.iterdir() if p.suffix in WORLD_SUFFIXES)
            if not files:
                raise InputError(f"{given}: no world files (*.yaml, *.world) in the folder")
        elif path.exists():
            files = [path]
        else:
            raise InputError(f"{given}: no such file or folder")
        for file in files:
            try:
                arenas.append(_world_file_arena(file, model_path))
            except Exception as exc:  # a bad world, or a fault of ours reading it
                if not keep_bad:
                    raise
                message = str(exc) if isinstance(exc, InputError) else (
                    f"{file}: cannot load it: {type(exc).__name__}: {exc}")
                arenas.append(Arena(label=str(file), key=f"world={file.name}@{_digest(file)}",
                                    error=message.splitlines()[0] if message else repr(exc)))
    return arenas


def _world_file_arena(file: Path, model_path: list[Path] | None) -> Arena:
    import yaml

    from turtlescout.world.files import GAZEBO_SUFFIXES, load_world, world_to_dict

    gazebo = file.suffix.lower() in GAZEBO_SUFFIXES
    world = load_world(file, model_path or []) if gazebo else load_world(file)
    text = file.read_text(encoding="utf-8")
    digest = hashlib.sha1(text.encode()).hexdigest()[:12]
    if gazebo:
        text = yaml.safe_dump(world_to_dict(world), sort_keys=False)
    return Arena(label=str(file), key=f"world={file.name}@{digest}", world_text=text)


def _digest(file: Path) -> str:
    """The 12 first hex digits of the SHA-1 of a file's bytes (as a good world's key has
    for its text), so that a fixed file is played anew; ``unreadable`` for what is no
    regular file or cannot be read (never read without end: ``/dev/zero``)."""
    sha = hashlib.sha1()
    try:
        if not file.is_file():
            return "unreadable"
        with file.open("rb") as f:
            while chunk := f.read(1 << 20):
                sha.update(chunk)
    except OSError:
        return "unreadable"
    return sha.hexdigest()[:12]


def cross_product(
    arenas: list[Arena],
    controllers: list[str],
    mappers: list[str],
    noises: list[str],
    seeds: list[int],
    time_limit_s: float,
    *,
    governors: Sequence[str] = (DEFAULT_GOVERNOR,),
    scan_noise_std: float = 0.0,
    sandbox: str = "auto",
    contest: str = DEFAULT_CONTEST.name,
) -> list[Job]:
    """Every combination, arena-major: arenas x controllers x mappers x noises x governors
    x seeds, each with ``time_limit_s``, ``scan_noise_std``, ``sandbox`` and ``contest``.

    Raises
    ------
    InputError
        More than :data:`MAX_JOBS` jobs (counted before any is made).
    """
    n = math.prod(len(x) for x in (arenas, controllers, mappers, noises, governors, seeds))
    if n > MAX_JOBS:
        raise InputError(f"the sweep has {n:,} jobs, more than the {MAX_JOBS:,} of one "
                         "sweep: split it (fewer --arena-seeds, --seeds, ...)")
    return [
        Job(arena, controller, mapper, noise, seed, time_limit_s, governor, scan_noise_std,
            sandbox, contest)
        for arena, controller, mapper, noise, governor, seed in itertools.product(
            arenas, controllers, mappers, noises, governors, seeds
        )
    ]


def parse_seed_range(text: str, flag: str) -> list[int]:
    """``N``, ``N-M`` or a comma-separated list of those, as a list without repeats.

    Raises
    ------
    InputError
        ``--arena-seeds: expected N or N-M, got 'x'``, or more seeds than
        :data:`MAX_JOBS` (counted before any list is made).
    """
    ranges: list[range] = []
    for part in text.split(","):
        lo, dash, hi = part.strip().partition("-")
        numbers = (lo, hi) if dash else (lo,)
        if not all(n.isascii() and n.isdigit() for n in numbers):
            raise InputError(f"{flag}: expected N or N-M, got {_short(text)!r}")
        if any(len(n) > 18 for n in numbers):
            raise InputError(f"{flag}: seeds have at most 18 digits, got {_short(text)!r}")
        first, last = int(lo), int(hi) if dash else int(lo)
        if last < first:
            raise InputError(f"{flag}: expected N or N-M with N <= M, got {_short(text)!r}")
        ranges.append(range(first, last + 1))
    count = _union_size(ranges)
    if count > MAX_JOBS:
        raise InputError(f"{flag}: {count:,} seeds, more than the {MAX_JOBS:,} jobs of one "
                         "sweep: split it")
    return list(dict.fromkeys(s for r in ranges for s in r))


def _union_size(ranges: list[range]) -> int:
    """How many numbers the ranges (of step 1) hold together."""
    total = 0
    end: int | None = None
    for r in sorted(ranges, key=lambda r: r.start):
        start = r.start if end is None else max(r.start, end)
        if r.stop > start:
            total += r.stop - start
        end = r.stop if end is None else max(end, r.stop)
    return total


def _short(text: str, limit: int = 60) -> str:
    return text if len(text) <= limit else text[:limit - 3] + "..."


def parse_names(text: str, flag: str) -> list[str]:
    """A comma-separated list of names, without blanks and repeats."""
    names = list(dict.fromkeys(n.strip() for n in text.split(",") if n.strip()))
    if not names:
        raise InputError(f"{flag}: expected one or more comma-separated names, got {text!r}")
    return names


def failure_row(job: SweepJob, status: str, error: str) -> dict[str, Any]:
    """The row of a job that produced no metrics (a timeout, a dead worker)."""
    return {**job.fields(), "status": status, "error": error}


def timeout_row(job: SweepJob, timeout_s: float) -> dict[str, Any]:
    """The row of a job that outlived the job timeout of ``timeout_s`` wall seconds."""
    return failure_row(job, RunStatus.TIMEOUT,
                       f"exceeded the job timeout of {timeout_s:g} s wall time")


def run_job(job: Job, runs_dir: str | None = None) -> dict[str, Any]:
    """Build the arena, play the contest and return its ``results.jsonl`` row.

    Never raises: a controller fault is in the row's ``status``/``error`` as
    :func:`turtlescout.play` reports it, a world file that did not load is
    ``bad-world`` (not played), and any other failure (building the arena, say)
    becomes status ``crashed``. With ``runs_dir`` the
    run's folder (metrics.json, map, trajectory, report.png) is also written there.
    """
    if job.arena.error is not None:  # a world file that would not load: not played
        return failure_row(job, RunStatus.BAD_WORLD, job.arena.error)
    try:
        from turtlescout.api import play

        out = None if runs_dir is None else Path(runs_dir) / run_folder_name(job)
        result = play(job.arena.build(), job.controller, job.mapper, contest=job.contest,
                      odometry_noise=job.odometry_noise, seed=job.seed,
                      time_limit_s=job.time_limit_s, governor=job.governor,
                      scan_noise_std=job.scan_noise_std, out=out, sandbox=job.sandbox)
        row = {**job.fields(), **result.metrics}
        row["key"] = job.key
        if result.record.traceback:
            row["traceback"] = result.record.traceback
        return clean_json(row)
    except Exception as exc:
        row = failure_row(job, RunStatus.CRASHED, repr(exc))
        row["traceback"] = traceback.format_exc()
        return row


def run_folder_name(job: Job) -> str:
    """A file-system-safe folder name for a job's run folder (``--keep-runs``).

    Its key, made safe (ASCII letters, digits and ``-=._@``; ``__`` between fields)
    and cut at :data:`RUN_FOLDER_CHARS`, then ``__`` and the first 10 hex digits of
    the SHA-1 of the whole key: two jobs never share a folder, however long their
    keys (a ``module:Class`` controller, a world file's name) or however alike once
    made safe.
    """
    safe = "".join(c if (c.isascii() and c.isalnum()) or c in "-=._@" else "_"
                   for c in job.key.replace(" ", "__"))
    digest = hashlib.sha1(job.key.encode("utf-8", "surrogatepass")).hexdigest()[:10]
    return f"{safe[:RUN_FOLDER_CHARS]}__{digest}"


def clean_json(value: Any) -> Any:
    """Plain JSON types: numpy scalars to Python, non-finite floats to None."""
    if isinstance(value, dict):
        return {str(k): clean_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [clean_json(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
