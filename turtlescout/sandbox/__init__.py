"""An OS-level sandbox for user code: bubblewrap, a seccomp filter and resource limits.

A user's controller (``module:Class``), mapper or ROS node is started by :func:`spawn`
and ended by :func:`stop`. Inside the sandbox it sees its own processes only (a pid
namespace, a fresh ``/proc``), a read-only view of what it needs (:mod:`.bwrap`), no
network but its own loopback (unless asked), no capabilities, and a seccomp filter
(:mod:`.seccomp`); its memory, CPU time and processes are limited (:mod:`.limits`).
When the contest ends it, or dies, every process it started is gone.

``mode`` is one of :data:`SANDBOX_MODES`: ``auto`` sandboxes when bubblewrap works here
and otherwise runs the code plainly, with a one-line warning (once per process);
``require`` makes that an :class:`~turtlescout.errors.InputError`; ``off`` runs a plain
child process, as before there was a sandbox.
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import shlex
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any, TypeGuard

from turtlescout.errors import InputError
from turtlescout.sandbox import bwrap, seccomp
from turtlescout.sandbox.limits import SIGXCPU_EXIT, Cgroups, Limits, rlimits

__all__ = ["SANDBOX_MODES", "Limits", "check_sandbox", "interrupt", "is_contained",
           "limit_hit", "spawn", "stop"]

SANDBOX_MODES = ("auto", "require", "off")
NOBODY = 65534  # the uid and gid of sandboxed code when the contest runs as root
LAUNCHER = Path(__file__).resolve().parent / "launch.py"
INFO_WAIT_S = 5.0  # wall seconds to wait for bubblewrap to say which pid is the sandbox's
STOP_WAIT_S = 5.0
_warned: set[str] = set()


def _warn_once(text: str) -> None:
    if text not in _warned:
        _warned.add(text)
        print(f"turtlescout: warning: {text}; --sandbox require makes this an error",
              file=sys.stderr)


def check_sandbox(mode: str) -> bool:
    """Whether user code will run in the sandbox under ``mode``.

    Under ``auto`` a missing or broken bubblewrap gives one warning line on stderr
    (``user code is not contained (bubblewrap not found)``) and False; a missing
    pyseccomp, a warning and a sandbox without its seccomp filter.

    Raises
    ------
    InputError
        An unknown mode, or ``require`` where the sandbox cannot be made.
    """
    if not isinstance(mode, str) or mode not in SANDBOX_MODES:
        raise InputError(f"sandbox: unknown mode {mode!r} (known: {', '.join(SANDBOX_MODES)})")
    if mode == "off":
        return False
    reason = bwrap.unusable_reason()
    filter_reason = None
    if reason is None:
        try:
            seccomp.program()
        except seccomp.SeccompUnavailable as exc:
            filter_reason = str(exc)
    if mode == "require" and (reason or filter_reason):
        why = reason or f"no seccomp filter: {filter_reason}"
        raise InputError(f"--sandbox require: user code cannot be contained ({why})")
    if reason:
        _warn_once(f"user code is not contained ({reason})")
        return False
    if filter_reason:
        _warn_once(f"user code runs without a seccomp filter ({filter_reason})")
    return True


class SandboxedProcess(subprocess.Popen):
    """A :class:`subprocess.Popen` of ``bwrap`` (or of ``sh`` joining cgroups, then
    ``exec bwrap``): its pid is bubblewrap's, outside the sandbox."""

    limits: Limits
    cgroups: Cgroups | None
    _info_fd: int | None
    _ns_init: int | None
    _hit: str | None


