"""The robot stack: messages in, velocity command out.

This is the piece that would run on a real TurtleBot: it is fed sensor messages,
keeps the map, asks the controller for a command and checks it. Each step is
:meth:`RobotStack.sense`, :meth:`RobotStack.decide` and :meth:`RobotStack.govern`;
an agent that picks its own commands (the Gymnasium environment) skips ``decide``.
"""

from __future__ import annotations

from dataclasses import dataclass

from turtlescout.msgs import BumperStates, LaserScan, Observation, Odometry, Twist
from turtlescout.robot.controllers.base import (
    BadCommand,
    Controller,
    ControllerInfo,
    checked_command,
)
from turtlescout.robot.controllers.isolated import ControllerFailed
from turtlescout.robot.mapping.base import Mapper
from turtlescout.robot.safety.governor import GovernorConfig, SpeedGovernor


class ControllerError(Exception):
    """The controller raised or returned an invalid command.

    ``traceback`` is the controller's own, when it ran in another process.
    """

    def __init__(self, message: str, traceback: str | None = None):
        super().__init__(message)
        self.traceback = traceback


@dataclass
class StepResult:
    """One :meth:`RobotStack.step`: the governed command and the observation it answers."""

    command: Twist  # what goes to the base, after the governor
    observation: Observation


class RobotStack:
    """Mapper + controller + speed governor, stepped at the control rate.

    ``governor=None`` builds the default governor for ``info.time_limit_s``;
    pass ``governor=False`` to drive without one. ``controller=None`` makes a stack
    whose commands come from outside (through :meth:`govern`).
    """

    def __init__(
        self,
        controller: Controller | None,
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
        if controller is not None:
            try:
                controller.reset(info)
            except ControllerFailed as exc:
                raise ControllerError(str(exc), exc.traceback) from exc
            except Exception as exc:
                raise ControllerError(f"reset() raised {type(exc).__name__}: {exc}") from exc

    def sense(
        self, time: float, scan: LaserScan | None, bumpers: BumperStates, odom: Odometry
    ) -> Observation:
        """Update the map with the messages and return what a controller sees."""
        self.mapper.update(scan, odom, bumpers)
        return Observation(
            time=time,
            scan=scan,
            bumpers=bumpers,
            odom=odom,
            map=self.mapper.grid(),
            pose=self.mapper.pose(),
        )

    def decide(self, obs: Observation) -> Twist:
        """The controller's command, checked (raises :class:`ControllerError`)."""
        assert self.controller is not None, "a stack without a controller cannot decide"
        try:
            cmd = self.controller.step(obs)
        except ControllerFailed as exc:
            raise ControllerError(str(exc), exc.traceback) from exc
        except Exception as exc:
            raise ControllerError(f"step() raised {type(exc).__name__}: {exc}") from exc
        return check_command(cmd)

    def govern(self, obs: Observation, cmd: Twist) -> Twist:
        """What goes to the base: ``cmd`` through the speed governor (if any)."""
        return self.governor.filter(cmd, obs) if self.governor else cmd

    def step(
        self, time: float, scan: LaserScan | None, bumpers: BumperStates, odom: Odometry
    ) -> StepResult:
        obs = self.sense(time, scan, bumpers, odom)
        return StepResult(self.govern(obs, self.decide(obs)), obs)


def check_command(cmd) -> Twist:
    """``cmd`` as a Twist of two finite floats, else :class:`ControllerError`."""
    try:
        return checked_command(cmd)
    except BadCommand as exc:
        raise ControllerError(str(exc)) from None
