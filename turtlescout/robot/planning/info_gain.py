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
from functools import lru_cache

import numpy as np
from scipy import ndimage

from turtlescout import turtlebot2 as tb
from turtlescout.msgs import OccupancyGrid


@lru_cache(maxsize=8)
def _ray_table(n_rays: int, step: float, max_range: float, res: float):
    """Cell offsets (rows, cols) of every ray sample, and each sample's range."""
    theta = np.arange(n_rays) * (2 * math.pi / n_rays)
    r = np.arange(step, max_range + 1e-9, step)
    dx = np.cos(theta)[:, None] * r[None, :]
    dy = np.sin(theta)[:, None] * r[None, :]
    return np.round(dy / res).astype(np.intp), np.round(dx / res).astype(np.intp), r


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

    Returns an array (K, n_rays); ray k points at bearing ``2π k / n_rays``. Rays are
    sampled every ``step`` from the centre of each position's cell.
    """
    res = grid.resolution
    dr, dc, r = _ray_table(n_rays, step, max_range, res)
    pad = int(math.ceil(max_range / res)) + 1
    data = grid.data
    h, w = data.shape
    # Padded lookup tables: beyond the grid everything blocks and nothing counts.
    wall = np.ones((h + 2 * pad, w + 2 * pad), dtype=bool)
    wall[pad:-pad, pad:-pad] = ndimage.binary_dilation(
        data == OccupancyGrid.OCCUPIED, np.ones((3, 3), bool)
    )
    countable = np.zeros_like(wall)
    unknown = data == OccupancyGrid.UNKNOWN
    known_rows, known_cols = np.nonzero(~unknown)
    if len(known_rows):
        m = int(beyond_known / res)
        i0, i1 = max(known_rows.min() - m, 0), min(known_rows.max() + m + 1, h)
        j0, j1 = max(known_cols.min() - m, 0), min(known_cols.max() + m + 1, w)
        if i0 < i1 and j0 < j1:
            countable[pad + i0: pad + i1, pad + j0: pad + j1] = unknown[i0:i1, j0:j1]
    else:
        countable[pad:-pad, pad:-pad] = unknown
    row = np.floor((np.asarray(y, dtype=float) - grid.origin_y) / res).astype(np.intp) + pad
    col = np.floor((np.asarray(x, dtype=float) - grid.origin_x) / res).astype(np.intp) + pad
    row = np.clip(row, 0, h + 2 * pad - 1 - pad)
    col = np.clip(col, 0, w + 2 * pad - 1 - pad)
    stride = w + 2 * pad
    # Each ray ends in a sentinel sample at flat index 0, a padding cell that blocks.
    offsets = np.concatenate([dr * stride + dc, np.full((n_rays, 1), -1)], axis=1)
    flat = (row * stride + col)[:, None, None] + offsets[None, :, :]
    flat[:, :, -1] = 0
    blocked = wall.ravel()[flat]
    first = blocked.argmax(axis=2)  # the first blocked sample along each ray
    before = np.arange(len(r) + 1)[None, None, :] < first[:, :, None]
    area = np.append(r * step * (2 * math.pi / n_rays) * (r >= min_range), 0.0)
    seen = countable.ravel()[flat] & before
    return seen @ area


def fov_gains(gains: np.ndarray, fov: float = tb.SCAN_ANGLE_MAX - tb.SCAN_ANGLE_MIN):
    """Gain when facing each ray's bearing with a field of view ``fov`` (circular sum)."""
    n = gains.shape[1]
    half = max(0, int(round(0.5 * fov / (2 * math.pi / n))))
    padded = np.concatenate([gains[:, n - half:], gains, gains[:, :half]], axis=1)
    csum = np.concatenate([np.zeros((gains.shape[0], 1)), np.cumsum(padded, axis=1)], axis=1)
    return csum[:, 2 * half + 1:] - csum[:, : n]
