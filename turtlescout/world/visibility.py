"""Which free cells the depth scan could ever see: the arena's *explorable* area.

*Explorable* means the free cells connected (8-connected, as a point) to the start
cell that the scan could see from some pose the robot disk can reach. It is computed
once per arena by casting rays at scan height (only obstacles taller than the scan
plane block them) from a set of reachable positions, up to the scan's range. A
crevice that no sensor can look into then does not count against a run.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from turtlescout.turtlebot2 import BASE_RADIUS, SCAN_RANGE_MAX
from turtlescout.world.raster import TruthRaster

# Rays are cast for this many positions at a time, and cells are tested against them
# in blocks of at most this many (position, cell) pairs: both bound the memory used.
_CAST_CHUNK = 256
_TEST_BUDGET = 1 << 20


def explorable_mask(
    raster: TruthRaster,
    *,
    robot_radius: float = BASE_RADIUS,
    scan_range: float = SCAN_RANGE_MAX,
    position_step: float = 0.25,
    n_rays: int = 360,
) -> np.ndarray:
    """Cells of ``raster`` that the scan could see from some reachable pose.

    Parameters
    ----------
    raster : TruthRaster
        Ground truth of the arena.
    robot_radius : float
        Radius (m) of the robot disk; decides where the sensor can be.
    scan_range : float
        Maximum range (m) of a beam.
    position_step : float
        Approximate spacing (m) of the sensor positions sampled from the reachable
        region (see :func:`sensor_positions`).
    n_rays : int
        Number of evenly spaced beam directions cast from every position. The robot
        can turn in place, so the whole circle counts.

    Returns
    -------
    numpy.ndarray
        Boolean array of ``raster.shape``: free cells, 8-connected to the start cell,
        seen by at least one beam.

    Notes
    -----
    A beam starts at the position (the sensor's 0.087 m offset from the base centre is
    ignored) and stops at the first cell whose centre lies inside an obstacle taller
    than the scan plane, or at ``scan_range``, or at the raster's edge. Hit distances
    are found by sphere tracing on ``raster.sdf_visible``: far from obstacles the march
    takes long steps that provably cannot enter a blocking cell, near them it takes
    half-cell steps. A cell is then seen from a position when its centre is closer than
    the hit distances of *both* beams that bracket its bearing; this fills the gaps
    between beams far from the sensor and errs on the side of "not seen" at shadow
    edges. Cells inside low obstacles are passed over by beams but are not free, so
    they never count. Obstacles thinner than a cell may not block beams, just as
    :meth:`TruthRaster.free` may not see them.
    """
    target = raster.interior_free()
    px, py = sensor_positions(raster, robot_radius=robot_radius, position_step=position_step)
    if px.size == 0 or not target.any():
        return np.zeros(raster.shape, dtype=bool)

    angles = 2.0 * math.pi * np.arange(n_rays) / n_rays
    dtheta = 2.0 * math.pi / n_rays
    cand = np.flatnonzero(target)
    cx_all, cy_all = raster.centres()
    cx, cy = cx_all.ravel()[cand], cy_all.ravel()[cand]
    seen = np.zeros(cand.size, dtype=bool)

    # Visit positions in a fixed random order so early ones are spread over the arena
    # and most cells drop out of the candidate set quickly.
    order = np.random.default_rng(0).permutation(px.size)
    for c0 in range(0, order.size, _CAST_CHUNK):
        if seen.all():
            break
        pos = order[c0 : c0 + _CAST_CHUNK]
        hits = _cast_rays(raster, px[pos], py[pos], angles, scan_range)  # (positions, rays)
        s0 = 0
        while s0 < pos.size:
            todo = np.flatnonzero(~seen)
            if todo.size == 0:
                break
            n = max(1, _TEST_BUDGET // todo.size)
            sub = slice(s0, s0 + n)
            s0 += n
            dx = cx[todo][None, :] - px[pos[sub]][:, None]
            dy = cy[todo][None, :] - py[pos[sub]][:, None]
            k0 = np.floor(np.arctan2(dy, dx) / dtheta).astype(np.intp) % n_rays
            h = hits[sub]
            rows = np.arange(h.shape[0])[:, None]
            reach = np.minimum(h[rows, k0], h[rows, (k0 + 1) % n_rays])
            seen[todo[(np.hypot(dx, dy) < reach).any(axis=0)]] = True

    mask = np.zeros(raster.shape, dtype=bool)
    mask.ravel()[cand[seen]] = True
    return mask


def explorable_area_m2(mask: np.ndarray, resolution: float) -> float:
    """Area (m²) of the cells set in ``mask``."""
    return float(np.count_nonzero(mask)) * resolution * resolution


def sensor_positions(
    raster: TruthRaster,
    *,
    robot_radius: float = BASE_RADIUS,
    position_step: float = 0.25,
) -> tuple[np.ndarray, np.ndarray]:
    """World x and y of the sensor positions used by :func:`explorable_mask`.

    The raster is tiled into square blocks of about ``position_step``. Every block that
    holds reachable cells contributes the reachable cell nearest its centre, so narrow
    corridors no lattice point falls into are still sampled; every block on the
    reachable region's boundary also contributes one boundary cell, because the robot
    can drive along walls and look into recesses from there. The start cell is always
    included.
    """
    reach = raster.reachable(robot_radius)
    if not reach.any():
        return np.empty(0), np.empty(0)
    k = max(1, round(position_step / raster.resolution))
    boundary = reach & ~ndimage.binary_erosion(reach, structure=np.ones((3, 3), bool))

    def one_per_block(mask: np.ndarray) -> np.ndarray:
        i, j = np.nonzero(mask)
        bi, bj = i // k, j // k
        # Distance (in cells) to the block centre; ties broken by index for determinism.
        off = np.hypot(i - (bi * k + 0.5 * (k - 1)), j - (bj * k + 0.5 * (k - 1)))
        block = bi * (mask.shape[1] // k + 1) + bj
        first = np.lexsort((off, block))
        _, pick = np.unique(block[first], return_index=True)
        return i[first[pick]] * mask.shape[1] + j[first[pick]]

    si, sj = raster.cell_of(raster.world.start.x, raster.world.start.y)
    flat = [one_per_block(reach), one_per_block(boundary)]
    if reach[si, sj]:
        flat.append(np.array([si * reach.shape[1] + sj]))
    cells = np.unique(np.concatenate(flat))
    cx, cy = raster.centres()
    return cx.ravel()[cells], cy.ravel()[cells]


def _cast_rays(
    raster: TruthRaster,
    px: np.ndarray,
    py: np.ndarray,
    angles: np.ndarray,
    max_range: float,
) -> np.ndarray:
    """Distance along every ray to its first blocking cell, capped at ``max_range``.

    A cell blocks when its centre lies inside a visible obstacle or it is off the
    raster. Returns an array of shape ``(len(px), len(angles))``.
    """
    res = raster.resolution
    sdf = raster.sdf_visible
    ny, nx = sdf.shape
    flat_sdf = sdf.ravel()
    n_pos, n_ang = px.size, angles.size

    hit = np.full(n_pos * n_ang, max_range)
    # Active rays, compacted as they finish.
    ids = np.arange(n_pos * n_ang)
    ox = np.repeat(px, n_ang)
    oy = np.repeat(py, n_ang)
    ux = np.tile(np.cos(angles), n_pos)
    uy = np.tile(np.sin(angles), n_pos)
    t = np.zeros(ids.size)
    # Every point within res/sqrt(2) of a cell centre may lie in that cell, so a step of
    # (sdf at the cell centre - sqrt(2) res) keeps the whole segment out of blocking cells.
    margin = math.sqrt(2.0) * res
    min_step = 0.5 * res
    while ids.size:
        x = ox + t * ux
        y = oy + t * uy
        j = np.floor((x - raster.x0) / res).astype(np.intp)
        i = np.floor((y - raster.y0) / res).astype(np.intp)
        inside = (i >= 0) & (i < ny) & (j >= 0) & (j < nx)
        s = np.full(ids.size, -np.inf)
        s[inside] = flat_sdf[i[inside] * nx + j[inside]]
        blocked = s <= 0.0
        hit[ids[blocked]] = t[blocked]
        keep = ~blocked & (t < max_range)
        t = np.minimum(t + np.maximum(s - margin, min_step), max_range)
        ids, ox, oy, ux, uy, t = (a[keep] for a in (ids, ox, oy, ux, uy, t))
    return hit.reshape(n_pos, n_ang)
