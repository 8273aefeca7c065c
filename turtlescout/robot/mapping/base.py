"""The mapper contract and the registry of mappers by name."""

from __future__ import annotations

import inspect
from typing import Protocol

from turtlescout.errors import InputError
from turtlescout.geometry import Pose2D
from turtlescout.msgs import BumperStates, LaserScan, OccupancyGrid, Odometry
from turtlescout.robot.specs import import_class


class Mapper(Protocol):
    """Builds a map from messages. ``update`` is called at the scan rate."""

    name: str

    def update(self, scan: LaserScan | None, odom: Odometry, bumpers: BumperStates) -> None: ...

    def grid(self) -> OccupancyGrid:
        """The current map (cells -1/0/100)."""
        ...

    def pose(self) -> Pose2D:
        """The robot's best pose estimate in the map frame."""
        ...


def _odometry_mapper(seed: int) -> Mapper:
    from turtlescout.robot.mapping.occupancy import OdometryMapper

    return OdometryMapper()


def _gmapping(name: str):
    def build(seed: int) -> Mapper:
        from turtlescout.robot.mapping.gmapping import make_gmapping

        return make_gmapping(name, seed)

    return build


MAPPERS = {
    "odometry": _odometry_mapper,
    **{name: _gmapping(name) for name in
       ("gmapping", "gmapping-fast", "gmapping-plus", "gmapping-plus-fast")},
}


DEFAULT_MAPPER = "gmapping-plus-fast"


def make_mapper(spec, seed: int = 0) -> Mapper:
    """A mapper from a name, a ``package.module:Class`` string, a class or an instance.

    A class is called with ``seed=seed`` if it takes a ``seed`` argument, else with
    nothing; an instance is returned as it is.

    Raises
    ------
    InputError
        An unknown name, a class that cannot be loaded or built, or an object
        without ``update``, ``grid`` and ``pose``.
    """
    if isinstance(spec, str):
        if spec in MAPPERS:
            return MAPPERS[spec](seed)
        spec = import_class(spec, "mapper", MAPPERS)
    if isinstance(spec, type):
        takes_seed = "seed" in inspect.signature(spec).parameters
        try:
            spec = spec(seed=seed) if takes_seed else spec()
        except Exception as exc:
            raise InputError(f"mapper {spec.__qualname__}() failed: {exc}") from None
    if not all(callable(getattr(spec, m, None)) for m in ("update", "grid", "pose")):
        raise InputError(f"mapper {type(spec).__qualname__} must define update(scan, odom, "
                         "bumpers), grid() and pose()")
    return spec
