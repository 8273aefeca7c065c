"""Ground-truth rasters of an arena: obstacle cells, distance field and reachable space."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from turtlescout.world.model import Obstacle, World
from turtlescout.world.shapes import min_signed_distance, touched_cells

EIGHT_CONNECTED = np.ones((3, 3), dtype=bool)


@dataclass
class TruthRaster:
    """A world-aligned grid over the arena.

    Cell ``[i, j]`` is the square of side ``resolution`` with its centre at
    ``(x0 + (j + 0.5) * res, y0 + (i + 0.5) * res)``: rows go along y, columns along x.

    Free space, connectivity and beam blocking use the *conservative* obstacle masks:
    a cell is an obstacle cell when any obstacle's footprint touches its square,
    boundary included, however thin or rotated the obstacle. Walls thinner than a
    cell therefore never vanish, and a wall face lying on a cell edge claims the cell
    on either side.

    Attributes
    ----------
    sdf_all, sdf_visible : numpy.ndarray
        Signed distance (m) from each cell centre to the nearest obstacle of any
        height / taller than the scan plane (``inf`` if there is none).
    blocked_all, blocked_visible : numpy.ndarray
        Boolean masks of the cells touched by any obstacle / by an obstacle taller
        than the scan plane.
    """

    world: World
    resolution: float
    x0: float
    y0: float
    sdf_all: np.ndarray
    sdf_visible: np.ndarray
    blocked_all: np.ndarray
    blocked_visible: np.ndarray

    @classmethod
    def from_world(cls, world: World, resolution: float = 0.05, margin: float = 0.3):
        """Rasterise ``world`` over its bounds (obstacles and start) plus ``margin``."""
        xmin, ymin, xmax, ymax = world.bounds(margin)
        x0 = np.floor(xmin / resolution) * resolution
        y0 = np.floor(ymin / resolution) * resolution
        nx = int(np.ceil((xmax - x0) / resolution))
        ny = int(np.ceil((ymax - y0) / resolution))
        xs = x0 + (np.arange(nx) + 0.5) * resolution
        ys = y0 + (np.arange(ny) + 0.5) * resolution
        gx, gy = np.meshgrid(xs, ys)
        visible = [ob for ob in world.obstacles if ob.visible]
        sdf_all = min_signed_distance(world.obstacles, gx, gy)
        sdf_visible = min_signed_distance(visible, gx, gy)
        blocked_all = obstacle_cells(world.obstacles, x0, y0, resolution, (ny, nx))
        blocked_visible = obstacle_cells(visible, x0, y0, resolution, (ny, nx))
        return cls(
            world,
            resolution,
            float(x0),
            float(y0),
            sdf_all,
            sdf_visible,
            blocked_all,
            blocked_visible,
        )

    @property
    def shape(self) -> tuple[int, int]:
        return self.sdf_all.shape

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """Row and column of the cell containing a world point."""
        return int((y - self.y0) // self.resolution), int((x - self.x0) // self.resolution)

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """World x and y of every cell centre, each of :attr:`shape`."""
        ny, nx = self.shape
        xs = self.x0 + (np.arange(nx) + 0.5) * self.resolution
        ys = self.y0 + (np.arange(ny) + 0.5) * self.resolution
        return np.meshgrid(xs, ys)

    def free(self) -> np.ndarray:
        """Cells that no obstacle (of any height) touches."""
        return ~self.blocked_all

    def connected_to_start(self, mask: np.ndarray) -> np.ndarray:
        """The 8-connected component of ``mask`` containing the start cell.

        For conservative masks, 8-connectivity cannot leak through a wall: two free
        cells touching only at a corner share that corner point, which no obstacle
        touches.
        """
        seed = self._seed_cell(mask)
        if seed is None:
            return np.zeros_like(mask, dtype=bool)
        labels, _ = ndimage.label(mask, structure=EIGHT_CONNECTED)
        return labels == labels[seed]

    def _seed_cell(self, mask: np.ndarray, reach: int = 2) -> tuple[int, int] | None:
        """The start cell if in ``mask``, else the ``mask`` cell nearest the start point
        within ``reach`` cells: a start a few mm from an obstacle is legal, while its
        cell's centre may be a little nearer to it."""
        s = self.world.start
        i, j = self.cell_of(s.x, s.y)
        h, w = mask.shape
        if 0 <= i < h and 0 <= j < w and mask[i, j]:
            return i, j
        i0, j0 = max(i - reach, 0), max(j - reach, 0)
        rows, cols = np.nonzero(mask[i0: max(i + reach + 1, 0), j0: max(j + reach + 1, 0)])
        if len(rows) == 0:
            return None
        rows, cols = rows + i0, cols + j0
        cx = self.x0 + (cols + 0.5) * self.resolution
        cy = self.y0 + (rows + 0.5) * self.resolution
        k = int(np.argmin(np.hypot(cx - s.x, cy - s.y)))
        return int(rows[k]), int(cols[k])

    def reachable(self, radius: float) -> np.ndarray:
        """Cells where the centre of a disk of ``radius`` can be, connected to the start.

        A cell qualifies when the disk centred on its centre is clear of every
        obstacle and the cell itself is free.
        """
        return self.connected_to_start((self.sdf_all > radius) & self.free())

    def interior_free(self) -> np.ndarray:
        """Free cells connected (as a point) to the start: the arena's free interior."""
        return self.connected_to_start(self.free())

    def enclosed(self) -> bool:
        """Whether the obstacles close off the start: its free interior stays off the edge.

        True also when the start cell is not free (there is no interior to leak).
        """
        inner = self.interior_free()
        return not (inner[0].any() or inner[-1].any() or inner[:, 0].any() or inner[:, -1].any())


def obstacle_cells(
    obstacles: tuple[Obstacle, ...] | list[Obstacle],
    x0: float,
    y0: float,
    resolution: float,
    shape: tuple[int, int],
) -> np.ndarray:
    """Boolean mask of the grid cells touched by any of ``obstacles``.

    See :func:`~turtlescout.world.shapes.touched_cells` for the grid convention.
    """
    mask = np.zeros(shape, dtype=bool)
    for ob in obstacles:
        rows, cols, touched = touched_cells(ob, x0, y0, resolution, shape)
        mask[rows, cols] |= touched
    return mask
