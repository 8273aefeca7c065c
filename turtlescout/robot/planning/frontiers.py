"""Frontiers: known-free cells next to unknown ones, clustered (robot map only)."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from turtlescout.msgs import OccupancyGrid

FOUR_NEIGHBOURS = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)
EIGHT = np.ones((3, 3), dtype=bool)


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
