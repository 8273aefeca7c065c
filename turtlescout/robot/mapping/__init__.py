"""Mappers: turn scans and odometry into the robot's own occupancy map."""

from turtlescout.robot.mapping.base import MAPPERS, Mapper, make_mapper

__all__ = ["MAPPERS", "Mapper", "make_mapper"]
