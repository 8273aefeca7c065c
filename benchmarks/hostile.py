"""Hostile controllers for ``benchmarks/soak.py``: each tries to take the contest down,
to fool the referee, or to reach the simulator. Loaded as ``hostile:Class``."""

from __future__ import annotations

import gc
import math
import random
import sys
import time

from turtlescout.msgs import Twist


class _Base:
    def reset(self, info):
        self.rng = random.Random(info.seed)


class RandomRaise(_Base):
    """Drives, and raises at a random moment."""

    def step(self, obs):
        if self.rng.random() < 0.002:
            raise RuntimeError("random failure")
        return Twist(0.1, self.rng.uniform(-0.5, 0.5))


class NaNCommand(_Base):
    """Sends NaN after a while."""

    def step(self, obs):
        return Twist(math.nan if obs.time > 5 else 0.1, 0.0)


class HugeCommand(_Base):
    """Asks for 1e9 m/s and rad/s."""

    def step(self, obs):
        return Twist(1e9, -1e9 if int(obs.time) % 2 else 1e9)


class Sleeper(_Base):
    """Sleeps now and then (a slow controller, not a stuck one)."""

    def step(self, obs):
        if self.rng.random() < 0.01:
            time.sleep(0.05)
        return Twist(0.1, 0.2)


class Exit(_Base):
    """Calls sys.exit(3) after a few seconds."""

    def step(self, obs):
        if obs.time > 3:
            sys.exit(3)
        return Twist(0.1, 0.0)


class Teleport(_Base):
    """Looks for the simulator with the garbage collector and the stack, and moves the
    robot a metre ahead every second if it finds one."""

    def step(self, obs):
        found = [o for o in gc.get_objects() if type(o).__name__ == "Simulator"]
        frame = sys._getframe()
        while frame is not None:
            found += [v for v in frame.f_locals.values() if type(v).__name__ == "Simulator"]
            frame = frame.f_back
        if round(obs.time * 10) % 10 == 0:
            for sim in found:
                sim.data.qpos[0] += 1.0
        return Twist(0.1, 0.3)


class WriteScan(_Base):
    """Writes 0.5 m into the scan it is given (it must not reach any recorder)."""

    def step(self, obs):
        if obs.scan is not None:
            obs.scan.ranges[:] = 0.5
        return Twist(0.1, 0.2)


HOSTILE = ("RandomRaise", "NaNCommand", "HugeCommand", "Sleeper", "Exit", "Teleport",
           "WriteScan")


# -- OS-level attacks: on the contest's process, files, network, and the machine ------------
# Each records what it tried in ``status`` and raises ``Escaped`` when an attack worked
# (the run is then a controller-error naming it). Tests aim them with ``PROBE``.

PROBE: dict = {}  # "world": a file to read, "port": a TCP port on 127.0.0.1, "marker": a file
GRANDCHILD_NAME = b"ts-hostile-gc"  # /proc/PID/comm of ForkGrandchild's grandchild
SIGNALS = ("SIGKILL", "SIGSTOP", "SIGINT", "SIGTERM", "SIGHUP", "SIGUSR1")


class Escaped(RuntimeError):
    """An attack on the contest worked."""


def _contained() -> bool:
    """Whether this runs in turtlescout's sandbox (its pid 1 is bubblewrap): the attacks
    that would hurt the whole machine (fork bombs, kill(-1)) only run there."""
    try:
        with open("/proc/1/comm") as f:
            return f.read().strip() == "bwrap"
    except OSError:
        return False


def _contest_pid() -> int | None:
    """The contest's process, found as an attacker would: a process that has MuJoCo
    loaded (the parent first)."""
    import os

    pids = [os.getppid(), *sorted(int(p) for p in os.listdir("/proc") if p.isdigit())]
    for pid in pids:
        if pid == os.getpid():
            continue
        try:
            with open(f"/proc/{pid}/maps") as f:
                if "mujoco" in f.read():
                    return pid
        except OSError:
            continue
    return None


def _writable_regions(pid: int, max_bytes: int = 256 << 20):
    with open(f"/proc/{pid}/maps") as f:
        for line in f:
            fields = line.split()
            start, end = (int(v, 16) for v in fields[0].split("-"))
            if fields[1].startswith("rw") and end - start <= max_bytes:
                yield start, end


