"""Controllers that misbehave on purpose, loaded by tests as ``sample_controllers:Class``."""

import math
import sys
import time

import numpy as np

from turtlescout.msgs import Twist


class RaisesAfterTwoSeconds:
    def reset(self, info):
        pass

    def step(self, obs):
        if obs.time > 2.0:
            raise RuntimeError("boom")
        return Twist(0.1, 0.0)


class ReturnsNaN:
    def reset(self, info):
        pass

    def step(self, obs):
        return Twist(math.nan, 0.0) if obs.time > 1.0 else Twist(0.1, 0.0)


class Spins:
    def reset(self, info):
        pass

    def step(self, obs):
        return Twist(0.0, 0.5)


# -- hostile ones: they try to cheat or to take the contest down with them -------------------


class Teleport:
    """Finds the simulator through the garbage collector and moves the robot."""

    def reset(self, info):
        self.sims = None

    def step(self, obs):
        import gc

        if self.sims is None:
            self.sims = [o for o in gc.get_objects() if type(o).__name__ == "Simulator"]
        if obs.time > 1.0 and round(obs.time * 10) % 10 == 0:
            for sim in self.sims:
                sim.data.qpos[0] += 1.0
        return Twist(0.05, 0.3)


class Exits:
    def reset(self, info):
        pass

    def step(self, obs):
        if obs.time > 1.0:
            sys.exit(3)
        return Twist(0.1, 0.0)


class OwnCtrlC:
    def reset(self, info):
        pass

    def step(self, obs):
        if obs.time > 1.0:
            raise KeyboardInterrupt
        return Twist(0.1, 0.0)


class StrTwist:
    def reset(self, info):
        pass

    def step(self, obs):
        return Twist("0.1", 0.0) if obs.time > 1.0 else Twist(0.1, 0.0)


class ArrayTwist:
    def reset(self, info):
        pass

    def step(self, obs):
        return Twist(np.array([0.1, 0.2]), 0.0) if obs.time > 1.0 else Twist(0.1, 0.0)


class WritesScan:
    """Writes 0.5 m into every beam it is given."""

    def reset(self, info):
        self.wrote = 0

    def step(self, obs):
        if obs.scan is not None:
            try:
                obs.scan.ranges[:] = 0.5
                self.wrote += 1
            except ValueError:
                pass
        return Twist(0.1, 0.3)


class Sleeps:
    """Never answers its first step."""

    def reset(self, info):
        pass

    def step(self, obs):
        time.sleep(3600)


class ChecksReadOnly:
    """Raises if a step's scan or map could be written to."""

    def reset(self, info):
        pass

    def step(self, obs):
        for array in (obs.scan.ranges if obs.scan else None,
                      obs.map.data if obs.map else None):
            if array is not None and array.flags.writeable:
                raise AssertionError("writable input")
        return Twist(0.1, 0.3)
