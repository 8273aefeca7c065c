"""The robot stack: messages in, velocity command out.

This is the piece that would run on a real TurtleBot: it is fed sensor messages,
keeps the map, asks the controller for a command and checks it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from turtlescout.msgs import BumperStates, LaserScan, Observation, Odometry, Twist
from turtlescout.robot.controllers.base import Controller, ControllerInfo
from turtlescout.robot.mapping.base import Mapper
from turtlescout.robot.safety.governor import GovernorConfig, SpeedGovernor


class ControllerError(Exception):
    """The controller raised or returned an invalid command."""


@dataclass
class StepResult:
    command: Twist  # what goes to the base, after the governor
    requested: Twist  # what the controller asked for
    observation: Observation


class RobotStack:
    """Mapper + controller + speed governor, stepped at the control rate.

    ``governor=None`` builds the default governor for ``info.time_limit_s``;
    pass ``governor=False`` to drive without one.
    """

    def __init__(
        self,
        controller: Controller,
        mapper: Mapper,
        info: ControllerInfo,
        governor: SpeedGovernor | bool | None = None,
    ):
        self.controller = controller
        self.mapper = mapper
        self.info = info
        if governor is None or governor is True:
            governor = SpeedGovernor(GovernorConfig(time_limit_s=info.time_limit_s))
        self.governor: SpeedGovernor | None = governor or None
        try:
            controller.reset(info)
        except Exception as exc:
            raise ControllerError(f"reset() raised {type(exc).__name__}: {exc}") from exc

    def step(
        self, time: float, scan: LaserScan | None, bumpers: BumperStates, odom: Odometry
    ) -> StepResult:
        self.mapper.update(scan, odom, bumpers)
        obs = Observation(
            time=time,
            scan=scan,
            bumpers=bumpers,
            odom=odom,
            map=self.mapper.grid(),
            pose=self.mapper.pose(),
        )
        try:
            cmd = self.controller.step(obs)
        except Exception as exc:
            raise ControllerError(f"step() raised {type(exc).__name__}: {exc}") from exc
        if not isinstance(cmd, Twist):
            raise ControllerError(f"step() returned {type(cmd).__name__}, expected Twist")
        if not (math.isfinite(cmd.linear_x) and math.isfinite(cmd.angular_z)):
            raise ControllerError(f"step() returned a non-finite command {cmd}")
        safe = self.governor.filter(cmd, obs) if self.governor else cmd
        return StepResult(safe, cmd, obs)
