"""Build each submission once, before any of its runs: a broken build is a row, never a
stop.

* ``python``: nothing to compile; the module must be in the folder (the manifest says).
* ``ros1``: a catkin workspace ``OUT/builds/TEAM/ws`` with turtlescout's
  ``kobuki_msgs`` and a copy of the package; ``catkin_make`` runs in the sandbox
  (the host read-only, the worlds, the other teams and the runs hidden, only the
  workspace writable), and the node must then be found as ``rosrun`` would.
* ``ros2``: nothing to compile; the command's script, when it names one, must exist.

A build's whole output goes to ``OUT/builds/TEAM/build.log``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from turtlescout.grade.catkin import (
    BUILD_TIMEOUT_S,
    CatkinBuildError,
    catkin_make,
    catkin_unavailable_reason,
    setup_env,
)
from turtlescout.grade.manifest import Submission
from turtlescout.sandbox import NOBODY, Limits, check_sandbox, limit_hit, spawn, stop
from turtlescout.sandbox.bwrap import as_root

BUILD_LIMITS = Limits(memory_bytes=4 << 30, cpu_seconds=1800, processes=512)
IGNORED_COPY = shutil.ignore_patterns(".git", "build", "devel", "install", "__pycache__")


@dataclass(frozen=True)
class Build:
    """A submission's build: ``ok``, or the ``status`` and first ``error`` line of why not.

    ``env`` holds what the node needs added to its environment (a catkin devel space's
    variables); ``log`` the build log's path.
    """

    ok: bool
    status: str = "ok"
    error: str = ""
    log: Path | None = None
    env: dict[str, str] = field(default_factory=dict)
    seconds: float = 0.0


def build_submission(sub: Submission, build_dir: Path, hidden: Sequence[Path] = (),
                     sandbox: str = "auto", timeout_s: float = BUILD_TIMEOUT_S) -> Build:
    """Build ``sub`` into ``build_dir`` (made anew); never raises for the team's faults."""
    started = time.monotonic()
    if build_dir.exists():
        shutil.rmtree(build_dir)
    build_dir.mkdir(parents=True)
    log = build_dir / "build.log"
    if sub.kind == "ros1":
        result = _build_catkin(sub, build_dir, log, hidden, sandbox, timeout_s)
    else:
        what = sub.controller if sub.kind == "python" else " ".join(sub.command)
        log.write_text(f"{sub.kind} submission: nothing to compile ({what})\n")
        result = Build(True, log=log)
        if sub.kind == "ros2":
            script = next((a for a in sub.command[1:] if a.endswith(".py")), None)
            if script and not (sub.folder / script).is_file():
                result = _failed(log, f"command: {script} not found in {sub.folder}")
    return Build(result.ok, result.status, result.error, log, result.env,
                 round(time.monotonic() - started, 1))


def _failed(log: Path, error: str, status: str = "build-failed") -> Build:
    with log.open("a") as f:
        f.write(error + "\n")
    return Build(False, status, error, log)


def _build_catkin(sub: Submission, build_dir: Path, log: Path, hidden: Sequence[Path],
                  sandbox: str, timeout_s: float) -> Build:
    from turtlescout.ros.kobuki import write_package

    missing = catkin_unavailable_reason()
    if missing:
        return _failed(log, f"cannot build ROS 1 packages on this machine: {missing}",
                       status="grader-error")
    workspace = build_dir / "ws"
    src = workspace / "src"
    write_package(src)
    source = sub.folder / sub.path if sub.path else sub.folder
    shutil.copytree(source, src / (sub.package or "package"), ignore=IGNORED_COPY,
                    symlinks=True)
    if as_root() and check_sandbox(sandbox):
        for root, dirs, files in os.walk(workspace):
            for name in (root, *(os.path.join(root, n) for n in dirs + files)):
                os.lchown(name, NOBODY, NOBODY)
    try:
        output = catkin_make(workspace, timeout=timeout_s,
                             runner=_sandboxed(sandbox, workspace, hidden))
    except CatkinBuildError as exc:
        text = (workspace / "catkin_make.log")
        with log.open("w") as f:
            f.write(text.read_text() if text.is_file() else "")
            f.write("\n" + str(exc) + "\n")
        return Build(False, "build-failed", first_error(log.read_text()) or
                     str(exc).splitlines()[0], log)
    log.write_text(output)
    env = setup_env(workspace / "devel")
    if not _node_found(workspace, sub):
        return _failed(log, f"catkin_make built no node {sub.node!r} in package "
                            f"{sub.package!r} (rosrun {sub.package} {sub.node})")
    return Build(True, log=log, env=env)


def _node_found(workspace: Path, sub: Submission) -> bool:
    """Whether ``rosrun PACKAGE NODE`` would find the node: an executable of that name in
    the devel space's ``lib/PACKAGE`` or anywhere in the package's source."""
    assert sub.node and sub.package
    lib = workspace / "devel" / "lib" / sub.package / sub.node
    if os.access(lib, os.X_OK) and lib.is_file():
        return True
    return any(p.name == sub.node and os.access(p, os.X_OK) and p.is_file()
               for p in (workspace / "src" / sub.package).rglob(sub.node))


def _sandboxed(mode: str, workspace: Path, hidden: Sequence[Path]):
    """A :data:`~turtlescout.grade.catkin.Runner` that runs the build in the sandbox: the
    host read-only, ``hidden`` hidden, only ``workspace`` writable, no network."""

    def run(argv: list[str], cwd: Path, env: dict[str, str], timeout: float) -> tuple[int, str]:
        out_path = workspace / ".build-output"
        with out_path.open("w+") as out:
            proc = spawn(argv, mode=mode, env=env, host_fs=True, hidden=hidden,
                         writable=[workspace], cwd=cwd, limits=BUILD_LIMITS, stdout=out,
                         stderr=subprocess.STDOUT)
            try:
                code = proc.wait(timeout)
            except subprocess.TimeoutExpired:
                stop(proc)
                out.seek(0)
                raise subprocess.TimeoutExpired(argv, timeout, out.read()) from None
            hit = limit_hit(proc)
            stop(proc)
            out.seek(0)
            text = out.read()
        out_path.unlink()
        if hit:
            text += f"\nthe build hit its {hit}\n"
        return code if code is not None else -9, text

    return run


def first_error(text: str) -> str:
    """The first line of ``text`` that looks like an error (a compiler's ``error:``, CMake
    ``Error``, a Python ``...Error:``), else its last non-blank line."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    for ln in lines:
        low = ln.lower()
        if "error:" in low or low.startswith("cmake error") or "error " in low[:12]:
            return ln[:300]
    return lines[-1][:300] if lines else ""
