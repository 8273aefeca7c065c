"""Topic names and frames, as the contest's ``turtlebot_world.launch`` (ROS 1) and the
``kobuki_ros`` driver (ROS 2) present a TurtleBot 2, and as the TurtleBot 4's Create 3
and RPLIDAR (ROS 2 Jazzy) present it; :func:`topics_for` picks a robot's."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from turtlescout.descriptions import RobotDescription
from turtlescout.errors import InputError
from turtlescout.geometry import Pose2D


class RosGeneration(StrEnum):
    """A ROS generation, as ``--ros`` names it."""

    ROS1 = "1"
    ROS2 = "2"


GENERATIONS = tuple(g.value for g in RosGeneration)


ODOM_FRAME = "odom"
BASE_FOOTPRINT = "base_footprint"
BASE_LINK = "base_link"


@dataclass(frozen=True)
class TopicMap:
    """The topics a robot publishes and listens on, for one ROS generation.

    A TurtleBot 2 reports bumps as kobuki ``BumperEvent`` messages on ``bumper`` and takes
    ``geometry_msgs/Twist`` (``command_kind`` ``twist``); a TurtleBot 4 reports them as
    ``irobot_create_msgs/HazardDetectionVector`` on ``hazards`` (``bumper`` is None)
    and takes ``geometry_msgs/TwistStamped`` (``twist_stamped``). ``best_effort``:
    the topics published with sensor-data QoS (best effort), as the real robot does.
    ``base_frame``: odometry's child frame, the root of the robot's tf tree under
    ``odom``.
    """

    scan: str
    odom: str
    bumper: str | None
    commands: tuple[str, ...]  # velocity commands, any of these (the mux's inputs)
    map: str = "/map"
    tf: str = "/tf"
    clock: str = "/clock"
    hazards: str | None = None
    command_kind: str = "twist"
    best_effort: tuple[str, ...] = ()
    base_frame: str = BASE_FOOTPRINT

    @property
    def command_type(self) -> str:
        """The ROS 2 type the robot takes on its command topics."""
        return COMMAND_TYPES[self.command_kind]

    @property
    def sensors(self) -> tuple[str, ...]:
        """The topics of the robot's own sensors (scan, odometry, bumps)."""
        return tuple(t for t in (self.scan, self.odom, self.bumper, self.hazards) if t)


COMMAND_TYPES = {"twist": "geometry_msgs/msg/Twist",
                 "twist_stamped": "geometry_msgs/msg/TwistStamped"}

TOPICS = {
    "1": TopicMap(
        scan="/scan",
        odom="/odom",
        bumper="/mobile_base/events/bumper",
        commands=("/cmd_vel_mux/input/teleop", "/mobile_base/commands/velocity"),
    ),
    # kobuki_ros (ROS 2): events/bumper and commands/velocity at the root namespace.
    "2": TopicMap(
        scan="/scan",
        odom="/odom",
        bumper="/events/bumper",
        commands=("/cmd_vel", "/commands/velocity"),
    ),
}

# The TurtleBot 4 (ROS 2 Jazzy): the RPLIDAR's /scan and the Create 3's /odom,
# /hazard_detection and /cmd_vel (TwistStamped since Jazzy), in the root namespace as
# the course's simulation has them. The hazards go best effort (rclcpp::SensorDataQoS),
# as the Create 3 sends them; the scan goes reliable, as sllidar_ros2 (KeepLast(10))
# and ros_gz_bridge send it, so a node's scan subscription of either kind gets it. Its
# tf tree has no base_footprint.
TURTLEBOT4_TOPICS = TopicMap(
    scan="/scan",
    odom="/odom",
    bumper=None,
    commands=("/cmd_vel",),
    hazards="/hazard_detection",
    command_kind="twist_stamped",
    best_effort=("/hazard_detection",),
    base_frame=BASE_LINK,
)

TB4_ROS1 = ("the TurtleBot 4 is ROS 2 only (Jazzy: /hazard_detection, TwistStamped "
            "/cmd_vel): use --ros 2")


def topics_for(robot: RobotDescription, generation: str) -> TopicMap:
    """The topics ``robot`` has on ROS ``generation`` (``"1"`` or ``"2"``).

    Raises
    ------
    InputError
        A robot whose bumpers report hazards (the TurtleBot 4) on ROS 1.
    """
    if robot.bumpers.reports_hazards:
        if generation != RosGeneration.ROS2:
            raise InputError(f"--robot {robot.name}: {TB4_ROS1}")
        return TURTLEBOT4_TOPICS
    return TOPICS[generation]


@dataclass(frozen=True)
class Transform:
    """One ``geometry_msgs/TransformStamped`` in the plane: ``child`` in ``parent``."""

    stamp: float
    parent: str
    child: str
    x: float
    y: float
    yaw: float
    z: float = 0.0


def map_to_odom(stamp: float, map_frame: str, pose: Pose2D, odom_pose: Pose2D) -> Transform:
    """``map -> odom`` as a SLAM node publishes it (slam_toolbox, slam_gmapping): the
    transform that puts the odometry's pose of the base at the mapper's estimate ``pose``
    (both of the base, in ``map_frame`` and ``odom``), ``pose ∘ odom_pose⁻¹``."""
    t = pose.compose(odom_pose.inverse())
    return Transform(stamp, map_frame, ODOM_FRAME, t.x, t.y, t.yaw)


def robot_transforms(stamp: float, x: float, y: float, yaw: float,
                     robot: RobotDescription,
                     base_frame: str = BASE_FOOTPRINT) -> list[Transform]:
    """``odom -> base_footprint -> base_link -> the scan's frame`` for an odometry pose of
    ``robot``; with ``base_frame`` :data:`BASE_LINK` (the TurtleBot 4's tree, no
    footprint), ``odom -> base_link -> the scan's frame``."""
    base, scan = robot.base, robot.scan
    to_scan = Transform(stamp, BASE_LINK, scan.frame_id, scan.offset_x, 0.0, scan.offset_yaw,
                        scan.height - base.base_link_z)
    if base_frame == BASE_LINK:
        return [Transform(stamp, ODOM_FRAME, BASE_LINK, x, y, yaw, base.base_link_z), to_scan]
    return [
        Transform(stamp, ODOM_FRAME, BASE_FOOTPRINT, x, y, yaw),
        Transform(stamp, BASE_FOOTPRINT, BASE_LINK, 0.0, 0.0, 0.0, base.base_link_z),
        to_scan,
    ]
