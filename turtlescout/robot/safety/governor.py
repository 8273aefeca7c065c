"""The speed governor: every controller's command passes through it.

It keeps the contest's speed rules using only the robot's own data:

* linear speed at most ``max_speed`` (0.25 m/s);
* at most ``near_speed`` (0.1 m/s) while anything is within ``near_clearance``
  (0.3 m) plus ``margin`` of the body edge. "Anything" is what the scan shows now,
  occupied or still unknown cells of the robot's map around its estimated pose (the
  60° scan cannot see sideways: what it has not seen yet may be an obstacle), and the
  places where a bumper was pressed (low walls the scan never sees);
* zero from the time limit on.

The margin covers braking, the referee's 0.25 s speed smoothing and small pose errors.

Low walls are the catch: the scan never sees them, so the robot's own data cannot
show one until a bumper touches it, and the rules count obstacles of any height.
With ``hidden_low_walls=True`` (the default, "strict") the governor assumes one may
hide on any floor the robot has not driven over, which within the 0.3 m band around
a moving body means everywhere: the robot keeps to ``near_speed``. With ``False``
("scan") it trusts what it has seen and drives up to ``max_speed``; only the first
approach to an undiscovered low wall can then break the near-obstacle rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from turtlescout import turtlebot2 as tb
from turtlescout.msgs import Observation, OccupancyGrid, Twist


@dataclass(frozen=True)
class GovernorConfig:
    """Speed rules (m/s), distances from the body edge (m) and the time limit (s)."""

    max_speed: float = tb.MAX_SPEED
    near_speed: float = tb.NEAR_SPEED
    near_clearance: float = tb.NEAR_CLEARANCE
    margin: float = 0.12
    time_limit_s: float = tb.TIME_LIMIT_S
    bump_memory: int = 200  # bump points kept, oldest dropped first
    hidden_low_walls: bool = True  # assume unseen low walls anywhere (see the module doc)

    @property
    def near_distance(self) -> float:
        return self.near_clearance + self.margin


@dataclass(frozen=True)
class GovernorDecision:
    command: Twist
    near: bool
    reason: str


class SpeedGovernor:
    """Clamps commands to the speed rules; see the module docstring."""

    def __init__(self, config: GovernorConfig | None = None):
        self.config = config or GovernorConfig()
        self.bumps: list[tuple[float, float]] = []  # map-frame points where a bumper was hit
        self.last: GovernorDecision | None = None

    def filter(self, cmd: Twist, obs: Observation) -> Twist:
        decision = self.decide(cmd, obs)
        self.last = decision
        return decision.command

    def decide(self, cmd: Twist, obs: Observation) -> GovernorDecision:
        cfg = self.config
        self._remember_bumps(obs)
        if obs.time >= cfg.time_limit_s - 1e-9:
            return GovernorDecision(Twist(0.0, 0.0), False, "time limit")
        if cfg.hidden_low_walls:  # near everywhere: no need to look
            near, reason = True, "floor not seen"
        else:
            near, reason = self.obstacle_near(obs)
        limit = cfg.near_speed if near else cfg.max_speed
        linear = min(max(cmd.linear_x, -limit), limit)
        return GovernorDecision(Twist(linear, cmd.angular_z), near, reason)

    # -- what counts as near ----------------------------------------------------
    def obstacle_near(self, obs: Observation) -> tuple[bool, str]:
        d = self.config.near_distance
        if obs.scan is not None and scan_clearance(obs.scan) < d:
            return True, "scan"
        pose = _pose(obs)
        if obs.map is not None:
            if map_clearance(obs.map, *pose[:2], d) < d:
                return True, "map"
            if map_clearance(obs.map, *pose[:2], d, OccupancyGrid.UNKNOWN) < d:
                return True, "unknown"
        if self.bumps:
            pts = np.asarray(self.bumps)
            if (np.hypot(pts[:, 0] - pose[0], pts[:, 1] - pose[1]) - tb.BASE_RADIUS).min() < d:
                return True, "bump memory"
        return False, ""

    def _remember_bumps(self, obs: Observation) -> None:
        b = obs.bumpers
        if not b.any:
            return
        x, y, yaw = _pose(obs)
        for pressed, bearing in ((b.left, math.radians(60)), (b.center, 0.0),
                                 (b.right, math.radians(-60))):
            if pressed:
                r = tb.BASE_RADIUS + 0.02
                a = yaw + bearing
                self.bumps.append((x + r * math.cos(a), y + r * math.sin(a)))
        del self.bumps[: max(0, len(self.bumps) - self.config.bump_memory)]


def _pose(obs: Observation) -> tuple[float, float, float]:
    if obs.pose is not None:
        return obs.pose.x, obs.pose.y, obs.pose.yaw
    return obs.odom.x, obs.odom.y, obs.odom.yaw


NEAR_FIELD_EDGE = 0.6  # m of depth: a NaN run next to a beam this near is too near to see


def scan_clearance(scan) -> float:
    """Body-edge clearance of the nearest scan point, counting the near-field blind zone.

    NaN beams are too near (under 0.45 m depth) or too far. A run of NaN beams next
    to a valid beam under ``NEAR_FIELD_EDGE`` of depth, or a scan with no valid beam
    at all, is read as an obstacle in the blind zone: clearance 0.
    """
    r = scan.ranges
    ok = np.isfinite(r)
    if not ok.any():
        return 0.0
    a = scan.angles
    if not ok.all():
        depth = np.where(ok, r * np.cos(a), np.inf)
        edges = np.flatnonzero(np.diff(ok.astype(np.int8)))  # last index before a change
        neighbours = np.where(ok[edges], edges, edges + 1)
        if (depth[neighbours] < NEAR_FIELD_EDGE).any():
            return 0.0
    px = tb.SCAN_OFFSET_X + r[ok] * np.cos(a[ok])
    py = r[ok] * np.sin(a[ok])
    return float(np.hypot(px, py).min() - tb.BASE_RADIUS)


def map_clearance(
    grid: OccupancyGrid, x: float, y: float, within: float, value: int = OccupancyGrid.OCCUPIED
) -> float:
    """Body-edge clearance of the nearest map cell holding ``value`` (occupied by
    default), searched up to ``within``; inf when there is none."""
    res = grid.resolution
    reach = tb.BASE_RADIUS + within + res
    i0, j0 = grid.cell_of(x - reach, y - reach)
    i1, j1 = grid.cell_of(x + reach, y + reach)
    h, w = grid.data.shape
    i0, j0, i1, j1 = max(i0, 0), max(j0, 0), min(i1 + 1, h), min(j1 + 1, w)
    if i0 >= i1 or j0 >= j1:
        return math.inf
    window = grid.data[i0:i1, j0:j1]
    rows, cols = np.nonzero(window == value)
    if len(rows) == 0:
        return math.inf
    cx = grid.origin_x + (j0 + cols + 0.5) * res
    cy = grid.origin_y + (i0 + rows + 0.5) * res
    # distance to the cell's nearest edge rather than its centre
    return float(np.hypot(cx - x, cy - y).min() - 0.5 * res - tb.BASE_RADIUS)
