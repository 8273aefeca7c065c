"""What a robot is, as data: a frozen :class:`RobotDescription` per robot.

The run carries its robot's description (``RunConfig.robot``), and every layer takes
the numbers from there: the simulator builds the body and its sensors from it, the
robot stack reads it from :class:`~turtlescout.robot.controllers.base.ControllerInfo`,
the referee and the scorer from the run. A second robot is a second description.
"""

from turtlescout.descriptions.robot import BaseSpec, BumperSpec, RobotDescription, ScanSpec
from turtlescout.descriptions.turtlebot2 import TURTLEBOT2

ROBOTS = {TURTLEBOT2.name: TURTLEBOT2}

__all__ = ["ROBOTS", "TURTLEBOT2", "BaseSpec", "BumperSpec", "RobotDescription", "ScanSpec"]