def spawn(argv: list[str], *, mode: str = "auto", pass_fds: Sequence[int] = (),
          env: dict[str, str] | None = None, read_only: Sequence[Path] = (),
          network: bool = False, limits: Limits | None = None,
          hidden: Sequence[Path] = (), host_fs: bool = False,
          cwd: Path | None = None, stdout: int | IO[Any] | None = None,
          stderr: int | IO[Any] | None = None,
          writable: Sequence[Path] = ()) -> subprocess.Popen[Any]:
    """Start ``argv`` in the sandbox (or plainly, under ``off`` or ``auto``'s fallback).

    Parameters
    ----------
    argv : list of str
        The command.
    mode : str
        ``auto``, ``require`` or ``off`` (see :func:`check_sandbox`).
    pass_fds : sequence of int
        File descriptors the command gets, at the same numbers (a socket to it).
    env : dict, optional
        Its environment (default: ``PATH`` and the locale only). In the sandbox,
        ``HOME`` is a private folder and ``TMPDIR`` the private ``/tmp``.
    read_only : sequence of Path
        More files or folders it may read, at the same paths (a user's module).
    network : bool
        Share the host's network (a ROS node); else only a loopback of its own.
    limits : Limits, optional
        Memory, CPU time and processes (default :class:`Limits`).
    hidden : sequence of Path
        Files and folders that must not be seen, even inside ``read_only`` or a
        ``host_fs`` view (the world file, the run folder).
    host_fs : bool
        See the whole host filesystem read-only (a ROS node and its workspaces),
        rather than only the system, the Python environment and ``read_only``.
    cwd : Path, optional
        Its working folder, which it must see (default: its private HOME).
    stdout, stderr
        As :class:`subprocess.Popen`'s (default: this process's).
    writable : sequence of Path
        Folders it may write, at the same paths (a build's workspace; as root the
        sandbox's uid 65534 must own them). A hidden folder hides them too.

    Returns
    -------
    subprocess.Popen
        End it with :func:`stop`.

    Raises
    ------
    InputError
        A bad mode, ``require`` without a usable sandbox, or a ``read_only`` path that
        does not exist.
    """
    argv = list(argv)
    if not check_sandbox(mode):
        return subprocess.Popen(argv, pass_fds=tuple(pass_fds), env=env,
                                stdin=subprocess.DEVNULL, cwd=cwd, stdout=stdout,
                                stderr=stderr)
    for path in read_only:
        if not Path(path).exists():
            raise InputError(f"{path}: not found (to be shown to sandboxed code)")
    limits = Limits() if limits is None else limits
    made = Cgroups(limits)
    cgroups = None if made.memory is None and made.pids is None else made
    spec = {"rlimits": rlimits(limits, cgroups), "home": bwrap.HOME,
            "cwd": str(Path(cwd).absolute()) if cwd is not None else bwrap.HOME,
            "uid": NOBODY if bwrap.as_root() else None, "gid": NOBODY}
    child_env = _default_env() if env is None else dict(env)
    child_env.update(HOME=bwrap.HOME, TMPDIR="/tmp")
    info_r, info_w = os.pipe()
    fds = ["--info-fd", str(info_w)]
    seccomp_r = None
    with contextlib.suppress(seccomp.SeccompUnavailable):  # warned in check_sandbox
        seccomp_r = _pipe_with(seccomp.program())
        fds += ["--seccomp", str(seccomp_r)]
    launch = [sys.executable, "-I", "-S", str(LAUNCHER), json.dumps(spec), "--", *argv]
    cmd = bwrap.command(launch, host_fs=host_fs, network=network, read_only=read_only,
                        hidden=hidden, tmp_bytes=limits.memory_bytes, fds=fds,
                        writable=writable)
    if cgroups is not None:  # join them before bubblewrap starts anything
        joins = " && ".join(f"echo $$ > {shlex.quote(str(f))}" for f in cgroups.join_files())
        cmd = ["/bin/sh", "-c", f'{joins} && exec "$@"', "sh", *cmd]
    try:
        proc = SandboxedProcess(cmd, pass_fds=(*pass_fds, info_w,
                                               *([] if seccomp_r is None else [seccomp_r])),
                                env=child_env, stdin=subprocess.DEVNULL, stdout=stdout,
                                stderr=stderr)
    except BaseException:
        os.close(info_r)
        if cgroups is not None:
            cgroups.remove()
        raise
    finally:
        os.close(info_w)
        if seccomp_r is not None:
            os.close(seccomp_r)
    proc.limits, proc.cgroups = limits, cgroups
    proc._info_fd, proc._ns_init, proc._hit = info_r, None, None
    return proc


