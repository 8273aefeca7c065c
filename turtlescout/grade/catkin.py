"""Building a team's catkin package with Debian's ROS 1: ``catkin_make`` in a workspace.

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
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

BUILD_TIMEOUT_S = 900.0  # a cold build takes well under a minute on 2 cores
LOG_TAIL_LINES = 40
# Where a Debian ROS 1 install keeps the CMake configs a C++ node needs.
_CMAKE_CONFIGS = ("roscpp", "message_generation", "std_msgs", "geometry_msgs", "nav_msgs",
                  "sensor_msgs")
# Runs a command: (argv, cwd, env, timeout) -> (exit code, output); raises
# subprocess.TimeoutExpired. The default is a plain subprocess; grade's is sandboxed.
Runner = Callable[[list[str], Path, dict[str, str], float], tuple[int, str]]


class CatkinBuildError(RuntimeError):
    """``catkin_make`` failed; the message ends with the tail of its output."""


def catkin_python() -> str:
    """The Python interpreter ``catkin_make`` runs under (from its ``#!`` line);
    ``/usr/bin/python3`` when ``catkin_make`` is not found or unreadable."""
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
    """Why a catkin C++ node cannot be built here (one line naming what is missing and
    the Debian packages that bring it), or ``None`` when it can."""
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


def tail(text: str, lines: int = LOG_TAIL_LINES) -> str:
    """The last ``lines`` lines of ``text``."""
    return "\n".join(text.rstrip().splitlines()[-lines:])


def setup_env(space: Path) -> dict[str, str]:
    """The variables that sourcing ``space/setup.bash`` sets or changes (a devel or
    install space; a devel space chains the workspaces it was built on), to merge into
    a copy of ``os.environ``. ``ROS_MASTER_URI`` is left out: the master's own env says
    it.

    Raises
    ------
    CatkinBuildError
        The file cannot be sourced.
    """
    script = f'source "{space / "setup.bash"}" >/dev/null && env -0'
    proc = subprocess.run(["bash", "-c", script], capture_output=True, check=False)
    if proc.returncode != 0:
        raise CatkinBuildError(f"{space / 'setup.bash'}: could not be sourced\n"
                               + tail(proc.stderr.decode("utf-8", "replace")))
    after = {}
    for item in proc.stdout.decode("utf-8", "replace").split("\0"):
        name, sep, value = item.partition("=")
        if sep:
            after[name] = value
    ignore = {"_", "SHLVL", "PWD", "OLDPWD", "ROS_MASTER_URI"}
    return {k: v for k, v in after.items()
            if k not in ignore and not k.startswith("BASH_FUNC_") and os.environ.get(k) != v}


def _plain(argv: list[str], cwd: Path, env: dict[str, str], timeout: float) -> tuple[int, str]:
    proc = subprocess.run(argv, cwd=cwd, env=env, stdin=subprocess.DEVNULL,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          errors="replace", timeout=timeout, check=False)
    return proc.returncode, proc.stdout


def catkin_make(workspace: Path, targets: Sequence[str] = (),
                timeout: float = BUILD_TIMEOUT_S, env: Mapping[str, str] | None = None,
                runner: Runner = _plain) -> str:
    """Run ``catkin_make [TARGETS] -j2 -DPYTHON_EXECUTABLE=...`` in ``workspace``
    (absolute, holding ``src/``), with ``env`` added to ``os.environ``; its output,
    also written to ``workspace/catkin_make.log``.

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
        code, output = runner(command, workspace,
                              {**os.environ, **(env or {}), "PWD": str(workspace)}, timeout)
    except FileNotFoundError as e:
        raise CatkinBuildError(f"catkin_make not found: {e}") from None
    except subprocess.TimeoutExpired as e:
        out = e.output.decode("utf-8", "replace") if isinstance(e.output, bytes) else e.output
        raise CatkinBuildError(f"{name} timed out after {timeout:.0f} s in {workspace}\n"
                               + tail(out or "")) from None
    (workspace / "catkin_make.log").write_text(output)
    if code != 0:
        raise CatkinBuildError(f"{name} failed (exit {code}) in {workspace}\n" + tail(output))
    return output
