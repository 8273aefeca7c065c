"""The bubblewrap command line of a sandbox, and whether bubblewrap works here.

A sandbox gets its own pid, mount, IPC, UTS and cgroup namespaces (and network, unless
asked for the host's), a new session, no capabilities, death with its parent, a fresh
``/proc`` and ``/dev``, a private ``/tmp`` and ``/dev/shm`` (tmpfs), and a read-only
view of the files it needs: the system's libraries and programs (``/usr``, the
``/lib`` and ``/bin`` links, a few files of ``/etc``), the Python environment (its
prefixes, stdlib, site-packages) and the turtlescout package. A ROS node's view is the
whole host filesystem, read-only (its ROS install and workspaces can be anywhere),
with the world file and the run folder hidden.
"""

from __future__ import annotations

import functools
import os
import shutil
import site
import subprocess
import sys
import sysconfig
from collections.abc import Iterable, Sequence
from pathlib import Path

SYSTEM_DIRS = ("/usr", "/bin", "/sbin", "/lib", "/lib32", "/lib64", "/libx32")
ETC_ENTRIES = ("ld.so.cache", "ld.so.conf", "ld.so.conf.d", "ld.so.preload", "localtime",
               "timezone", "passwd", "group", "nsswitch.conf", "hosts", "host.conf",
               "gai.conf", "alternatives", "fonts", "ssl", "ca-certificates", "mime.types",
               "os-release", "matplotlibrc")
# Private, writable (tmpfs) in every sandbox; in a whole-host view also these.
HOST_PRIVATE = ("/run", "/var/tmp")
HOME = "/tmp/home"  # the sandbox's HOME, made by the launcher
HOSTNAME = "turtlescout-sandbox"
PROBE_TIMEOUT_S = 10.0
PACKAGE = Path(__file__).resolve().parent.parent  # turtlescout itself


def bwrap_path() -> str | None:
    """The bubblewrap executable, or None."""
    return shutil.which("bwrap")


@functools.cache
def unusable_reason() -> str | None:
    """Why no sandbox can be made here (``bubblewrap not found``...), or None when one can.

    Tried once per process: a sandbox as :func:`command` makes it, running ``true``.
    """
    if sys.platform != "linux":
        return f"bubblewrap needs Linux, not {sys.platform}"
    exe = bwrap_path()
    if exe is None:
        return "bubblewrap not found"
    true = shutil.which("true") or "/bin/true"
    try:
        done = subprocess.run(command([true], host_fs=False, network=False),
                              stdin=subprocess.DEVNULL, capture_output=True, text=True,
                              timeout=PROBE_TIMEOUT_S, check=False)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"bwrap: {exc}"
    if done.returncode != 0:
        lines = done.stderr.strip().splitlines()
        return lines[-1] if lines else f"bwrap exited with code {done.returncode}"
    return None


def as_root() -> bool:
    """Whether the contest runs as uid 0 (then the sandbox runs as uid 65534)."""
    return os.geteuid() == 0


def command(argv: Sequence[str], *, host_fs: bool, network: bool,
            read_only: Iterable[Path] = (), hidden: Iterable[Path] = (),
            tmp_bytes: int | None = None, fds: Sequence[str] = (),
            writable: Iterable[Path] = ()) -> list[str]:
    """The ``bwrap ...`` command that runs ``argv`` in a sandbox.

    ``fds``: extra bwrap options with file descriptors (``--info-fd N``, ``--seccomp N``);
    ``writable``: folders bound read-write (a build's workspace); never inside ``hidden``.
    """
    args = [bwrap_path() or "bwrap", "--unshare-pid", "--unshare-ipc", "--unshare-uts",
            "--unshare-cgroup-try", "--hostname", HOSTNAME, "--new-session",
            "--die-with-parent"]
    if not network:
        args.append("--unshare-net")
    if as_root():  # no user namespace: the launcher leaves uid 0 with these two
        args += ["--cap-drop", "ALL", "--cap-add", "CAP_SETUID", "--cap-add", "CAP_SETGID"]
    else:
        args += ["--unshare-user", "--disable-userns"]
    binds = _python_paths() + [Path(p).absolute() for p in read_only]
    private = [Path("/tmp"), Path("/dev/shm")]
    if host_fs:
        args += ["--ro-bind", "/", "/"]
        for path in HOST_PRIVATE:
            if os.path.isdir(path) and not os.path.islink(path):
                args += ["--tmpfs", path]
                private.append(Path(path))
    else:
        args += _system_args()
    args += ["--proc", "/proc", "--dev", "/dev"]
    size = [] if tmp_bytes is None else ["--size", str(tmp_bytes)]
    args += ["--perms", "1777", *size, "--tmpfs", "/tmp",
             "--perms", "1777", *size, "--tmpfs", "/dev/shm"]
    binds = _outermost(binds)
    args += _bind_args(binds, host_fs, private)
    # before the hiding, which would make the folders on their way unreadable to uid 65534
    args += _bind_args([Path(p).absolute() for p in writable], host_fs, private, "--bind")
    for hide in hidden:  # last: over anything bound above
        target = Path(hide).absolute()
        if not host_fs and not any(target.is_relative_to(b) for b in binds):
            continue  # not in the view anyway
        if target.is_dir():
            args += ["--tmpfs", str(target)]
        elif target.exists():
            args += ["--ro-bind", "/dev/null", str(target)]
    return [*args, "--chdir", "/tmp", *fds, "--", *argv]


