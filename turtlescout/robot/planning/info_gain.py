"""Expected information gain of viewpoints: unknown area the depth scan would reveal.

Rays are cast on the robot's current map from each candidate position; a ray stops at
the first occupied cell and counts the unknown area it crosses between the scan's
minimum and maximum range (optimistic: unknown cells are assumed to let it through).
Each sample at range r stands for the area ``r * dr * dtheta``. Occupied cells are
dilated by one cell for blocking, so rays cannot slip through one-cell holes in a
mapped wall and "see" the unknown space behind it. Unknown cells farther than
``beyond_known`` outside the bounding box of the known map are not counted: in an
enclosed arena they are mostly the far side of walls not yet seen.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from turtlescout import turtlebot2 as tb
from turtlescout.msgs import OccupancyGrid


def ray_gains(
    grid: OccupancyGrid,
    x: np.ndarray,
    y: np.ndarray,
    n_rays: int = 72,
    step: float = 0.1,
    min_range: float = tb.SCAN_RANGE_MIN,
    max_range: float = tb.SCAN_RANGE_MAX,
    beyond_known: float = 1.0,
) -> np.ndarray:
    """Unknown area (m²) revealed along each of ``n_rays`` bearings from each position.

    Returns an array (K, n_rays); ray k points at bearing ``2π k / n_rays``.
    """
    x = np.asarray(x, dtype=float).reshape(-1, 1, 1)
    y = np.asarray(y, dtype=float).reshape(-1, 1, 1)
    theta = np.arange(n_rays) * (2 * math.pi / n_rays)
    r = np.arange(step, max_range + 1e-9, step)
    px = x + np.cos(theta)[None, :, None] * r[None, None, :]
    py = y + np.sin(theta)[None, :, None] * r[None, None, :]
    res = grid.resolution
    col = np.floor((px - grid.origin_x) / res).astype(np.intp)
    row = np.floor((py - grid.origin_y) / res).astype(np.intp)
    h, w = grid.data.shape
    inside = (row >= 0) & (row < h) & (col >= 0) & (col < w)
    wall = ndimage.binary_dilation(grid.data == OccupancyGrid.OCCUPIED, np.ones((3, 3), bool))
    hit = np.ones(px.shape, dtype=bool)
    hit[inside] = wall[row[inside], col[inside]]
    known_rows, known_cols = np.nonzero(grid.data != OccupancyGrid.UNKNOWN)
    if len(known_rows):
        m = int(beyond_known / res)
        inside &= (row >= known_rows.min() - m) & (row <= known_rows.max() + m)
        inside &= (col >= known_cols.min() - m) & (col <= known_cols.max() + m)
    unknown = np.zeros(px.shape, dtype=bool)
    unknown[inside] = grid.data[row[inside], col[inside]] == OccupancyGrid.UNKNOWN
    blocked = np.maximum.accumulate(hit, axis=2)
    unknown &= ~blocked & (r >= min_range)
    area = r * step * (2 * math.pi / n_rays)
    return (unknown * area).sum(axis=2)


def fov_gains(gains: np.ndarray, fov: float = tb.SCAN_ANGLE_MAX - tb.SCAN_ANGLE_MIN):
    """Gain when facing each ray's bearing with a field of view ``fov`` (circular sum)."""
    n = gains.shape[1]
    half = max(0, int(round(0.5 * fov / (2 * math.pi / n))))
    padded = np.concatenate([gains[:, n - half:], gains, gains[:, :half]], axis=1)
    csum = np.concatenate([np.zeros((gains.shape[0], 1)), np.cumsum(padded, axis=1)], axis=1)
    return csum[:, 2 * half + 1:] - csum[:, : n]
