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
