"""The parts of a robot description: its base, its scan and its bumpers."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class BaseSpec:
    """A differential-drive base: a cylinder on two wheels. Lengths in m."""

    radius: float  # the collision cylinder
    z_min: float  # the cylinder's bottom above the floor
    z_max: float  # and its top
    height: float  # the robot's top (sensor mounts included): anything higher passes over
    wheel_radius: float
    wheel_separation: float
    wheel_torque_limit: float  # N m
    max_wheel_speed: float  # m/s at the rim, the motors' limit
    cmd_timeout_s: float  # the base stops its wheels when no command came for this long
    mass: float  # kg, with its plates and sensors
    caster_radius: float
    caster_offset: float  # front and back of the base centre
    base_link_z: float  # the ROS model's base_link above base_footprint


@dataclass(frozen=True)
class ScanSpec:
    """A planar range scan: ``beams`` rays from ``angle_min`` (``ranges[0]``) in steps of
    ``angle_increment`` (rad, counter-clockwise, in the sensor's frame)."""

    beams: int
    angle_min: float
    angle_max: float
    angle_increment: float
    range_min: float  # m
    range_max: float  # m
    height: float  # m above the floor: lower obstacles are invisible to it
    offset_x: float  # m, the sensor's position along the base's x axis
    # rad, the sensor frame's yaw on the base: a beam at sensor angle a points along
    # base angle a + offset_yaw (the TurtleBot 4's lidar: pi/2, so its front is -pi/2)
    offset_yaw: float
    rate_hz: float
    frame_id: str
    # A depth camera's ranges are limited along its optical axis (range / cos(angle)
    # reaches farther off-axis); a lidar's along each ray.
    depth_camera: bool
    # What the robot's driver publishes on ROS for a beam without a valid return: NaN
    # from depthimage_to_laserscan (the Kinect), +inf from an RPLIDAR's sllidar_ros2 and
    # Gazebo's lidar (REP 117). turtlescout's own scans always say NaN.
    no_return: float = math.nan

    @property
    def fov(self) -> float:
        """The field of view, rad."""
        return self.angle_max - self.angle_min

    @property
    def all_around(self) -> bool:
        """Whether the beams cover the whole circle (a 360-degree lidar)."""
        return self.fov + self.angle_increment >= 2 * math.pi - 1e-6


@dataclass(frozen=True)
class BumpZone:
    """Where a contact presses one bumper: bearings (rad, base frame, left positive)
    from ``low`` to ``high``. ``name`` is the bumper's own (a Kobuki bumper, or the
    Create 3's hazard frame id such as ``bump_front_left``); ``side`` is which of the
    three bumpers every robot reports (``left``, ``center`` or ``right``) it counts as."""

    name: str
    low: float
    high: float
    side: str


@dataclass(frozen=True)
class BumperSpec:
    """Bumpers that feel contacts between ``z_min`` and ``z_max`` (m above the floor),
    in ``zones`` by bearing: the first zone that holds a bearing is pressed (so their
    order settles a contact on a shared edge); contacts outside every zone press nothing."""

    z_min: float
    z_max: float
    zones: tuple[BumpZone, ...]
    # Whether the robot reports its bumps as hazard detections, one per pressed zone
    # named by its frame id (the Create 3's /hazard_detection), besides the three bumpers
    reports_hazards: bool

    def zone_at(self, bearing: float) -> BumpZone | None:
        """The zone a contact at ``bearing`` (rad, wrapped to (-pi, pi]) presses: the
        first whose ``[low, high]`` holds it, or None."""
        for zone in self.zones:
            if zone.low <= bearing <= zone.high:
                return zone
        return None


@dataclass(frozen=True)
class RobotDescription:
    """One robot: its ``name`` (``--robot``), base, scan and bumpers."""

    name: str
    base: BaseSpec
    scan: ScanSpec
    bumpers: BumperSpec
