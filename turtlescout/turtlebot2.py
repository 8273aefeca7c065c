"""The TurtleBot 2's numbers under their old names, for the modules not yet reading
the run's robot description and rules (:mod:`turtlescout.descriptions`,
:mod:`turtlescout.rulebook`). Nothing here is a number of its own: each is taken from
those, so each is written once. New code reads the run's description instead.
"""

from turtlescout.descriptions import TURTLEBOT2 as _ROBOT
from turtlescout.rulebook import MIE443_2021 as _CONTEST

# Base
BASE_RADIUS = _ROBOT.base.radius
BASE_Z_MIN = _ROBOT.base.z_min
BASE_Z_MAX = _ROBOT.base.z_max
WHEEL_RADIUS = _ROBOT.base.wheel_radius
WHEEL_SEPARATION = _ROBOT.base.wheel_separation
WHEEL_TORQUE_LIMIT = _ROBOT.base.wheel_torque_limit
CMD_TIMEOUT_S = _ROBOT.base.cmd_timeout_s
ROBOT_HEIGHT = _ROBOT.base.height

# Depth scan
SCAN_BEAMS = _ROBOT.scan.beams
SCAN_ANGLE_MIN = _ROBOT.scan.angle_min
SCAN_ANGLE_MAX = _ROBOT.scan.angle_max
SCAN_ANGLE_INCREMENT = _ROBOT.scan.angle_increment
SCAN_HEIGHT = _ROBOT.scan.height
SCAN_OFFSET_X = _ROBOT.scan.offset_x
SCAN_RANGE_MIN = _ROBOT.scan.range_min
SCAN_RANGE_MAX = _ROBOT.scan.range_max
SCAN_RATE_HZ = _ROBOT.scan.rate_hz

# Bumpers
BUMPER_Z_MIN = _ROBOT.bumpers.z_min
BUMPER_Z_MAX = _ROBOT.bumpers.z_max
BUMPER_SECTOR_EDGE = _ROBOT.bumpers.sector_edge
BUMPER_SECTOR_LIMIT = _ROBOT.bumpers.sector_limit

# Contest rules (2021)
MAX_SPEED = _CONTEST.rules.max_speed
NEAR_SPEED = _CONTEST.rules.near_speed
NEAR_CLEARANCE = _CONTEST.rules.near_clearance
TIME_LIMIT_S = _CONTEST.rules.time_limit_s
CONTROL_RATE_HZ = _CONTEST.rules.control_rate_hz
