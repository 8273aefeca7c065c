"""The mapper contract and the registry of mappers by name."""

from __future__ import annotations

from typing import Protocol

from turtlescout.errors import InputError
from turtlescout.msgs import BumperStates, LaserScan, OccupancyGrid, Odometry, Pose


class Mapper(Protocol):
    """Builds a map from messages. ``update`` is called at the scan rate."""

    name: str

    def update(self, scan: LaserScan | None, odom: Odometry, bumpers: BumperStates) -> None: ...

    def grid(self) -> OccupancyGrid:
        """The current map (cells -1/0/100)."""
        ...

    def pose(self) -> Pose:
        """The robot's best pose estimate in the map frame."""
        ...


def _odometry_mapper(seed: int) -> Mapper:
    from turtlescout.robot.mapping.occupancy import OdometryMapper

    return OdometryMapper()


def _gmapping_mapper(seed: int) -> Mapper:
    from turtlescout.robot.mapping.gmapping import GMappingMapper

    return GMappingMapper(seed=seed)


MAPPERS = {"odometry": _odometry_mapper, "gmapping": _gmapping_mapper}


DEFAULT_MAPPER = "gmapping"


def make_mapper(name: str, seed: int = 0) -> Mapper:
    """Create a mapper by name, or fail with a one-line error."""
    try:
        factory = MAPPERS[name]
    except KeyError:
        known = ", ".join(MAPPERS)
        raise InputError(f"--mapper: unknown mapper '{name}' (expected {known})") from None
    return factory(seed)
