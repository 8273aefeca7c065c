"""Arenas: world files, the random generator and ground-truth geometry.

Only the simulator, the referee and the scoring may use this package; the
robot stack never does.
"""

from turtlescout.world.model import Obstacle, Pose2D, World

__all__ = ["Obstacle", "Pose2D", "World"]
