"""The scan matcher's field: for every cell, the nearest surface point around it.

GMapping scores a scan endpoint by searching the ``kernelSize`` neighbourhood of its
cell for the occupied cell whose mean hit point is nearest (``ScanMatcher::score``).
This module precomputes that search into the map, per particle and per cell: the
surface point nearest the cell's centre among the hit points recorded within
``kernel_size`` cells of it. Looking an endpoint up is then one cell read, and the
distance from the endpoint to that point is exact below the cell size.

Channel ``near`` of the :class:`~.tiles.TileStore` holds, per cell, ``(qx, qy, c)``:
the point relative to the cell's corner (in cells) and its closeness to the cell's
centre ``c = 1 / (1 + d²)`` (``d`` in cells; 0 for "no point").

Hit points are recorded ("stamped") by the filter when a cell becomes occupied and
whenever its hit count reaches a power of two, so the recorded points follow the
surface at a logarithmic cost. When a cell stops being occupied, the cells around
it are recomputed from the points of the occupied cells that remain.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from turtlescout.robot.mapping.tiles import TileStore

CHANNEL = "near"
CHANNEL_SPEC = (np.float32, (3,))


class NearestPointField:
    """The nearest-point field of every grid of a :class:`TileStore`.

    Parameters
    ----------
    store : TileStore
        Holds the channel :data:`CHANNEL` (see :data:`CHANNEL_SPEC`).
    origin, resolution : float
        Corner of cell ``(0, 0)`` (both axes, m) and cell size (m).
    kernel_size : int
        A point is recorded in the cells within this many cells (Chebyshev) of its own.
    observed : str
        Name of a channel that is non-zero in every cell the scan has observed (the
        visit counts), for :meth:`observed_cells`.
    """

    def __init__(self, store: TileStore, origin: float, resolution: float, kernel_size: int,
                 observed: str):
        self.store = store
        self.observed = observed
        self.origin, self.resolution = origin, resolution
        self.n = store.tiles_y * store.tile
        r = np.arange(-kernel_size, kernel_size + 1)
        self.di, self.dj = (a.ravel() for a in np.meshgrid(r, r, indexing="ij"))

    def to_cells(self, x, y):
        """Continuous cell coordinates of map points: cell ``(i, j)`` spans
        ``[j, j + 1) x [i, i + 1)``."""
        inv = 1.0 / self.resolution
        return (x - self.origin) * inv, (y - self.origin) * inv

    def well_inside(self, u: np.ndarray, v: np.ndarray, margin: float) -> bool:
        """Whether all points (cell coordinates) lie ``margin`` cells inside the map."""
        hi = self.n - margin
        return bool(u.min() >= margin and v.min() >= margin and u.max() < hi and v.max() < hi)

    def _around(self, g, row, col):
        """Every kernel neighbour of each cell: ``(m, k)`` grids, rows and columns."""
        rows = np.clip(row[:, None] + self.di, 0, self.n - 1)
        cols = np.clip(col[:, None] + self.dj, 0, self.n - 1)
        return np.broadcast_to(g[:, None], rows.shape), rows, cols

    def lookup_cells(self, g, u, v, safe: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Squared distance (cells²) from points ``(u, v)`` (cell coordinates) of grids
        ``g`` (broadcast) to the nearest recorded surface point, and whether there is
        one. ``safe=False`` skips the checks for points off the map: only for points
        known to be on it (:meth:`well_inside`)."""
        st = self.store
        shape = np.broadcast_shapes(np.shape(g), np.shape(u), np.shape(v))
        if np.shape(u) != shape or np.shape(v) != shape:  # so that all below is in place
            u, v = np.broadcast_to(u, shape), np.broadcast_to(v, shape)
        if safe:
            inside = (u >= 0) & (u < self.n) & (v >= 0) & (v < self.n)
            col = np.clip(u, 0, self.n - 1).astype(np.intp)
            row = np.clip(v, 0, self.n - 1).astype(np.intp)
        else:
            col, row = u.astype(np.intp), v.astype(np.intp)
        sh = st.shift
        # key = (g * tiles_y + (row >> shift)) * tiles_x + (col >> shift), in place
        key = row >> sh
        key *= st.tiles_x
        key += col >> sh
        key += g * (st.tiles_y * st.tiles_x)
        slot = st.table.reshape(-1).take(key)
        m = st.tile - 1
        # flat = (slot << 2 shift) | ((row & m) << shift) | (col & m), in place
        flat = row & m
        flat <<= sh
        flat |= col & m
        flat |= slot << (2 * sh)
        q = st.cells(CHANNEL).take(flat, axis=0)
        dx = u - col
        dx -= q[..., 0]
        dy = v - row
        dy -= q[..., 1]
        found = q[..., 2] > 0
        if safe:
            found &= inside
        dx *= dx
        dy *= dy
        dx += dy
        return dx, found

    def observed_cells(self, g, u, v) -> np.ndarray:
        """Whether the cells holding points ``(u, v)`` (cell coordinates) of grids
        ``g`` have ever been observed."""
        inside = (u >= 0) & (u < self.n) & (v >= 0) & (v < self.n)
        col = np.clip(u, 0, self.n - 1).astype(np.intp)
        row = np.clip(v, 0, self.n - 1).astype(np.intp)
        return inside & (self.store.cells(self.observed)[self.store.flat_index(g, row, col)] > 0)

    def stamp(self, g: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
        """Record surface points ``(x, y)`` (m) of grids ``g`` in the cells around them."""
        u, v = self.to_cells(x, y)
        gg, rows, cols = self._around(g, np.floor(v).astype(np.intp),
                                      np.floor(u).astype(np.intp))
        self.store.make_private(self.store.tile_keys(gg, rows, cols).ravel())
        flat = self.store.flat_index(gg, rows, cols).ravel()
        qx = (u[:, None] - cols).ravel().astype(np.float32)
        qy = (v[:, None] - rows).ravel().astype(np.float32)
        close = (1.0 / (1.0 + (qx - 0.5) ** 2 + (qy - 0.5) ** 2)).astype(np.float32)
        near = self.store.cells(CHANNEL)
        np.maximum.at(near[:, 2], flat, close)
        win = near[flat, 2] == close  # the nearest point of each cell (ties: any)
        near[flat[win], 0] = qx[win]
        near[flat[win], 1] = qy[win]

    def forget(
        self,
        g: np.ndarray,
        row: np.ndarray,
        col: np.ndarray,
        occupied: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray],
    ) -> None:
        """Recompute the cells around cells ``(row, col)`` of grids ``g`` that are no
        longer occupied, from the points of the occupied cells around them.

        ``occupied(g, rows, cols)`` tells which cells are occupied now.
        """
        n = self.n
        key = np.unique((g * n + row) * n + col)
        gg, rows, cols = self._around(*self._unkey(key))
        key = np.unique((gg * n + rows) * n + cols)  # the affected cells, once each
        ag, ar, ac = self._unkey(key)
        self.store.make_private(self.store.tile_keys(ag, ar, ac))
        sg, sr, sc = self._around(ag, ar, ac)  # their possible sources
        near = self.store.cells(CHANNEL)
        q = near[self.store.flat_index(sg, sr, sc)]
        # source points relative to the affected cell's corner, in cells
        qx = (sc - ac[:, None]) + q[..., 0]
        qy = (sr - ar[:, None]) + q[..., 1]
        d2 = (qx - 0.5) ** 2 + (qy - 0.5) ** 2
        d2 = np.where(occupied(sg, sr, sc) & (q[..., 2] > 0), d2, np.inf)
        best = np.argmin(d2, axis=1)
        i = np.arange(len(best))
        d2b = d2[i, best]
        some = np.isfinite(d2b)
        out = np.zeros((len(best), 3), dtype=np.float32)
        out[some, 0] = qx[i, best][some]
        out[some, 1] = qy[i, best][some]
        out[some, 2] = 1.0 / (1.0 + d2b[some])
        near[self.store.flat_index(ag, ar, ac)] = out

    def _unkey(self, key: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        g, rc = np.divmod(key, self.n * self.n)
        row, col = np.divmod(rc, self.n)
        return g, row, col
