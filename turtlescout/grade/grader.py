"""Grade a class: read every submission, build each once, play each on every world and
seed, and write the leaderboard. A stopped grading resumes: ``OUT/results.jsonl``
holds every finished run, keyed by the team's files, the world and the seed.

Each run is the command line in a process of its own (:mod:`turtlescout.grade.jobs`),
so a submission that crashes, hangs or exhausts its limits costs only its own row.
A ROS node is started by ``ros sim`` in the sandbox, with its own network and ROS
graph (its own master, or its own DDS discovery on a private loopback): jobs run side
by side without crosstalk. It sees the host read-only with the worlds, the other
teams' folders and builds and every run but its own hidden.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from turtlescout.bench.jobs import Arena
from turtlescout.bench.results import RESULTS_FILE, ResultsWriter, read_results
from turtlescout.bench.sweep import sweep_lock
from turtlescout.errors import InputError
from turtlescout.grade.build import Build, build_submission
from turtlescout.grade.jobs import LOGS_FOLDER, RUNS_FOLDER, WORLDS_FOLDER, GradeJob
from turtlescout.grade.manifest import Submission, find_submissions, read_submission
from turtlescout.grade.rubric import Rubric, TeamScore, rank, term_value
from turtlescout.rulebook import contest_profile

BUILDS_FOLDER = "builds"
DIGEST_MAX_BYTES = 256 << 20  # of a submission's files hashed; more is hashed by size only
DIGEST_MAX_FILES = 100_000
ROS_PYTHON_VARS = {"1": "TURTLESCOUT_ROS1_PYTHON", "2": "TURTLESCOUT_ROS2_PYTHON"}
ROS_MODULES = {"1": "rospy", "2": "rclpy"}
PYTHON_WORDS = ("python", "python3")


@dataclass
class Team:
    """A submission folder as graded: its manifest (None if unreadable) and build."""

    folder: Path
    slug: str
    submission: Submission | None
    digest: str
    build: Build
    team_name: str


@dataclass
class GradeResult:
    """What :func:`grade_class` did: the ranking and its files."""

    standings: list[TeamScore]
    rubric: Rubric
    out_dir: Path
    complete: bool
    jobs_run: int
    jobs_skipped: int
    worlds: list[str] = field(default_factory=list)


def ros_python(ros: str, given: str | None = None) -> str | None:
    """The Python that plays a ROS ``ros`` node's bridge: ``given``, else the variable
    ``TURTLESCOUT_ROS1_PYTHON``/``TURTLESCOUT_ROS2_PYTHON``, else this Python if it
    imports rospy/rclpy; None when none does."""
    for candidate in (given, os.environ.get(ROS_PYTHON_VARS[ros])):
        if candidate:
            return candidate
    probe = subprocess.run([sys.executable, "-c", f"import {ROS_MODULES[ros]}"],
                           capture_output=True, check=False)
    return sys.executable if probe.returncode == 0 else None


def digest_of(folder: Path) -> str:
    """12 hex digits of the SHA-1 of a folder's file names and contents. Symlinks count
    by their target's name and are never followed; past :data:`DIGEST_MAX_BYTES` files
    count by size, past :data:`DIGEST_MAX_FILES` not at all (a hostile folder costs
    little)."""
    sha = hashlib.sha1()
    budget, files = DIGEST_MAX_BYTES, 0
    for top, dirs, names in os.walk(folder, followlinks=False):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for name in sorted(names) + [d for d in dirs if os.path.islink(os.path.join(top, d))]:
            files += 1
            if files > DIGEST_MAX_FILES:
                return sha.hexdigest()[:12]
            path = Path(top, name)
            sha.update(path.relative_to(folder).as_posix().encode("utf-8", "surrogatepass")
                       + b"\0")
            try:
                if path.is_symlink():
                    sha.update(os.readlink(path).encode("utf-8", "surrogatepass"))
                elif path.is_file():
                    size = path.stat().st_size
                    if size <= budget:
                        budget -= size
                        sha.update(path.read_bytes())
                    else:
                        sha.update(str(size).encode())
            except OSError:
                sha.update(b"unreadable")
    return sha.hexdigest()[:12]


def grade_class(
    class_dir: Path,
    out_dir: Path,
    arenas: Sequence[Arena],
    *,
    seeds: Sequence[int] = (0,),
    contest: str = "mie443-2021",
    time_limit_s: float | None = None,
    workers: int = 1,
    scheduler: Any = None,
    rubric: Rubric | None = None,
    sandbox: str = "auto",
    governor: str = "off",
    ros1_python: str | None = None,
    ros2_python: str | None = None,
    wall_limit_s: float | None = None,
    hide: Sequence[Path] = (),
    progress: Callable[[int, int, str], None] | None = None,
    should_stop: Callable[[], bool] = lambda: False,
) -> GradeResult:
    """Grade every submission of ``class_dir`` on ``arenas`` x ``seeds`` into ``out_dir``.

    ``progress(done, total, what)`` is called as builds and runs finish. ``hide``: more
    folders no submission may see (the worlds' folder). ``wall_limit_s``: one run's
    wall-clock limit (default: the time limit's wall time at 1x, plus 5 minutes).
    ``governor``: turtlescout's speed governor for every team (default off: the speed
    rules are the team's to keep, and the referee counts violations).

    Raises
    ------
    InputError
        No submissions, no arenas, or ``out_dir`` in use by another grading.
    """
    if not arenas:
        raise InputError("no worlds to grade on")
    profile = contest_profile(contest)
    limit = float(time_limit_s if time_limit_s is not None else profile.rules.time_limit_s)
    wall = float(wall_limit_s if wall_limit_s is not None else limit + 300.0)
    rubric = rubric or Rubric()
    out_dir = Path(out_dir).absolute()
    if out_dir.resolve().is_relative_to(Path(class_dir).resolve()):
        raise InputError(f"{out_dir}: inside the class folder {class_dir}: it would be "
                         "graded as a team; put it elsewhere")
    folders = find_submissions(class_dir)
    with sweep_lock(out_dir):
        teams = _read_teams(folders)
        # Everything of the grading but the builds (each team's own is shown to it).
        hidden_common = list(dict.fromkeys([
            out_dir / RUNS_FOLDER, out_dir / WORLDS_FOLDER, out_dir / LOGS_FOLDER,
            out_dir / RESULTS_FILE, *(p for p in out_dir.iterdir() if p.name != BUILDS_FOLDER),
            *[Path(h).absolute() for h in hide]]))
        total_builds = sum(t.submission is not None for t in teams)
        done = 0

        def hidden_from(team: Team) -> list[Path]:  # the grading's files, the other teams'
            return [*hidden_common, *(p for t in teams if t is not team
                                      for p in (t.folder, out_dir / BUILDS_FOLDER / t.slug))]

        for team in teams:
            if team.submission is None:
                continue
            team.build = _cached_build(team, out_dir, hidden_from(team), sandbox)
            done += 1
            if progress:
                progress(done, total_builds, f"built {team.team_name}: {team.build.status}")
        pythons = {"1": ros_python("1", ros1_python), "2": ros_python("2", ros2_python)}
        jobs = []
        for team in teams:
            if team.submission is None or not team.build.ok:
                continue
            made = _jobs_for(team, arenas, seeds, contest, limit, wall, out_dir, sandbox,
                             governor, pythons, hidden_from(team))
            if isinstance(made, tuple):  # it cannot play here: the team's row says why
                team.build = Build(False, made[0], made[1], team.build.log)
                continue
            jobs.extend(made)
        results_path = out_dir / RESULTS_FILE
        finished = read_results(results_path)
        todo = [j for j in jobs if j.key not in finished.keys]
        skipped = len(jobs) - len(todo)
        complete = True
        run_count = 0
        if todo:
            with ResultsWriter(results_path) as writer:
                def on_result(row: dict[str, Any]) -> None:
                    nonlocal run_count
                    if row.get("status") == "interrupted":  # not a result: run it again
                        return
                    writer.append(row)
                    run_count += 1
                    if progress:
                        progress(skipped + run_count, len(jobs),
                                 f"{row.get('team')} on {row.get('world')} seed "
                                 f"{row.get('seed')}: {row.get('status')}")
                # A job ends itself at its wall limit: the workers' timeout is a backstop.
                backstop = wall + 120.0
                if scheduler is not None:
                    from turtlescout.bench.dask_backend import run_dask

                    complete = run_dask(todo, scheduler, on_result, should_stop, backstop)
                else:
                    from turtlescout.bench.local import run_local

                    complete = run_local(todo, max(1, workers), on_result, should_stop,
                                         backstop)
        rows = {r["key"]: r for r in read_results(results_path).rows}
        standings = rank([_standing(t, [rows[j.key] for j in jobs if j.slug == t.slug
                                        and j.key in rows], rubric) for t in teams], rubric)
        result = GradeResult(standings, rubric, out_dir, complete, run_count, skipped,
                             [a.label for a in arenas])
        from turtlescout.grade.leaderboard import write_leaderboard

        write_leaderboard(result)
        return result


def _read_teams(folders: Sequence[Path]) -> list[Team]:
    teams: list[Team] = []
    slugs: set[str] = set()
    for folder in folders:
        try:
            sub: Submission | None = read_submission(folder)
            error = ""
        except InputError as exc:
            sub, error = None, str(exc)
        base = sub.slug if sub else folder.name
        slug, n = base, 2
        while slug in slugs:
            slug, n = f"{base}-{n}", n + 1
        slugs.add(slug)
        if sub is not None and slug != sub.slug:
            sub = replace(sub, slug=slug)
        names = [t.team_name for t in teams]
        name = sub.team if sub else folder.name
        if name in names:
            name = f"{name} ({folder.name})"
        build = Build(False, "bad-submission", error) if sub is None else Build(True)
        teams.append(Team(folder.absolute(), slug, sub, digest_of(folder), build, name))
    return teams


def _cached_build(team: Team, out_dir: Path, hidden: list[Path], sandbox: str) -> Build:
    """The team's build: the one in ``builds/SLUG/build.json`` when made from the same
    files, else a new one."""
    assert team.submission is not None
    folder = out_dir / BUILDS_FOLDER / team.slug
    record = folder / "build.json"
    try:
        saved = json.loads(record.read_text())
        if saved.get("digest") == team.digest:
            return Build(saved["ok"], saved["status"], saved["error"], Path(saved["log"]),
                         dict(saved["env"]), float(saved["seconds"]))
    except (OSError, ValueError, KeyError, TypeError):
        pass
    build = build_submission(team.submission, folder, hidden=hidden, sandbox=sandbox)
    data = {**asdict(build), "log": str(build.log), "digest": team.digest}
    record.write_text(json.dumps(data))
    return build


def _jobs_for(team: Team, arenas: Sequence[Arena], seeds: Sequence[int], contest: str,
              limit: float, wall: float, out_dir: Path, sandbox: str, governor: str,
              pythons: dict[str, str | None],
              hidden: list[Path]) -> list[GradeJob] | tuple[str, str]:
    """The team's jobs, or the status and reason why it cannot play here."""
    sub = team.submission
    assert sub is not None
    common = ["--sandbox", sandbox]
    env: dict[str, str] = dict(team.build.env)
    if sub.kind == "python":
        python = sys.executable
        argv = ["run", *common, "--controller", str(sub.controller)]
    else:
        from turtlescout.sandbox import check_sandbox

        if not check_sandbox(sandbox):  # its own network and ROS graph: no crosstalk
            return ("grader-error", "ROS nodes are graded only in the sandbox, which gives "
                    "each run a ROS graph of its own (apt-get install bubblewrap; not "
                    "--sandbox off)")
        ros = sub.ros or "1"
        from turtlescout.ros.topics import topics_for

        try:
            topics_for(contest_profile(contest).robot, ros)
        except InputError as exc:  # a ROS 1 node and the TurtleBot 4
            return "incompatible", f"{contest}: {str(exc).removeprefix('--robot ')}"
        found = pythons[ros]
        if found is None:
            return ("grader-error", f"no Python with {ROS_MODULES[ros]} to play this ROS "
                    f"{ros} node: set {ROS_PYTHON_VARS[ros]} or --ros{ros}-python")
        python = found
        # the node's python3 is that Python: it has rospy or rclpy
        env["PATH"] = os.pathsep.join([os.path.dirname(python),
                                       env.get("PATH", os.environ.get("PATH", ""))])
        robot = ["--robot", "turtlebot4"] if ros == "2" and contest_profile(
            contest).robot.name == "turtlebot4" else []
        hides = [x for h in hidden for x in ("--hide", str(h))]
        if sub.kind == "ros1":
            node = ["rosrun", str(sub.package), str(sub.node)]
        else:
            node = list(sub.command)
            if node[0] in PYTHON_WORDS:
                node[0] = python  # the node's Python: the one with rclpy
        argv = ["ros", "sim", *common, "--ros", ros, "--rate", "max", *robot, *hides,
                "--", *node]
        if sub.kind == "ros1" and shutil.which("rosrun", path=env.get("PATH")) is None:
            return "grader-error", "rosrun not found on PATH (apt-get install rosbash)"
    return [GradeJob(team.team_name, team.slug, sub.kind, team.digest, arena, seed, contest,
                     limit, python, tuple(argv), str(sub.folder), tuple(sorted(env.items())),
                     wall, str(out_dir), governor)
            for arena in arenas for seed in seeds]


def _standing(team: Team, runs: list[dict[str, Any]], rubric: Rubric) -> TeamScore:
    sub = team.submission
    build = {"status": team.build.status, "error": team.build.error,
             "log": str(team.build.log) if team.build.log else "",
             "seconds": team.build.seconds}
    if not team.build.ok:
        return TeamScore(team.slug, team.team_name, sub.kind if sub else "?",
                         team.build.status, team.build.error, 0.0, 0.0, [], build)
    points = [rubric.run_points(r) for r in runs]
    failed = [r for r in runs if r.get("status") != "ok"]
    status = "ok" if not failed else f"{len(failed)} of {len(runs)} runs failed: " + ", ".join(
        dict.fromkeys(str(r.get("status")) for r in failed))
    reason = next((str(r.get("reason") or r.get("error") or "") for r in failed), "")
    ties = [term_value(r, rubric.tie_break) for r in runs]
    assert sub is not None
    return TeamScore(team.slug, team.team_name, sub.kind, status, reason,
                     sum(points) / len(points) if points else 0.0,
                     sum(ties) / len(ties) if ties else 0.0, runs, build)
