"""The TurtleBot 4 of MIE 443's 2026 contest: an iRobot Create 3 base, an RPLIDAR A1
on the standard model's shell, and the Create 3's front bumper with its five hazard
frames.

Numbers and where they come from (repository, file):

* Create 3 base (``iRobotEducation/create3_sim``,
  ``irobot_create_description/urdf/create3.urdf.xacro``, ``wheel.urdf.xacro``;
  ``irobot_create_control/config/control.yaml``): wheel radius 0.03575 m, wheel
  separation 0.233 m, the body cylinder from 0.0192 m above the floor, the front caster
  0.125 m ahead (radius 0.01 m); ``base_link`` lies on the floor
  (``create3_docs/docs/api/ros2.md``), so ``base_link_z`` is 0. The footprint is the
  bumper's: 342 x 339 mm overall (TurtleBot 4 user manual, ``overview/features.md``),
  a radius of 0.171 m. Height 351 mm and mass 3.945 kg: the standard TurtleBot 4 (same
  page).
* Speed: the Create 3's safe-mode top speed, 0.306 m/s at each wheel
  (``irobot_create_nodes/include/irobot_create_nodes/motion_control_node.hpp``,
  ``SAFETY_ON_MAX_SPEED``; ``create3_docs/docs/api/safety.md``); the wheels stop
  0.5 s after the last command (``motion_control_node.cpp``, ``wheels_stop_threshold``).
* Bumper (``irobot_create_description/urdf/bumper.urdf.xacro`` and its collision mesh;
  the zones of ``irobot_create_toolbox/sensors/bumpers.hpp``): a face 0.024-0.084 m
  above the floor over the front half (the simulated one feels the whole body
  height); ``bump_right`` [-90, -54) degrees, ``bump_front_right`` [-54, -18),
  ``bump_front_center`` [-18, 18), ``bump_front_left`` [18, 54), ``bump_left``
  [54, 90).
* RPLIDAR, as the course's simulation has it (``turtlebot/turtlebot4``,
  ``turtlebot4_description/urdf/sensors/rplidar.urdf.xacro``): 640 samples from -pi
  to pi, 0.164-12 m, 62 Hz. Mounted (``urdf/standard/turtlebot4.urdf.xacro``) on the
  shell 0.04 m behind the centre, 0.193 m above the floor, with a **yaw of pi/2**:
  the scan is in ``rplidar_link``, sensor angle 0 points to the robot's left and the
  robot's front is at -pi/2 (index 160 of 640), as a real node sees it.
  :data:`TURTLEBOT4_A1` is the same robot with the real A1's rate, about 10 Hz.

Not published, so taken from the TurtleBot 2 and said here: the wheels' torque limit
(0.3 N m, which drives the heavier Kobuki) and a rear caster like the front one (the
Create 3 rests on its front caster and its wheels; the simulated base gets a second
caster behind for stability on a rigid floor).
"""

import math
from dataclasses import replace

from turtlescout.descriptions.robot import (
    BaseSpec,
    BumperSpec,
    BumpZone,
    RobotDescription,
    ScanSpec,
)

LIDAR_SAMPLES = 640

TURTLEBOT4 = RobotDescription(
    name="turtlebot4",
    base=BaseSpec(
        radius=0.171,
        z_min=0.0192,
        z_max=0.0942,  # the Create 3's top, where the shell sits
        height=0.351,
        wheel_radius=0.03575,
        wheel_separation=0.233,
        wheel_torque_limit=0.3,
        max_wheel_speed=0.306,
        cmd_timeout_s=0.5,
        mass=3.945,
        caster_radius=0.01,
        caster_offset=0.125,
        base_link_z=0.0,
    ),
    scan=ScanSpec(
        beams=LIDAR_SAMPLES,
        angle_min=-math.pi,
        angle_max=math.pi,
        # Gazebo's lidar spreads its samples from min to max inclusive: the first and
        # last beams both point backwards (at -pi and pi, along the sensor's -x).
        angle_increment=2 * math.pi / (LIDAR_SAMPLES - 1),
        range_min=0.164,
        range_max=12.0,
        height=0.193,
        offset_x=-0.04,
        offset_yaw=math.pi / 2,
        rate_hz=62.0,
        frame_id="rplidar_link",
        depth_camera=False,
        no_return=math.inf,
    ),
    bumpers=BumperSpec(
        # The bumper's face (0.024-0.084 m) spans most of the body's side; the simulated
        # body touches obstacles at its cylinder's rims, so the bumper feels contacts
        # over the whole body height, as the Kobuki's do.
        z_min=0.015,
        z_max=0.1,
        # Left to right, so that a contact on a shared edge goes to the zone the
        # Create 3's half-open intervals give it.
        zones=(
            BumpZone("bump_left", math.radians(54.0), math.radians(90.0), "left"),
            BumpZone("bump_front_left", math.radians(18.0), math.radians(54.0), "left"),
            BumpZone("bump_front_center", -math.radians(18.0), math.radians(18.0), "center"),
            BumpZone("bump_front_right", -math.radians(54.0), -math.radians(18.0), "right"),
            BumpZone("bump_right", -math.radians(90.0), -math.radians(54.0), "right"),
        ),
        reports_hazards=True,  # irobot_create_msgs/HazardDetectionVector on /hazard_detection
    ),
)

# The real robot's RPLIDAR A1: about 10 Hz (the simulation's is 62 Hz).
TURTLEBOT4_A1 = replace(TURTLEBOT4, name="turtlebot4-a1",
                        scan=replace(TURTLEBOT4.scan, rate_hz=10.0))
