"""Controllers: ``reset(info)`` then ``step(obs) -> Twist`` at 10 Hz."""

from turtlescout.robot.controllers.base import (
    CONTROLLERS,
    DEFAULT_CONTROLLER,
    Controller,
    ControllerInfo,
    load_controller,
)

__all__ = ["CONTROLLERS", "DEFAULT_CONTROLLER", "Controller", "ControllerInfo", "load_controller"]
