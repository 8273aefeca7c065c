"""Physical constants of the TurtleBot 2 (Kobuki base + Kinect depth "laser").

These are facts a real robot knows about itself, so every layer may import them.
Numbers follow the Kobuki and Kinect simulation models.
"""

import math

# Base
BASE_RADIUS = 0.178  # m, collision cylinder
BASE_Z_MIN = 0.015  # m
BASE_Z_MAX = 0.124  # m
WHEEL_RADIUS = 0.035  # m
WHEEL_SEPARATION = 0.230  # m
WHEEL_TORQUE_LIMIT = 0.3  # N m
CMD_TIMEOUT_S = 0.6  # Kobuki stops the wheels when no command arrives for this long
ROBOT_HEIGHT = 0.42  # m, top of the Kinect mount: anything higher passes over the robot

# Depth scan (depthimage_to_laserscan on the Kinect)
SCAN_BEAMS = 640
SCAN_ANGLE_MIN = -0.5216  # rad, ranges[0] is the rightmost beam
SCAN_ANGLE_MAX = 0.5243  # rad
SCAN_ANGLE_INCREMENT = 0.0016367  # rad
SCAN_HEIGHT = 0.28  # m above the floor
SCAN_OFFSET_X = -0.087  # m, sensor position along the base's x axis
SCAN_RANGE_MIN = 0.45  # m, along the optical axis
SCAN_RANGE_MAX = 5.0  # m, along the optical axis
SCAN_RATE_HZ = 10.0

# Bumpers (Kobuki): contacts between these heights, sector by bearing
BUMPER_Z_MIN = 0.01
BUMPER_Z_MAX = 0.13
BUMPER_SECTOR_EDGE = math.radians(30.0)
BUMPER_SECTOR_LIMIT = math.radians(90.0)

# Contest rules
MAX_SPEED = 0.25  # m/s
NEAR_SPEED = 0.1  # m/s within NEAR_CLEARANCE of an obstacle
NEAR_CLEARANCE = 0.3  # m, body edge to obstacle
TIME_LIMIT_S = 900.0
CONTROL_RATE_HZ = 10.0
