"""Controllers that misbehave on purpose, loaded by tests as ``sample_controllers:Class``."""

import math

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
