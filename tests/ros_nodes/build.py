"""Build the project's own contest-style C++ node with Debian's catkin.

``build_contest_node(workspace)`` lays out a catkin workspace (``src/kobuki_msgs``
from :func:`turtlescout.ros.kobuki.write_package`, ``src/contest_node`` copied from
beside this file), runs ``catkin_make`` and returns the executable and the
environment that ``devel/setup.bash`` adds. ``build_on_underlay(root)`` builds the
same node as the README tells a team to: ``kobuki_msgs`` installed in a workspace of
its own (``root/kobuki_ws``), the node (without ``add_dependencies``, as the course
template has it) in ``root/catkin_ws`` on top of it. ``catkin_unavailable_reason()``
says why that cannot work here (``None`` when it can). Pure functions: tests import them.

How Debian's catkin is driven (its Python, ``-DPYTHON_EXECUTABLE``): see
:mod:`turtlescout.grade.catkin`, which this builds on.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

from turtlescout.grade.catkin import (
    BUILD_TIMEOUT_S as BUILD_TIMEOUT,
)
from turtlescout.grade.catkin import (
    CatkinBuildError,
    catkin_make,
    catkin_unavailable_reason,
    setup_env,
)
from turtlescout.grade.catkin import tail as _tail
from turtlescout.ros.kobuki import write_package

NODE_SOURCE = Path(__file__).resolve().parent / "contest_node"
NODE_PACKAGE = "contest_node"
NODE_EXECUTABLE = "contest_node"


class BuiltNode(NamedTuple):
    """A built contest node: the executable, and the variables to run it with."""

    executable: Path
    env: dict[str, str]  # what devel/setup.bash sets or changes, to merge into os.environ


def catkin_available() -> bool:
    """Whether :func:`build_contest_node` can work here (see :func:`catkin_unavailable_reason`)."""
    return catkin_unavailable_reason() is None


def _catkin_make(workspace: Path, targets: Sequence[str] = (), timeout: float = BUILD_TIMEOUT,
                 env: Mapping[str, str] | None = None) -> str:
    return catkin_make(workspace, targets, timeout, env)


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
