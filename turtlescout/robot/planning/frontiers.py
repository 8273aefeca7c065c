"""Frontiers: known-free cells next to unknown ones, clustered (robot map only)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from turtlescout.msgs import OccupancyGrid

FOUR_NEIGHBOURS = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)
EIGHT = np.ones((3, 3), dtype=bool)


@dataclass(frozen=True)
class Frontier:
    """A cluster of frontier cells: ``rows``/``cols`` in the grid, centroid in metres."""

    rows: np.ndarray
    cols: np.ndarray
    x: float
    y: float

    @property
    def size(self) -> int:
        return len(self.rows)


def frontier_mask(data: np.ndarray) -> np.ndarray:
    """Free cells with an unknown 4-neighbour."""
    unknown = data == OccupancyGrid.UNKNOWN
    near_unknown = ndimage.binary_dilation(unknown, structure=FOUR_NEIGHBOURS)
    return (data == OccupancyGrid.FREE) & near_unknown


MIN_CLUSTER_CELLS = 3  # smaller clusters are noise: a lone free cell, a beam's stray end


def frontier_clusters(data: np.ndarray, min_size: int = MIN_CLUSTER_CELLS) -> np.ndarray:
    """Mask of the frontier cells in 8-connected clusters of at least ``min_size`` cells."""
    labels, n = ndimage.label(frontier_mask(data), structure=EIGHT)
    if n == 0:
        return np.zeros(data.shape, dtype=bool)
    sizes = np.bincount(labels.ravel())
    big = sizes >= min_size
    big[0] = False
    return big[labels]


def find_frontiers(grid: OccupancyGrid, min_size: int = MIN_CLUSTER_CELLS) -> list[Frontier]:
    """8-connected frontier clusters of at least ``min_size`` cells, largest first."""
    labels, n = ndimage.label(frontier_mask(grid.data), structure=EIGHT)
    if n == 0:
        return []
    rows, cols = np.nonzero(labels)
    lab = labels[rows, cols]
    order = np.argsort(lab, kind="stable")
    rows, cols, lab = rows[order], cols[order], lab[order]
    splits = np.flatnonzero(np.diff(lab)) + 1
    res = grid.resolution
    out = []
    for r, c in zip(np.split(rows, splits), np.split(cols, splits), strict=True):
        if len(r) >= min_size:
            out.append(Frontier(r, c, grid.origin_x + (c.mean() + 0.5) * res,
                                grid.origin_y + (r.mean() + 0.5) * res))
    return sorted(out, key=lambda f: -f.size)
