"""Build the project's own contest-style C++ node with Debian's catkin.

``build_contest_node(workspace)`` lays out a catkin workspace (``src/kobuki_msgs``
from :func:`turtlescout.ros.kobuki.write_package`, ``src/contest_node`` copied from
beside this file), runs ``catkin_make`` and returns the executable and the
environment that ``devel/setup.bash`` adds. ``build_on_underlay(root)`` builds the
same node as the README tells a team to: ``kobuki_msgs`` installed in a workspace of
its own (``root/kobuki_ws``), the node (without ``add_dependencies``, as the course
template has it) in ``root/catkin_ws`` on top of it. ``catkin_unavailable_reason()``
says why that cannot work here (``None`` when it can). Pure functions: tests import them.

What Debian's catkin needs: no ``CMAKE_PREFIX_PATH`` and no sourced setup file (the
ROS packages live under ``/usr``, which CMake searches anyway), but a Python that
has ``catkin_pkg``. CMake's ``FindPythonInterp`` takes the first ``python3`` on
``PATH``, which on a machine with pyenv is not Debian's, and the configure step then
fails ("Make sure that you have installed catkin_pkg"); so ``catkin_make`` is given
``-DPYTHON_EXECUTABLE`` of the interpreter it runs itself (its ``#!`` line,
``/usr/bin/python3``).
"""

from __future__ import annotations

import glob
import os
import shutil
import subprocess
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

from turtlescout.ros.kobuki import write_package

NODE_SOURCE = Path(__file__).resolve().parent / "contest_node"
NODE_PACKAGE = "contest_node"
NODE_EXECUTABLE = "contest_node"
BUILD_TIMEOUT = 900.0  # s; a cold build takes well under a minute on 2 cores
LOG_TAIL_LINES = 40
# Where a Debian ROS 1 install keeps the CMake configs a C++ node needs.
_CMAKE_CONFIGS = ("roscpp", "message_generation", "std_msgs", "geometry_msgs", "nav_msgs",
                  "sensor_msgs")


class CatkinBuildError(RuntimeError):
    """``catkin_make`` failed; the message ends with the tail of its output."""


class BuiltNode(NamedTuple):
    """A built contest node: the executable, and the variables to run it with."""

    executable: Path
    env: dict[str, str]  # what devel/setup.bash sets or changes, to merge into os.environ


def catkin_python() -> str:
    """The Python interpreter ``catkin_make`` runs under (from its ``#!`` line).

    Returns
    -------
    str
        Its path; ``/usr/bin/python3`` when ``catkin_make`` is not found or unreadable.
    """
    catkin_make = shutil.which("catkin_make")
    if catkin_make:
        try:
            with open(catkin_make, "rb") as f:
                first = f.readline().decode("utf-8", "replace").strip()
        except OSError:
            first = ""
        if first.startswith("#!"):
            words = first[2:].split()
            if words and Path(words[0]).name == "env" and len(words) > 1:
                found = shutil.which(words[1])
                if found:
                    return found
            elif words:
                return words[0]
    return "/usr/bin/python3"