def _default_env() -> dict[str, str]:
    path = os.pathsep.join(dict.fromkeys([os.path.dirname(sys.executable), "/usr/local/bin",
                                          "/usr/bin", "/bin"]))
    env = {"PATH": path}
    for name in ("LANG", "LC_ALL", "LC_CTYPE", "TZ"):
        if name in os.environ:
            env[name] = os.environ[name]
    return env


def _pipe_with(data: bytes) -> int:
    """A pipe's read end, holding ``data`` and then end-of-file."""
    r, w = os.pipe()
    try:
        os.write(w, data)  # a few kB: the pipe holds it all
    finally:
        os.close(w)
    return r


def is_contained(proc: subprocess.Popen[Any]) -> TypeGuard[SandboxedProcess]:
    """Whether ``proc`` runs in the sandbox (not plainly)."""
    return isinstance(proc, SandboxedProcess)


def _ns_init(proc: SandboxedProcess, wait_s: float) -> int | None:
    """The sandbox's first process (pid 1 inside), as this process sees it."""
    if proc._ns_init is None and proc._info_fd is not None:
        data = b""
        deadline = time.monotonic() + wait_s
        while True:
            left = max(0.0, deadline - time.monotonic())
            if not select.select([proc._info_fd], [], [], left)[0]:
                break
            chunk = os.read(proc._info_fd, 4096)
            if not chunk:
                break
            data += chunk
            with contextlib.suppress(ValueError):
                proc._ns_init = int(json.loads(data)["child-pid"])
                break
        os.close(proc._info_fd)
        proc._info_fd = None
    return proc._ns_init


def _parent_of(pid: int) -> int | None:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return int(stat.rsplit(")", 1)[1].split()[1])


def interrupt(proc: subprocess.Popen[Any], sig: int = signal.SIGINT) -> bool:
    """Send ``sig`` to the command's process group (as Ctrl-C in its terminal would);
    whether it went. A plain process gets it alone."""
    if proc.poll() is not None:
        return False
    try:
        if not is_contained(proc):
            proc.send_signal(sig)
            return True
        init = _ns_init(proc, INFO_WAIT_S)
        if init is None or _parent_of(init) != proc.pid:
            return False
        os.killpg(init, sig)  # the sandbox's session: pid 1 inside ignores it
    except ProcessLookupError:
        return False
    return True


def stop(proc: subprocess.Popen[Any]) -> int | None:
    """End ``proc`` and, in the sandbox, every process it started; its exit code (None
    if it could not be reaped).

    Killing the sandbox's pid 1 kills its whole pid namespace; the cgroups (when
    there are) are then emptied and removed, after noting whether a limit was hit.
    """
    if not is_contained(proc):
        if proc.poll() is None:
            proc.kill()
        try:
            return proc.wait(STOP_WAIT_S)
        except subprocess.TimeoutExpired:
            return None
    init = _ns_init(proc, INFO_WAIT_S if proc.poll() is None else 0.0)
    if proc.poll() is None and init is not None and _parent_of(init) == proc.pid:
        with contextlib.suppress(ProcessLookupError):
            os.kill(init, signal.SIGKILL)
    code = None
    try:
        code = proc.wait(STOP_WAIT_S)
    except subprocess.TimeoutExpired:
        proc.kill()  # bubblewrap itself: --die-with-parent takes the sandbox along
        with contextlib.suppress(subprocess.TimeoutExpired):
            code = proc.wait(STOP_WAIT_S)
    if proc.cgroups is not None:
        proc.cgroups.kill_all()
        proc._hit = proc.cgroups.hit()
        proc.cgroups.remove()
        proc.cgroups = None
    return code


def limit_hit(proc: subprocess.Popen[Any]) -> str | None:
    """The limit the sandboxed code ran into, as text (``memory limit (2 GiB)``,
    ``process limit (66)``, ``CPU time limit (1800 s)``), or None."""
    if not is_contained(proc):
        return None
    if proc._hit is None and proc.cgroups is not None:
        proc._hit = proc.cgroups.hit()
    if proc._hit is None and proc.returncode == SIGXCPU_EXIT:
        proc._hit = proc.limits.cpu_text()
    return proc._hit
