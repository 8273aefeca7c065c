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
    unknown = data == OccupancyGrid.UNKNOWN
    # Unknown cells count only within beyond_known of the known map's bounding box.
    i0, i1, j0, j1 = 0, h, 0, w
    known_row = (~unknown).any(axis=1)
    if known_row.any():
        known_col = (~unknown).any(axis=0)
        m = int(beyond_known / res)
        r_lo, r_hi = int(known_row.argmax()), h - 1 - int(known_row[::-1].argmax())
        c_lo, c_hi = int(known_col.argmax()), w - 1 - int(known_col[::-1].argmax())
        i0, i1 = max(r_lo - m, 0), min(r_hi + m + 1, h)
        j0, j1 = max(c_lo - m, 0), min(c_hi + m + 1, w)
    row = np.clip(np.floor((np.asarray(y, dtype=float) - grid.origin_y) / res).astype(np.intp),
                  -pad, h - 1)
    col = np.clip(np.floor((np.asarray(x, dtype=float) - grid.origin_x) / res).astype(np.intp),
                  -pad, w - 1)
    # The lookup table covers the rectangle of the counted cells and the positions, and
    # a margin of `edge` cells, where a ray's first sample outside it lands. Outside
    # it nothing counts, and a ray never comes back into a rectangle it has left, so
    # there everything may block; rays stop at their first blocking sample.
    counted = i0 < i1 and j0 < j1
    rows = [*row.tolist(), *((i0, i1 - 1) if counted else ())] or [0]
    cols = [*col.tolist(), *((j0, j1 - 1) if counted else ())] or [0]
    ra, rb, ca, cb = min(rows), max(rows) + 1, min(cols), max(cols) + 1
    edge = int(math.ceil(step / res)) + 2
    stride = cb - ca + 2 * edge
    offsets, area = _ray_plan(n_rays, step, max_range, res, stride, min_range)
    # Bit 0: blocks, bit 1: counts. Beyond the grid everything blocks.
    code = np.ones((rb - ra + 2 * edge, stride), dtype=np.uint8)
    gi0, gi1, gj0, gj1 = max(ra, 0), min(rb, h), max(ca, 0), min(cb, w)
    if gi0 < gi1 and gj0 < gj1:
        # Occupied cells dilated by one cell (3x3, outside the grid is free), as a
        # separable OR of shifted copies, over the table's part of the grid.
        si0, sj0 = max(gi0 - 1, 0), max(gj0 - 1, 0)
        occ = data[si0:min(gi1 + 1, h), sj0:min(gj1 + 1, w)] == OccupancyGrid.OCCUPIED
        rows_or = occ.copy()
        rows_or[:, 1:] |= occ[:, :-1]
        rows_or[:, :-1] |= occ[:, 1:]
        dilated = rows_or.copy()
        dilated[1:, :] |= rows_or[:-1, :]
        dilated[:-1, :] |= rows_or[1:, :]
        inner = code[gi0 - ra + edge:gi1 - ra + edge, gj0 - ca + edge:gj1 - ca + edge]
        inner[...] = dilated[gi0 - si0:gi1 - si0, gj0 - sj0:gj1 - sj0]
        if counted:
            code[i0 - ra + edge:i1 - ra + edge, j0 - ca + edge:j1 - ca + edge] |= (
                unknown[i0:i1, j0:j1].view(np.uint8) << 1)
    base = (row - ra + edge) * stride + (col - ca + edge)
    table = code.ravel()
    out = np.empty((len(base), n_rays))
    seen = np.zeros((_CHUNK, *offsets.shape))
    marked = np.empty(seen.size, dtype=np.intp)
    flat_seen = seen.reshape(-1)
    for s in range(0, len(base), _CHUNK):
        # The sum over samples is numpy's matmul, in chunks as before, so that the gains
        # stay bit for bit what they were (the viewpoints' ties hang on them).
        k = len(base[s:s + _CHUNK])
        n = _mark_seen(table, base[s:s + k], offsets, flat_seen, marked)
        out[s:s + k] = seen[:k] @ area
        flat_seen[marked[:n]] = 0.0
    return out


@numba.njit(cache=True)
def _mark_seen(table, base, offsets, seen, marked):  # pragma: no cover - compiled
    """Set ``seen[k, ray, f]`` (flat, all zero before) to 1 where sample ``f`` of ``ray``
    from cell ``base[k]`` lies before the ray's first blocking sample (bit 0 of
    ``table``) and counts (bit 1); the flat indices set go to ``marked``, and their
    number is returned. The last sample of every ray is a sentinel, never seen."""
    n_rays, samples = offsets.shape
    n = 0
    for k in range(base.shape[0]):
        for ray in range(n_rays):
            row = (k * n_rays + ray) * samples
            for f in range(samples - 1):
                c = table[base[k] + offsets[ray, f]]
                if c & 1:
                    break
                if c & 2:
                    seen[row + f] = 1.0
                    marked[n] = row + f
                    n += 1
    return n


def fov_gains(gains: np.ndarray, fov: float) -> np.ndarray:
    """Gain when facing each ray's bearing with a field of view ``fov`` (rad, the
    scan's; a circular sum)."""
    n = gains.shape[1]
    half = max(0, int(round(0.5 * fov / (2 * math.pi / n))))
    padded = np.concatenate([gains[:, n - half:], gains, gains[:, :half]], axis=1)
    csum = np.concatenate([np.zeros((gains.shape[0], 1)), np.cumsum(padded, axis=1)], axis=1)
    return csum[:, 2 * half + 1:] - csum[:, : n]
