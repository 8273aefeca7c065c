"""The controller contract, the built-in controllers by name, and ``module:Class`` loading."""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from turtlescout.errors import InputError
from turtlescout.msgs import Observation, Twist


@dataclass(frozen=True)
class ControllerInfo:
    """Handed to ``Controller.reset`` before the first step."""

    seed: int
    time_limit_s: float
    control_period_s: float = 0.1
    # The speed governor's mode ("strict", "scan" or "off"): what speeds the base will
    # really get, so that a planner can estimate travel times with them.
    governor: str = "strict"


@runtime_checkable
class Controller(Protocol):
    """A robot controller.

    ``reset`` is called once before the run; ``step`` every control period (10 Hz)
    with the latest :class:`~turtlescout.msgs.Observation`. It returns the velocity
    command. ``state`` (optional) names the current behaviour, for logs.
    """

    def reset(self, info: ControllerInfo) -> None: ...

    def step(self, obs: Observation) -> Twist: ...


# Built-in controllers: name -> "module:Class" (imported only when chosen).
CONTROLLERS = {
    "wander": "turtlescout.robot.controllers.wander:Wander",
    "team7": "turtlescout.robot.controllers.team7:Team7",
    "frontier": "turtlescout.robot.controllers.frontier:Frontier",
}
DEFAULT_CONTROLLER = "frontier"


def load_controller(spec: str) -> Controller:
    """Instantiate a controller from a built-in name or ``package.module:Class``."""
    target = CONTROLLERS.get(spec, spec)
    if ":" not in target:
        known = ", ".join(CONTROLLERS)
        raise InputError(
            f"--controller: unknown controller '{spec}' (expected {known} or module:Class)"
        )
    module_name, _, class_name = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise InputError(f"--controller: cannot import module '{module_name}': {exc}") from None
    cls = getattr(module, class_name, None)
    if cls is None:
        raise InputError(f"--controller: module '{module_name}' has no class '{class_name}'")
    try:
        controller = cls()
    except Exception as exc:
        raise InputError(f"--controller: {target}() failed: {exc}") from None
    if not all(callable(getattr(controller, m, None)) for m in ("reset", "step")):
        raise InputError(f"--controller: {target} must define reset(info) and step(obs)")
    return controller
