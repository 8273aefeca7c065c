"""A robot-inflated costmap over the known part of the robot's map.

Cells are traversable when known free, farther than ``inflation`` from every
occupied cell and farther than ``unknown_clearance`` from every unknown one (what is
not seen yet may be the unseen end of a wall). Each traversable cell carries the time
per metre to cross it: the governor holds the robot to 0.1 m/s near obstacles and
0.25 m/s elsewhere (in its "scan" mode), so travel time, not length, is what paths
minimise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from turtlescout.descriptions import RobotDescription
from turtlescout.msgs import OccupancyGrid
from turtlescout.rulebook import ContestRules

# Margins of CostmapParams.for_robot, beyond the base radius (m):
INFLATION_MARGIN_M = 0.08  # closer is lethal: thin wall ends seen edge-on map a cell
# short, and the SLAM's pose is off by 1-3 cm
UNKNOWN_MARGIN_M = 0.05  # how far from unknown cells a path keeps
SLOW_ZONE_MARGIN_M = 0.15  # beyond the rules' near clearance: the governor's slow zone
# Unknown pockets of at most this many cells, enclosed by the known area, are floor: the
# gaps a mapper's free-space sampling leaves (a 360-degree scan's, thinned the most:
# gmapping.for_scan) or a SLAM map's noise. Nothing hides in one: a wall there would have
# been hit, and marked. Otherwise a speck's unknown clearance can cut a corridor in two.
UNKNOWN_SPECK_CELLS = 4
EIGHT_CONNECTED = np.ones((3, 3), dtype=bool)


@dataclass(frozen=True, kw_only=True)
class CostmapParams:
    """Distances in metres from the robot centre to the nearest obstacle cell centre;
    speeds in m/s. :meth:`for_robot` builds them for a robot and the rules.
    """

    robot_radius: float  # the base's: the cells the robot stands on
    inflation: float  # closer is lethal
    unknown_clearance: float
    slow_within: float  # the governor's slow zone
    fast_speed: float
    slow_speed: float
    window_margin: int = 6  # cells of margin around the known area
    # Optimistic planning: unknown cells count as free (for a robot boxed in by what
    # it has not seen yet, e.g. in a corner whose room lies beyond the scan's range).
    unknown_is_free: bool = False
    # Unknown pockets of at most this many cells count as free (0: none do).
    unknown_speck_cells: int = 0

    @classmethod
    def for_robot(cls, robot: RobotDescription, rules: ContestRules) -> CostmapParams:
        """The costmap of ``robot`` under ``rules``: its base radius plus the margins
        (:data:`INFLATION_MARGIN_M`, :data:`UNKNOWN_MARGIN_M`; the slow zone is the
        rules' near clearance plus :data:`SLOW_ZONE_MARGIN_M`), and the rules' speeds
        (the governor's ``scan`` mode). A 360-degree scan's specks of unknown count as
        floor (:data:`UNKNOWN_SPECK_CELLS`); the narrow depth scan keeps the costmap the
        2021 contest's runs were tuned and recorded with, seed for seed."""
        radius = robot.base.radius
        return cls(
            unknown_speck_cells=UNKNOWN_SPECK_CELLS if robot.scan.all_around else 0,
            robot_radius=radius,
            inflation=radius + INFLATION_MARGIN_M,
            unknown_clearance=radius + UNKNOWN_MARGIN_M,
            slow_within=radius + rules.near_clearance + SLOW_ZONE_MARGIN_M,
            fast_speed=rules.max_speed,
            slow_speed=rules.near_speed,
        )


@dataclass
class Costmap:
    """A window ``[i0:i0+h, j0:j0+w]`` of the robot's grid with costs.

    Attributes
    ----------
    traversable : bool (h, w)
    seconds_per_m : float (h, w), inf where not traversable
    clearance : float (h, w), metres from each cell centre to the nearest obstacle cell
    to_unknown : float (h, w), metres from each cell centre to the nearest unknown cell
    """

    grid: OccupancyGrid
    i0: int
    j0: int
    traversable: np.ndarray
    seconds_per_m: np.ndarray
    clearance: np.ndarray
    to_unknown: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        return self.traversable.shape

    def cell(self, x: float, y: float) -> tuple[int, int]:
        """Window row/column of a map-frame point (may fall outside the window)."""
        i, j = self.grid.cell_of(x, y)
        return i - self.i0, j - self.j0

    def centre(self, i, j) -> tuple[np.ndarray, np.ndarray]:
        """Map-frame x, y of window cells."""
        g = self.grid
        return (g.origin_x + (np.asarray(j) + self.j0 + 0.5) * g.resolution,
                g.origin_y + (np.asarray(i) + self.i0 + 0.5) * g.resolution)

    def inside(self, i: int, j: int) -> bool:
        h, w = self.shape
        return 0 <= i < h and 0 <= j < w


def build_costmap(
    grid: OccupancyGrid,
    extra_obstacles: np.ndarray | None = None,
    robot_xy: tuple[float, float] | None = None,
    *,
    params: CostmapParams,
) -> Costmap:
    """Costmap of the known part of ``grid``.

    ``extra_obstacles`` (N, 2) are map-frame points to treat as occupied (bump marks).
    Cells within ``params.robot_radius`` of ``robot_xy`` count as free even if unknown,
    and as traversable unless inflated obstacles cover them: the robot is standing
    there, and the scan cannot see its own surroundings (the Kinect: under 0.45 m).
    """
    p = params
    res = grid.resolution
    known_rows, known_cols = np.nonzero(grid.data != OccupancyGrid.UNKNOWN)
    h_all, w_all = grid.data.shape
    rows = [known_rows.min(), known_rows.max()] if len(known_rows) else []
    cols = [known_cols.min(), known_cols.max()] if len(known_cols) else []
    if robot_xy is not None:
        ri, rj = grid.cell_of(*robot_xy)
        rows, cols = [*rows, ri], [*cols, rj]
    m = p.window_margin
    i0, i1 = max(min(rows) - m, 0), min(max(rows) + m + 1, h_all)
    j0, j1 = max(min(cols) - m, 0), min(max(cols) + m + 1, w_all)
    data = grid.data[i0:i1, j0:j1]
    occupied = data == OccupancyGrid.OCCUPIED
    free = data == OccupancyGrid.FREE
    if p.unknown_is_free:
        free = free | (data == OccupancyGrid.UNKNOWN)
    if extra_obstacles is not None and len(extra_obstacles):
        ei = np.floor((extra_obstacles[:, 1] - grid.origin_y) / res).astype(int) - i0
        ej = np.floor((extra_obstacles[:, 0] - grid.origin_x) / res).astype(int) - j0
        ok = (ei >= 0) & (ei < occupied.shape[0]) & (ej >= 0) & (ej < occupied.shape[1])
        occupied = occupied.copy()
        occupied[ei[ok], ej[ok]] = True
        free = free & ~occupied
    if p.unknown_speck_cells > 0:
        free = free | _unknown_specks(~(free | occupied), p.unknown_speck_cells)
    if robot_xy is not None:
        ii, jj = np.ogrid[: data.shape[0], : data.shape[1]]
        cx = grid.origin_x + (jj + j0 + 0.5) * res
        cy = grid.origin_y + (ii + i0 + 0.5) * res
        around = np.hypot(cx - robot_xy[0], cy - robot_xy[1]) <= p.robot_radius
        free = free | (around & ~occupied)
    clearance = (
        ndimage.distance_transform_edt(~occupied) * res if occupied.any()
        else np.full(data.shape, np.inf)
    )
    unknown = ~(free | occupied)
    to_unknown = (
        ndimage.distance_transform_edt(~unknown) * res if unknown.any()
        else np.full(data.shape, np.inf)
    )
    traversable = free & (clearance > p.inflation) & (to_unknown > p.unknown_clearance)
    if robot_xy is not None:  # the robot may always move off the spot it stands on
        traversable |= around & free & (clearance > p.inflation)
    spm = np.where(clearance > p.slow_within, 1.0 / p.fast_speed, 1.0 / p.slow_speed)
    spm = np.where(traversable, spm, np.inf)
    return Costmap(grid, int(i0), int(j0), traversable, spm, clearance, to_unknown)


def _unknown_specks(unknown: np.ndarray, max_cells: int) -> np.ndarray:
    """The cells of ``unknown``'s 8-connected pockets of at most ``max_cells`` cells
    that do not touch the window's edge."""
    labels, n = ndimage.label(unknown, structure=EIGHT_CONNECTED)
    if n == 0:
        return np.zeros(unknown.shape, dtype=bool)
    small = np.bincount(labels.ravel()) <= max_cells
    small[0] = False
    edge = np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]])
    small[edge] = False
    return small[labels]
