"""The MuJoCo simulation of a TurtleBot 2 in an arena, publishing ROS-shaped messages."""

from turtlescout.sim.simulator import SimConfig, Simulator, TruthState

__all__ = ["SimConfig", "Simulator", "TruthState"]