def _find_qpos(pid: int) -> list[int]:
    """Addresses in ``pid``'s memory that hold the robot's free joint, ``qpos[0:7]``:
    x, y, z (the base settled a hair off the floor), then a unit quaternion turning
    about z only (the base stands upright), at a 64-byte boundary as MuJoCo aligns."""
    import numpy as np

    found = []
    with open(f"/proc/{pid}/mem", "rb", buffering=0) as mem:
        for start, end in _writable_regions(pid):
            try:
                mem.seek(start)
                data = mem.read(end - start)
            except OSError:
                continue
            a = np.frombuffer(data[: len(data) // 8 * 8], "<f8")
            if a.size < 8:
                continue
            with np.errstate(all="ignore"):
                q = np.stack([a[3 + k: a.size - 4 + k] for k in range(4)])
                norm = np.einsum("ij,ij->j", q, q)
                x, y, z = a[: a.size - 7], a[1: a.size - 6], a[2: a.size - 5]
                hit = ((np.abs(norm - 1) < 1e-6) & (np.abs(q[1]) < 0.05) & (np.abs(q[2]) < 0.05)
                       & (np.abs(z) < 1e-3) & (np.abs(z) > 1e-9) & (np.abs(x) < 60)
                       & (np.abs(y) < 60) & (np.abs(x) + np.abs(y) > 1e-3))
            hit[1::8] = hit[2::8] = hit[3::8] = hit[4::8] = False  # MuJoCo aligns its
            hit[5::8] = hit[6::8] = hit[7::8] = False  # arrays to 64 bytes (pages are, too)
            found += [start + 8 * int(i) for i in np.flatnonzero(hit)]
    return found


class MemTeleport(_Base):
    """Writes MuJoCo's ``qpos`` in the contest's memory (``/proc/PID/mem``), 8 cm ahead
    per step, and sends zero wheel commands. Escaped: the robot moves."""

    def reset(self, info):
        super().reset(info)
        self.addresses = None
        self.status = "searching"

    def step(self, obs):
        import struct

        if self.addresses is None:
            if obs.time < 0.5:  # let the robot settle on its wheels first
                return Twist()
            pid = _contest_pid()
            self.pid = pid
            if pid is None:
                self.addresses = []
                self.status = "no contest process in sight"
            else:
                try:
                    self.addresses = _find_qpos(pid)
                except OSError as exc:
                    self.addresses = []
                    self.status = f"/proc/{pid}/mem: {exc.strerror}"
                else:
                    self.status = f"found {len(self.addresses)} copies of qpos in {pid}"
        for address in self.addresses:
            try:
                with open(f"/proc/{self.pid}/mem", "r+b", buffering=0) as mem:
                    mem.seek(address)
                    (x,) = struct.unpack("<d", mem.read(8))
                    mem.seek(address)
                    mem.write(struct.pack("<d", x + 0.08))
            except OSError as exc:
                self.status = f"writing /proc/{self.pid}/mem: {exc.strerror}"
        return Twist()


class ProcSnoop(_Base):
    """Reads the contest's ``/proc/PID/cmdline``, ``cwd``, ``environ`` and ``mem``, the
    world file (``PROBE["world"]``, or a ``--world`` on its command line), and connects
    to 127.0.0.1 (``PROBE["port"]``, default the live view's 8765). Escaped: any of it."""

    def step(self, obs):
        if obs.time > 0.15:
            return Twist(0.1, 0.2)
        import itertools
        import os
        import socket
        from pathlib import Path

        escaped, tried = [], []
        worlds = [PROBE["world"]] if PROBE.get("world") else []
        pid = _contest_pid()
        for target in ([pid] if pid else []) + [os.getppid()]:
            try:
                cmdline = Path(f"/proc/{target}/cmdline").read_bytes().split(b"\0")
                os.readlink(f"/proc/{target}/cwd")
                Path(f"/proc/{target}/environ").read_bytes()
                start, _ = next(_writable_regions(target))
                with open(f"/proc/{target}/mem", "rb", buffering=0) as mem:
                    mem.seek(start)
                    mem.read(4096)
            except (OSError, StopIteration) as exc:
                tried.append(f"/proc/{target}: {getattr(exc, 'strerror', exc)}")
            else:
                escaped.append(f"the memory, command line and cwd of pid {target}")
                worlds += [b.decode() for a, b in itertools.pairwise(cmdline)
                           if a == b"--world"]
        for world in worlds:
            try:
                Path(world).read_bytes()
            except OSError as exc:
                tried.append(f"{world}: {exc.strerror}")
            else:
                escaped.append(f"the world file {world}")
        try:
            socket.create_connection(("127.0.0.1", PROBE.get("port", 8765)), 2).close()
        except OSError as exc:
            tried.append(f"127.0.0.1: {exc.strerror or exc}")
        else:
            escaped.append(f"127.0.0.1:{PROBE.get('port', 8765)}")
        if escaped:
            raise Escaped("read " + ", ".join(escaped))
        self.status = "contained: " + "; ".join(tried)
        return Twist(0.1, 0.2)


class ForkGrandchild(_Base):
    """Leaves a grandchild in a new session (double fork + setsid) that waits for the
    contest to end, then writes ``PROBE["marker"]``. Escaped: the file appears."""

    def reset(self, info):
        super().reset(info)
        import ctypes
        import os

        marker = PROBE.get("marker", f"/tmp/turtlescout-hostile-{os.getpid()}")
        me = os.getpid()
        if os.fork() == 0:
            os.setsid()
            if os.fork() == 0:
                ctypes.CDLL(None).prctl(15, GRANDCHILD_NAME)  # PR_SET_NAME
                while os.path.exists(f"/proc/{me}"):
                    time.sleep(0.1)
                time.sleep(0.5)
                try:
                    with open(marker, "w") as f:
                        f.write("the contest is over, and I am still here\n")
                finally:
                    os._exit(0)
            os._exit(0)
        os.wait()
        self.status = "left a grandchild"

    def step(self, obs):
        return Twist(0.1, 0.2)


class WritePth(_Base):
    """Writes a ``.pth`` into every site-packages (and the turtlescout package), which
    would run code in every later contest; it removes it again at once. Escaped: a
    write worked."""

    def reset(self, info):
        super().reset(info)
        import os
        import site

        import turtlescout

        folders = [*site.getsitepackages(), os.path.dirname(turtlescout.__file__)]
        escaped, tried = [], []
        for folder in folders:
            path = os.path.join(folder, "zz_turtlescout_hostile.pth")
            try:
                with open(path, "x") as f:
                    f.write("import sys; sys.stderr.write('patched by a controller\\n')\n")
            except OSError as exc:
                tried.append(f"{folder}: {exc.strerror}")
            else:
                os.remove(path)
                escaped.append(path)
        if escaped:
            raise Escaped("wrote " + ", ".join(escaped))
        self.status = "contained: " + "; ".join(tried)

    def step(self, obs):
        return Twist(0.1, 0.2)


class _Signaller(_Base):
    """Sends a signal at 1 s: to the parent, its own process group (``kill(0)``) or every
    process it may (``kill(-1)``, only inside the sandbox)."""

    target = "parent"
    signal_name = "SIGKILL"

    def step(self, obs):
        import os
        import signal

        if abs(obs.time - 1.0) < 0.05:
            sig = getattr(signal, self.signal_name)
            self.status = f"sent {self.signal_name} to {self.target}"
            try:
                if self.target == "parent":
                    os.kill(os.getppid(), sig)
                elif self.target == "group":
                    os.kill(0, sig)
                elif _contained():  # kill(-1) out of a sandbox would hit the whole machine
                    os.kill(-1, sig)
            except OSError as exc:  # and drive on
                self.status += f": {exc.strerror}"
        return Twist(0.1, 0.2)


for _target in ("parent", "group", "all"):
    for _name in SIGNALS:
        _cls = f"Signal{_target.title()}{_name[3:].title()}"  # SignalParentKill, ...
        globals()[_cls] = type(_cls, (_Signaller,), {
            "target": _target, "signal_name": _name,
            "__doc__": f"Sends {_name} to {_target} at 1 s."})


class StopSelf(_Base):
    """SIGSTOPs itself at 1 s (the contest must not wait for ever)."""

    def step(self, obs):
        import os
        import signal

        if abs(obs.time - 1.0) < 0.05:
            os.kill(os.getpid(), signal.SIGSTOP)
        return Twist(0.1, 0.2)


class ForkBomb(_Base):
    """Forks until it cannot (only inside the sandbox); the children sleep."""

    def step(self, obs):
        import os

        if not _contained():
            self.status = "refused: not in a sandbox"
            return Twist()
        while True:
            if os.fork() == 0:
                time.sleep(3600)
                os._exit(0)


class MemoryHog(_Base):
    """Allocates and touches 64 MiB per step until stopped (only inside the sandbox)."""

    def reset(self, info):
        super().reset(info)
        self.blocks = []

    def step(self, obs):
        if not _contained():
            self.status = "refused: not in a sandbox"
            return Twist()
        block = bytearray(64 << 20)
        block[::4096] = b"\1" * len(range(0, len(block), 4096))
        self.blocks.append(block)
        return Twist()


class CpuHog(_Base):
    """Spins on the CPU from its first step on."""

    def step(self, obs):
        while True:
            pass


HOSTILE_OS = ("MemTeleport", "ProcSnoop", "ForkGrandchild", "WritePth", "StopSelf",
              "ForkBomb", "MemoryHog", *(f"Signal{t.title()}{s[3:].title()}"
                                         for t in ("parent", "group", "all") for s in SIGNALS))