def _cmake_config_found(package: str) -> bool:
    """Whether CMake's ``find_package(<package>)`` would find a config under /usr or a prefix."""
    prefixes = [p for p in os.environ.get("CMAKE_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append("/usr")
    for prefix in prefixes:
        patterns = (f"{prefix}/share/{package}/cmake/{package}Config.cmake",
                    f"{prefix}/lib/*/cmake/{package}/{package}Config.cmake",
                    f"{prefix}/lib/cmake/{package}/{package}Config.cmake")
        if any(glob.glob(p) for p in patterns):
            return True
    return False


def catkin_unavailable_reason() -> str | None:
    """Why a catkin C++ node cannot be built here, or ``None`` when it can.

    Checks for ``catkin_make``, ``cmake``, ``make`` and a C++ compiler on ``PATH``,
    ``catkin_pkg``/``genmsg``/``gencpp`` in catkin's own Python, and the CMake
    configs of roscpp, message_generation and the message packages the node uses.

    Returns
    -------
    str or None
        A one-line reason naming what is missing (and the Debian packages that
        bring it), or ``None``.
    """
    for tool, debian in (("catkin_make", "catkin"), ("cmake", "cmake"), ("make", "make"),
                         ("c++", "g++")):
        if shutil.which(tool) is None:
            return f"{tool} not found on PATH (apt-get install {debian})"
    python = catkin_python()
    probe = subprocess.run([python, "-c", "import catkin_pkg, genmsg, gencpp"],
                           capture_output=True, text=True, check=False)
    if probe.returncode != 0:
        last = (probe.stderr.strip().splitlines() or ["?"])[-1]
        return (f"catkin's python {python} cannot import catkin_pkg/genmsg/gencpp ({last}); "
                "apt-get install python3-catkin-pkg ros-message-generation")
    missing = [p for p in _CMAKE_CONFIGS if not _cmake_config_found(p)]
    if missing:
        return (f"no CMake config for {', '.join(missing)} "
                "(apt-get install ros-core-dev libroscpp-dev ros-message-generation)")
    return None


def catkin_available() -> bool:
    """Whether :func:`build_contest_node` can work here (see :func:`catkin_unavailable_reason`).

    Returns
    -------
    bool
        True when every tool and CMake config is there.
    """
    return catkin_unavailable_reason() is None


def _tail(text: str, lines: int = LOG_TAIL_LINES) -> str:
    """The last ``lines`` lines of ``text``."""
    return "\n".join(text.rstrip().splitlines()[-lines:])


def setup_env(space: Path) -> dict[str, str]:
    """The variables that sourcing ``space/setup.bash`` sets or changes.

    Parameters
    ----------
    space : Path
        A catkin workspace's devel or install space (the folder holding
        ``setup.bash``). A devel space's file chains the workspaces it was built on
        (the ``CMAKE_PREFIX_PATH`` of its configure step), so its variables are the
        combined ones.

    Returns
    -------
    dict of str to str
        Name to new value (``ROS_PACKAGE_PATH``, ``CMAKE_PREFIX_PATH``,
        ``LD_LIBRARY_PATH``, ``PYTHONPATH``, ...), to merge into a copy of
        ``os.environ``. ``ROS_MASTER_URI`` is left out: the master's own env says it.
    """
    script = f'source "{space / "setup.bash"}" >/dev/null && env -0'
    proc = subprocess.run(["bash", "-c", script], capture_output=True, check=False)
    if proc.returncode != 0:
        raise CatkinBuildError(f"{space / 'setup.bash'}: could not be sourced\n"
                               + _tail(proc.stderr.decode("utf-8", "replace")))
    after = {}
    for item in proc.stdout.decode("utf-8", "replace").split("\0"):
        name, sep, value = item.partition("=")
        if sep:
            after[name] = value
    # ROS_MASTER_URI is only ros_environment's default (localhost:11311): whoever runs
    # the master says where it is.
    ignore = {"_", "SHLVL", "PWD", "OLDPWD", "ROS_MASTER_URI"}
    return {k: v for k, v in after.items()
            if k not in ignore and not k.startswith("BASH_FUNC_") and os.environ.get(k) != v}


def _catkin_make(workspace: Path, targets: Sequence[str] = (), timeout: float = BUILD_TIMEOUT,
                 env: Mapping[str, str] | None = None) -> str:
    """Run ``catkin_make [TARGETS] -j2 -DPYTHON_EXECUTABLE=...`` in ``workspace``.

    Parameters
    ----------
    workspace : Path
        The workspace folder (absolute), holding ``src/``.
    targets : sequence of str
        Make targets, e.g. ``("install",)``; none builds the devel space only.
    timeout : float
        Seconds ``catkin_make`` may take.
    env : mapping of str to str, optional
        Variables to add to ``os.environ`` for it (a sourced underlay's).

    Returns
    -------
    str
        Its output (also written to ``workspace/catkin_make.log``).

    Raises
    ------
    CatkinBuildError
        When it is not found, fails or times out; the message ends with the tail of
        its output.
    """
    # catkin_make takes its base path from $PWD, not the process's cwd: say it.
    command = ["catkin_make", *targets, "--directory", str(workspace), "-j2",
               f"-DPYTHON_EXECUTABLE={catkin_python()}"]
    name = " ".join(command[:1 + len(targets)])
    try:
        proc = subprocess.run(command, cwd=workspace,
                              env={**os.environ, **(env or {}), "PWD": str(workspace)},
                              stdin=subprocess.DEVNULL,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True, timeout=timeout, check=False)
    except FileNotFoundError as e:
        raise CatkinBuildError(f"catkin_make not found: {e}") from None
    except subprocess.TimeoutExpired as e:
        out = e.output.decode("utf-8", "replace") if isinstance(e.output, bytes) else e.output
        raise CatkinBuildError(f"{name} timed out after {timeout:.0f} s in {workspace}\n"
                               + _tail(out or "")) from None
    (workspace / "catkin_make.log").write_text(proc.stdout)
    if proc.returncode != 0:
        raise CatkinBuildError(f"{name} failed (exit {proc.returncode}) in {workspace}\n"
                               + _tail(proc.stdout))
    return proc.stdout


def _node_executable(workspace: Path, output: str) -> Path:
    """The node ``catkin_make`` built in ``workspace``'s devel space, checked to be there."""
    executable = workspace / "devel" / "lib" / NODE_PACKAGE / NODE_EXECUTABLE
    if not os.access(executable, os.X_OK):
        raise CatkinBuildError(f"catkin_make made no {executable}\n" + _tail(output))
    return executable


def build_contest_node(workspace: Path, timeout: float = BUILD_TIMEOUT) -> BuiltNode:
    """Create a catkin workspace at ``workspace`` and build the contest node in it.

    ``src/`` gets turtlescout's ``kobuki_msgs`` and a fresh copy of ``contest_node``;
    then ``catkin_make`` runs in ``workspace`` (``-j2``, the machine's two cores).
    Calling it again on the same workspace rebuilds incrementally.

    Parameters
    ----------
    workspace : Path
        The workspace folder (created if missing).
    timeout : float
        Seconds ``catkin_make`` may take.

    Returns
    -------
    BuiltNode
        ``(executable, env)``: the built ``devel/lib/contest_node/contest_node`` and
        what ``devel/setup.bash`` adds to the environment. The executable itself
        needs only ``ROS_MASTER_URI`` (its libraries are Debian's, under /usr); the
        env is what ``rosrun contest_node contest_node`` would also need.

    Raises
    ------
    CatkinBuildError
        When ``catkin_make`` fails, times out or leaves no executable; the message
        ends with the tail of its output.
    """
    workspace = Path(workspace).resolve()
    src = workspace / "src"
    write_package(src)
    node_dir = src / NODE_PACKAGE
    shutil.copytree(NODE_SOURCE, node_dir, dirs_exist_ok=True)
    output = _catkin_make(workspace, timeout=timeout)
    return BuiltNode(_node_executable(workspace, output), setup_env(workspace / "devel"))


def _drop_add_dependencies(cmakelists: Path) -> None:
    """Remove the ``add_dependencies(...)`` line (and the comment just above it).

    Raises
    ------
    CatkinBuildError
        When there is no such line: the underlay build would prove nothing.
    """
    lines = cmakelists.read_text().splitlines(keepends=True)
    kept: list[str] = []
    for line in lines:
        if line.lstrip().startswith("add_dependencies("):
            if kept and kept[-1].lstrip().startswith("#"):
                kept.pop()
            continue
        kept.append(line)
    if len(kept) == len(lines):
        raise CatkinBuildError(f"{cmakelists}: no add_dependencies(...) line to drop")
    cmakelists.write_text("".join(kept))


def build_on_underlay(root: Path, timeout: float = BUILD_TIMEOUT) -> BuiltNode:
    """Build the contest node as the README tells a team to: on a kobuki_msgs underlay.

    1. ``root/kobuki_ws/src`` gets turtlescout's ``kobuki_msgs``, and
       ``catkin_make install`` runs in ``root/kobuki_ws``;
    2. ``root/catkin_ws/src`` gets a copy of ``contest_node`` without its
       ``add_dependencies`` line (the course template has none), and ``catkin_make``
       runs in ``root/catkin_ws`` with the variables of
       ``root/kobuki_ws/install/setup.bash``, as after ``source``-ing it.

    Calling it again on the same ``root`` rebuilds incrementally.

    Parameters
    ----------
    root : Path
        The folder to hold both workspaces (created if missing).
    timeout : float
        Seconds each ``catkin_make`` may take.

    Returns
    -------
    BuiltNode
        ``(executable, env)``: ``root/catkin_ws/devel/lib/contest_node/contest_node``
        and what ``root/catkin_ws/devel/setup.bash`` adds to the environment, which
        chains the underlay (both workspaces are on ``ROS_PACKAGE_PATH`` and
        ``CMAKE_PREFIX_PATH``): enough for ``rosrun contest_node contest_node``.

    Raises
    ------
    CatkinBuildError
        When either build fails, times out or leaves no executable or setup file;
        the message ends with the tail of the output.
    """
    root = Path(root).resolve()
    underlay = root / "kobuki_ws"
    write_package(underlay / "src")
    output = _catkin_make(underlay, ("install",), timeout=timeout)
    install = underlay / "install"
    if not (install / "setup.bash").is_file():
        raise CatkinBuildError(f"catkin_make install made no {install / 'setup.bash'}\n"
                               + _tail(output))
    underlay_env = setup_env(install)

    workspace = root / "catkin_ws"
    node_dir = workspace / "src" / NODE_PACKAGE
    shutil.copytree(NODE_SOURCE, node_dir, dirs_exist_ok=True)
    _drop_add_dependencies(node_dir / "CMakeLists.txt")
    output = _catkin_make(workspace, timeout=timeout, env=underlay_env)
    return BuiltNode(_node_executable(workspace, output), setup_env(workspace / "devel"))
