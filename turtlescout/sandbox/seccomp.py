"""The sandbox's seccomp filter, as the BPF program bubblewrap loads (``--seccomp FD``).

Everything is allowed but what a controller or a ROS node has no use for and what an
escape would need: the calls in :data:`DENIED` fail with EPERM; so does ``clone`` with
a new-namespace flag, and ``ioctl`` TIOCSTI/TIOCLINUX (typing into a terminal);
``clone3`` fails with ENOSYS, so that the C library falls back to ``clone``, whose
flags the filter can see. A call of another ABI than the native one (i386's
``int 0x80``, x32) kills the process (SIGSYS). Built with libseccomp (``pyseccomp``).
"""

from __future__ import annotations

import contextlib
import errno
import functools
import os
from typing import Any

DENIED = (
    # another process's memory
    "ptrace", "process_vm_readv", "process_vm_writev", "pidfd_getfd", "kcmp",
    # the filesystem tree and namespaces
    "mount", "umount2", "pivot_root", "chroot", "move_mount", "open_tree", "fsopen",
    "fsconfig", "fsmount", "fspick", "mount_setattr", "unshare", "setns",
    "open_by_handle_at", "name_to_handle_at",
    # the kernel itself
    "kexec_load", "kexec_file_load", "init_module", "finit_module", "delete_module",
    "bpf", "perf_event_open", "userfaultfd", "io_uring_setup", "io_uring_enter",
    "io_uring_register", "keyctl", "add_key", "request_key", "reboot", "swapon",
    "swapoff", "acct", "quotactl", "quotactl_fd", "syslog", "iopl", "ioperm",
    "settimeofday", "clock_settime", "clock_adjtime", "adjtimex", "vhangup",
    "fanotify_init", "lookup_dcookie", "uselib",
)
# clone's flags (its first argument on x86_64 and arm64) that make a namespace
NEW_NAMESPACE_FLAGS = {
    "CLONE_NEWNS": 0x00020000, "CLONE_NEWCGROUP": 0x02000000, "CLONE_NEWUTS": 0x04000000,
    "CLONE_NEWIPC": 0x08000000, "CLONE_NEWUSER": 0x10000000, "CLONE_NEWPID": 0x20000000,
    "CLONE_NEWNET": 0x40000000, "CLONE_NEWTIME": 0x00000080,
}
TERMINAL_IOCTLS = {"TIOCSTI": 0x5412, "TIOCLINUX": 0x541C}


class SeccompUnavailable(RuntimeError):
    """No filter can be built here (pyseccomp or libseccomp missing)."""


def _filter() -> Any:  # a pyseccomp.SyscallFilter (pyseccomp has no type hints)
    try:
        import pyseccomp as sc
    except (ImportError, OSError) as exc:  # OSError: libseccomp.so.2 itself is missing
        raise SeccompUnavailable(f"pyseccomp: {exc}") from None
    f = sc.SyscallFilter(sc.ALLOW)
    try:
        f.set_attr(sc.Attr.ACT_BADARCH, sc.KILL_PROCESS)
    except OSError:  # a kernel before 4.14 (or valgrind): kill the calling thread
        f.set_attr(sc.Attr.ACT_BADARCH, sc.KILL)
    with contextlib.suppress(OSError, ValueError, RuntimeError):  # libseccomp < 2.5
        f.set_attr(sc.Attr.CTL_OPTIMIZE, 2)  # a binary tree: fewer checks per call
    deny = sc.ERRNO(errno.EPERM)
    for name in DENIED:
        try:
            f.add_rule(deny, name)
        except (OSError, ValueError, RuntimeError):  # unknown on this architecture
            continue
    for flag in NEW_NAMESPACE_FLAGS.values():
        f.add_rule(deny, "clone", sc.Arg(0, sc.MASKED_EQ, flag, flag))
    for request in TERMINAL_IOCTLS.values():
        f.add_rule(deny, "ioctl", sc.Arg(1, sc.MASKED_EQ, 0xFFFFFFFF, request))
    f.add_rule(sc.ERRNO(errno.ENOSYS), "clone3")
    return f


@functools.cache
def program() -> bytes:
    """The filter as a BPF program (``struct sock_filter`` array), built once.

    Raises
    ------
    SeccompUnavailable
        pyseccomp or libseccomp is missing, or libseccomp cannot build the filter here.
    """
    return _export("export_bpf")


def text() -> str:
    """The filter in libseccomp's readable form (PFC), for a look at what it does."""
    return _export("export_pfc").decode()


def _export(method: str) -> bytes:
    try:
        f = _filter()
        fd = os.memfd_create("turtlescout-seccomp")
        try:
            getattr(f, method)(_Fd(fd))
            os.lseek(fd, 0, os.SEEK_SET)
            chunks = []
            while chunk := os.read(fd, 1 << 16):
                chunks.append(chunk)
        finally:
            os.close(fd)
    except OSError as exc:  # libseccomp refused (EINVAL from a kernel it cannot probe)
        raise SeccompUnavailable(f"libseccomp: {exc}") from None
    return b"".join(chunks)


class _Fd:
    """What pyseccomp's export wants: something with ``fileno()``."""

    def __init__(self, fd: int):
        self._fd = fd

    def fileno(self) -> int:
        return self._fd
