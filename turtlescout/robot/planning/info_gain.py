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

import numba
import numpy as np

from turtlescout.msgs import OccupancyGrid


@lru_cache(maxsize=8)
def _ray_table(n_rays: int, step: float, max_range: float, res: float):
    """Cell offsets (rows, cols) of every ray sample, and each sample's range."""
    theta = np.arange(n_rays) * (2 * math.pi / n_rays)
    r = np.arange(step, max_range + 1e-9, step)
    dx = np.cos(theta)[:, None] * r[None, :]
    dy = np.sin(theta)[:, None] * r[None, :]
    return np.round(dy / res).astype(np.intp), np.round(dx / res).astype(np.intp), r


@lru_cache(maxsize=8)
def _ray_plan(n_rays: int, step: float, max_range: float, res: float, stride: int,
              min_range: float):
    """Per-call invariants of ``ray_gains`` for a padded grid row length ``stride``:
    the flat offsets of every ray sample plus a trailing sentinel (n_rays, S+1), and the
    area of each sample (S+1,)."""
    dr, dc, r = _ray_table(n_rays, step, max_range, res)
    offsets = np.concatenate([dr * stride + dc, np.full((n_rays, 1), -1)], axis=1)
    area = np.append(r * step * (2 * math.pi / n_rays) * (r >= min_range), 0.0)
    for a in (offsets, area):
        a.flags.writeable = False
    return offsets, area


_CHUNK = 8  # positions per matmul


def ray_gains(
    grid: OccupancyGrid,
    x: np.ndarray,
    y: np.ndarray,
    *,
    min_range: float,
    max_range: float,
    n_rays: int = 72,
    step: float = 0.1,
    beyond_known: float = 1.0,
) -> np.ndarray:
    """Unknown area (m²) revealed along each of ``n_rays`` bearings from each position.

    Returns an array (K, n_rays); ray k points at bearing ``2π k / n_rays``. Rays are
    sampled every ``step`` from the centre of each position's cell; the area counts
    between ``min_range`` and ``max_range``, the scan's (m).
    """
    res = grid.resolution
    pad = int(math.ceil(max_range / res)) + 1
    data = grid.data
    h, w = data.shape
    stride = w + 2 * pad
    offsets, area = _ray_plan(n_rays, step, max_range, res, stride, min_range)
    # One padded lookup table, bit 0: blocks, bit 1: counts. Beyond the grid everything
    # blocks and nothing counts.
    code = np.ones((h + 2 * pad, w + 2 * pad), dtype=np.uint8)
    inner = code[pad:-pad, pad:-pad]
    # Occupied cells dilated by one cell (3x3, outside the grid is free), as a
    # separable OR of shifted copies.
    occ = data == OccupancyGrid.OCCUPIED
    rows_or = occ.copy()
    rows_or[:, 1:] |= occ[:, :-1]
    rows_or[:, :-1] |= occ[:, 1:]
    inner[...] = rows_or
    inner[1:, :] |= rows_or[:-1, :]
    inner[:-1, :] |= rows_or[1:, :]
    unknown = data == OccupancyGrid.UNKNOWN
    known_row = (~unknown).any(axis=1)
    if known_row.any():
        known_col = (~unknown).any(axis=0)
        m = int(beyond_known / res)
        r_lo, r_hi = int(known_row.argmax()), h - 1 - int(known_row[::-1].argmax())
        c_lo, c_hi = int(known_col.argmax()), w - 1 - int(known_col[::-1].argmax())
        i0, i1 = max(r_lo - m, 0), min(r_hi + m + 1, h)
        j0, j1 = max(c_lo - m, 0), min(c_hi + m + 1, w)
        if i0 < i1 and j0 < j1:
            inner[i0:i1, j0:j1] |= unknown[i0:i1, j0:j1].view(np.uint8) << 1
    else:
        inner |= unknown.view(np.uint8) << 1
    row = np.floor((np.asarray(y, dtype=float) - grid.origin_y) / res).astype(np.intp) + pad
    col = np.floor((np.asarray(x, dtype=float) - grid.origin_x) / res).astype(np.intp) + pad
    row = np.clip(row, 0, h + 2 * pad - 1 - pad)
    col = np.clip(col, 0, w + 2 * pad - 1 - pad)
    base = row * stride + col
    table = code.ravel()
    out = np.empty((len(base), n_rays))
    seen = np.empty((_CHUNK, *offsets.shape))
    for s in range(0, len(base), _CHUNK):
        # The sum over samples is numpy's matmul, in chunks as before, so that the gains
        # stay bit for bit what they were (the viewpoints' ties hang on them).
        k = len(base[s:s + _CHUNK])
        _mark_seen(table, base[s:s + k], offsets, seen[:k])
        out[s:s + k] = seen[:k] @ area
    return out


@numba.njit(cache=True)
def _mark_seen(table, base, offsets, seen):  # pragma: no cover - compiled
    """``seen[k, ray, f] = 1`` where sample ``f`` of ``ray`` from cell ``base[k]`` lies
    before the ray's first blocking sample (bit 0 of ``table``) and counts (bit 1), else
    0. The last sample of every ray is a sentinel, never seen."""
    for k in range(base.shape[0]):
        for ray in range(offsets.shape[0]):
            blocked = False
            for f in range(offsets.shape[1] - 1):
                c = 1 if blocked else table[base[k] + offsets[ray, f]]
                blocked = (c & 1) != 0
                seen[k, ray, f] = 1.0 if (c & 3) == 2 else 0.0
            seen[k, ray, offsets.shape[1] - 1] = 0.0


def fov_gains(gains: np.ndarray, fov: float) -> np.ndarray:
    """Gain when facing each ray's bearing with a field of view ``fov`` (rad, the
    scan's; a circular sum)."""
    n = gains.shape[1]
    half = max(0, int(round(0.5 * fov / (2 * math.pi / n))))
    padded = np.concatenate([gains[:, n - half:], gains, gains[:, :half]], axis=1)
    csum = np.concatenate([np.zeros((gains.shape[0], 1)), np.cumsum(padded, axis=1)], axis=1)
    return csum[:, 2 * half + 1:] - csum[:, : n]
