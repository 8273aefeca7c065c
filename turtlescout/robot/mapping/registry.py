"""The built-in mappers by name, and building a mapper in this process.

The isolated mapper's child process builds its mapper here; so does
:func:`~turtlescout.robot.mapping.base.make_mapper` for anything but a user's
``module:Class``. This module imports no mapper: each is imported when chosen.

Every mapper is built for the run's robot (its
:class:`~turtlescout.descriptions.RobotDescription`: where the scan sits on the base,
the base's radius, the bumpers' sectors), never for a robot of its own.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from turtlescout.descriptions import RobotDescription
from turtlescout.errors import InputError
from turtlescout.robot.specs import import_class
from turtlescout.rulebook import DEFAULT_CONTEST

if TYPE_CHECKING:
    from turtlescout.robot.mapping.base import Mapper

# Built-in mappers: name -> "module:function" of a builder ``f(name, seed, robot) ->
# Mapper``: the mapper ``name`` seeded with the run's ``seed``, for the run's ``robot``
# (a RobotDescription). Imported only when chosen, as the controllers are.
MAPPERS = {
    "odometry": "turtlescout.robot.mapping.occupancy:odometry_mapper",
    "graph": "turtlescout.robot.mapping.graph_slam:make_graph",
    **{name: "turtlescout.robot.mapping.gmapping:make_gmapping" for name in
       ("gmapping", "gmapping-fast", "gmapping-plus", "gmapping-plus-fast")},
}
DEFAULT_MAPPER = DEFAULT_CONTEST.mapper


def _builder(name: str) -> Callable[[str, int, RobotDescription], Mapper]:
    """The builder of the built-in mapper ``name``."""
    module, _, function = MAPPERS[name].partition(":")
    return getattr(importlib.import_module(module), function)


def load_mapper(spec: Any, seed: int, robot: RobotDescription) -> Mapper:
    """The mapper ``spec`` built in this process for ``robot`` with ``seed``, whatever
    it is (a ``module:Class`` is imported here): what the isolated mapper's child
    process calls.

    A built-in name is built by its builder, ``f(name, seed, robot)``. A class is
    called with ``seed=seed`` if its constructor takes a ``seed`` parameter and with
    ``robot=robot`` if it takes a ``robot`` one (else without them); an instance is
    returned as it is.

    Raises
    ------
    InputError
        As :func:`~turtlescout.robot.mapping.base.make_mapper`.
    """
    if isinstance(spec, str):
        if spec in MAPPERS:
            return _builder(spec)(spec, seed, robot)
        spec = import_class(spec, "mapper", MAPPERS)
    if isinstance(spec, type):
        takes = inspect.signature(spec).parameters
        given = {name: value for name, value in (("seed", seed), ("robot", robot))
                 if name in takes}
        try:
            spec = spec(**given)
        except Exception as exc:
            raise InputError(f"mapper {spec.__qualname__}() failed: {exc}") from None
    if not all(callable(getattr(spec, m, None)) for m in ("update", "grid", "pose")):
        raise InputError(f"mapper {type(spec).__qualname__} must define update(scan, odom, "
                         "bumpers), grid() and pose()")
    return spec
