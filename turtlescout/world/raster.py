"""Ground-truth rasters of an arena: obstacle distance field and reachable space."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from turtlescout.world.geometry import min_signed_distance
from turtlescout.world.model import World

EIGHT_CONNECTED = np.ones((3, 3), dtype=bool)


@dataclass
class TruthRaster:
    """A world-aligned grid over the arena.

    Cell ``[i, j]`` has its centre at ``(x0 + (j + 0.5) * res, y0 + (i + 0.5) * res)``:
    rows go along y, columns along x.

    Attributes
    ----------
    sdf_all, sdf_visible : signed distance (m) from each cell centre to the
        nearest obstacle of any height / taller than the scan plane.
    """

    world: World
    resolution: float
    x0: float
    y0: float
    sdf_all: np.ndarray
    sdf_visible: np.ndarray

    @classmethod
    def from_world(cls, world: World, resolution: float = 0.05, margin: float = 0.3):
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
        return cls(world, resolution, float(x0), float(y0), sdf_all, sdf_visible)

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
        """Cells whose centre lies outside every obstacle."""
        return self.sdf_all > 0.0

    def connected_to_start(self, mask: np.ndarray) -> np.ndarray:
        """The 8-connected component of ``mask`` containing the start cell."""
        i, j = self.cell_of(self.world.start.x, self.world.start.y)
        if not (0 <= i < mask.shape[0] and 0 <= j < mask.shape[1]) or not mask[i, j]:
            return np.zeros_like(mask, dtype=bool)
        labels, _ = ndimage.label(mask, structure=EIGHT_CONNECTED)
        return labels == labels[i, j]

    def reachable(self, radius: float) -> np.ndarray:
        """Cells where the centre of a disk of ``radius`` can be, connected to the start."""
        return self.connected_to_start(self.sdf_all > radius)

    def interior_free(self) -> np.ndarray:
        """Free cells connected (as a point) to the start: the arena's free interior."""
        return self.connected_to_start(self.free())