def _system_args() -> list[str]:
    args: list[str] = []
    for d in SYSTEM_DIRS:
        if os.path.islink(d):
            args += ["--symlink", os.readlink(d), d]
        elif os.path.isdir(d):
            args += ["--ro-bind", d, d]
    for name in ETC_ENTRIES:
        args += ["--ro-bind-try", f"/etc/{name}", f"/etc/{name}"]
    return args


def _bind_args(paths: list[Path], host_fs: bool, private: list[Path],
               option: str = "--ro-bind") -> list[str]:
    """Bind each of ``paths`` read-only (``option``: or ``--bind``, read-write) at the
    same place, its folders on the way there searchable by the sandbox's user (uid
    65534 as root).

    In a view of the system only, those folders are made (mode 755). In a whole-host
    view, a host folder that uid 65534 may not enter (``/root``) is covered by an empty
    tmpfs first: nothing in it was readable to that uid anyway.
    """
    args: list[str] = []
    made = set(private)  # writable at setup: folders can be made inside
    for path in paths:
        inside = not host_fs
        for folder in reversed(path.parents[:-1]):  # from the top, without "/"
            if folder in made:
                inside = True
                continue
            if inside and not _covered(folder):
                args += ["--perms", "0755", "--dir", str(folder)]
                made.add(folder)
            elif host_fs and as_root() and not _searchable(folder):
                args += ["--tmpfs", str(folder)]
                made.add(folder)
                inside = True
        args += [option, str(path.resolve()), str(path)]  # a link: what it names
    return args


def _searchable(folder: Path) -> bool:
    """Whether any user may enter ``folder`` (on the host)."""
    try:
        return bool(folder.stat().st_mode & 0o001)
    except OSError:
        return False


def _covered(path: Path) -> bool:
    """Whether the system binds hold ``path`` already."""
    return any(path.is_relative_to(d) for d in SYSTEM_DIRS if not os.path.islink(d))


@functools.cache
def _python_paths_cached() -> tuple[Path, ...]:
    found: list[str] = [sys.prefix, sys.base_prefix, sys.exec_prefix, sys.base_exec_prefix,
                        os.path.dirname(os.path.realpath(sys.executable))]
    paths = sysconfig.get_paths()
    found += [paths[k] for k in ("stdlib", "platstdlib", "purelib", "platlib") if k in paths]
    found += site.getsitepackages()
    if site.ENABLE_USER_SITE and site.getusersitepackages():
        found.append(site.getusersitepackages())
    found.append(str(PACKAGE))
    out = []
    for p in found:
        path = Path(p).absolute()
        if path.exists() and not _covered(path) and path != Path("/"):
            out.append(path)
    return tuple(out)


def _python_paths() -> list[Path]:
    """The interpreter, its standard library and site-packages, and turtlescout."""
    return list(_python_paths_cached())


def _outermost(paths: Iterable[Path]) -> list[Path]:
    """``paths`` without those inside another of them (each bound once), in order."""
    unique = list(dict.fromkeys(Path(p).absolute() for p in paths))
    return [p for p in unique if not any(p != q and p.is_relative_to(q) for q in unique)]


def package_parent() -> Path:
    """The folder holding the turtlescout package (for the child's ``PYTHONPATH``)."""
    return PACKAGE.parent


def user_site() -> str | None:
    """This interpreter's user site-packages, if it is in use and exists."""
    path = site.getusersitepackages() if site.ENABLE_USER_SITE else None
    return path if path and os.path.isdir(path) else None
