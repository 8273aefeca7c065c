"""Olson's real-time correlative scan matcher, as Karto and slam_toolbox run it.

A scan is scored at a candidate base pose by placing its endpoints there and reading
a smeared occupancy grid of the reference points (:class:`ResponseGrid`)::

    response(x, y, θ) = Σ_p grid[cell(R(θ) p + (x, y))] / (100 N)     # Karto's, in [0, 1]

with the grid's cells in Karto's integer levels 0..100. Karto's ``ScanMatcher::MatchScan``
searches a lattice of candidates around the prior (the odometry's pose) in two stages:

* **coarse**: translations every 2 cells within ``±search_half_width``, angles every
  ``coarse_angle_resolution`` within ``±coarse_angle_half_width``; if nothing at all
  scores (response 0) and ``use_response_expansion`` is set, the angle window widens by
  20° and the search runs again, up to three times;
* **fine** (``refine``): translations ``-1, 0, +1`` cells and angles every
  ``fine_angle_resolution`` within ``±coarse_angle_resolution / 2``, around the coarse
  result.

Each candidate's response is multiplied by Karto's odometry penalties (``penalize``)::

    distance_penalty = max(1 - 0.2 d² / distance_variance_penalty², minimum_distance_penalty)
    angle_penalty    = max(1 - 0.2 δ² / angle_variance_penalty², minimum_angle_penalty)

``d`` the candidate's distance from the prior, ``δ`` its heading offset (the parameters
are slam_toolbox's, which Karto's setters square). The best candidate wins; candidates
that tie with it (within 1e-6) are averaged. The covariance is Karto's: the x-y block
is the response-weighted spread of the coarse translations whose best response over
angles is within 0.1 of the best (``ComputePositionalCovariance``, divided by the best
response, floored at a tenth of a step squared); the heading variance is the same spread
of the fine angles at the best translation (``ComputeAngularCovariance``), or four
coarse steps squared without a fine stage.

Speed: the translation search is exact but cheap. Per angle the points are rotated once
and put into cells, ``c_p = floor((R p + centre - origin) / res)``; a translation by
``k`` cells is then the integer shift ``c_p + k``, identical to placing the point there
(a brute-force search at the lattice resolution). The coarse lattice is searched by
branch and bound over blocks of ``BLOCK x BLOCK`` translations, Olson's multi-resolution
search: a max-pooled copy of the grid bounds every block's response from above, and a
block is scored exactly only if its bound (times its best penalty) could reach the band
of 0.1 below the best response. Every candidate that the result or the covariance reads
is thus scored exactly, and the result is that of the exhaustive search.

Differences from Karto, all deliberate:

* both stages penalise the offset from the **prior** (Karto's fine stage penalises the
  offset from the coarse result, which barely penalises anything);
* the smear kernel is not clipped to the grid's region of interest, and a point's cell is
  ``floor`` of its exact position (Karto rounds the rotated point and the translation
  separately);
* points are rotated about the base's origin (the caller passes base-frame points; Karto
  rotates about the laser).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

__all__ = ["BLOCK", "MAX_VARIANCE", "Match", "MatcherParams", "ResponseGrid", "match_scan",
           "score_poses"]

OCCUPIED = 100  # Karto's GridStates_Occupied: a cell holding a point
MAX_VARIANCE = 500.0  # Karto's variance (m²) of a direction the match does not constrain
DISTANCE_PENALTY_GAIN = 0.2  # Karto's DISTANCE_PENALTY_GAIN
ANGLE_PENALTY_GAIN = 0.2  # Karto's ANGLE_PENALTY_GAIN
COVARIANCE_BAND = 0.1  # candidates this close to the best response enter the covariance
TIE = 1e-6  # Karto's KT_TOLERANCE (math::DoubleEqual): responses this close are a tie
EXPANSION_STEP = math.radians(20.0)  # Karto's response expansion: angle window growth
EXPANSION_TRIES = 3
COARSE_STEP = 2  # cells between coarse translations (Karto: twice the resolution)
BLOCK = 4  # coarse translations per side of a branch-and-bound block
FIRST_BLOCKS = 4  # blocks scored first, for a first best response


@dataclass(frozen=True)
class MatcherParams:
    """The matcher's parameters, slam_toolbox's defaults (``turtlebot4_navigation``
    ``slam.yaml``) for the sequential matcher; :meth:`loop` for loop closure.

    Attributes
    ----------
    search_half_width : float
        Half the side of the square translation window (m);
        ``correlation_search_space_dimension / 2``.
    search_resolution : float
        The fine translation step (m), and the :class:`ResponseGrid`'s cell size; the
        coarse step is twice it.
    smear_deviation : float
        The grid's Gaussian smear (m), for building the grid (:meth:`ResponseGrid.from_points`).
    coarse_angle_half_width, coarse_angle_resolution, fine_angle_resolution : float
        The coarse angle window (half of it) and steps (rad).
    distance_variance_penalty, angle_variance_penalty : float
        slam_toolbox's parameters of the same name (m, rad): Karto squares them into the
        variances of its odometry penalties.
    minimum_distance_penalty, minimum_angle_penalty : float
        The penalties' floors.
    use_response_expansion : bool
        Widen the angle window by 20°, up to three times, while nothing scores.
    penalize : bool
        Apply the odometry penalties (Karto's ``doPenalize``: off for loop closure).
    refine : bool
        Run the fine stage (Karto's ``doRefineMatch``: off for the loop matcher, whose
        coarse result the sequential matcher then refines, unpenalised).
    """

    search_half_width: float = 0.25
    search_resolution: float = 0.01
    smear_deviation: float = 0.05
    coarse_angle_half_width: float = 0.349
    coarse_angle_resolution: float = 0.0349
    fine_angle_resolution: float = 0.00349
    distance_variance_penalty: float = 0.5
    angle_variance_penalty: float = 1.0
    minimum_distance_penalty: float = 0.5
    minimum_angle_penalty: float = 0.9
    use_response_expansion: bool = True
    penalize: bool = True
    refine: bool = True

    @classmethod
    def loop(cls) -> MatcherParams:
        """Karto's loop-closure matcher: ``loop_search_space_dimension`` 8.0 m at
        0.05 m, smear 0.03 m, coarse only and unpenalised."""
        return cls(search_half_width=4.0, search_resolution=0.05, smear_deviation=0.03,
                   penalize=False, refine=False)

    @property
    def half_cells(self) -> int:
        """The translation window's half side, in cells (Karto's grid is odd-sized)."""
        return int(round(self.search_half_width / self.search_resolution))


@dataclass(frozen=True)
class Match:
    """The result of :func:`match_scan`.

    Attributes
    ----------
    pose : (3,) array
        ``x, y, theta`` of the best base pose (m, rad, the grid's world frame).
    response : float
        Karto's response of that pose, in [0, 1]: the fraction of the points explained
        (penalised when the match was).
    covariance : (3, 3) array
        Of ``x, y, theta``: Karto's response-weighted spread of the candidates.
    """

    pose: np.ndarray
    response: float
    covariance: np.ndarray


class ResponseGrid:
    """A smeared occupancy "lookup" grid of world-frame points (the local map of recent
    scans, or a chain of old scans for a loop closure), Karto's ``CorrelationGrid``.

    Each point's cell gets 1 and the cells within ``round(2 smear / res)`` cells of it
    (a square, Karto's kernel) ``exp(-d² / 2 smear²)``, ``d`` their distance from the
    point's cell; overlapping kernels combine by their maximum. The values are kept as
    Karto's integer levels (``levels``, 0..100), so that responses are exact sums.

    Parameters
    ----------
    levels : (rows, cols) uint8 array
        The values times 100; row ``i``, column ``j`` is the cell whose corner is
        ``origin + (j, i) * resolution``.
    origin : (2,) array_like
        World ``x, y`` of cell ``(0, 0)``'s corner (m).
    resolution : float
        Cell size (m).
    """

    def __init__(self, levels: np.ndarray, origin: np.ndarray | tuple[float, float],
                 resolution: float):
        self.levels = np.ascontiguousarray(levels, dtype=np.uint8)
        self.origin = np.asarray(origin, dtype=float).reshape(2)
        self.resolution = float(resolution)
        self._padded: dict[int, np.ndarray] = {}
        self._pooled: dict[tuple[int, int, int], np.ndarray] = {}

    @classmethod
    def from_points(cls, points: np.ndarray, resolution: float, smear_deviation: float,
                    margin: float) -> ResponseGrid:
        """The grid of ``points`` ((M, 2), world frame; non-finite rows are skipped),
        covering them, the smear kernel and ``margin`` (m) more on every side."""
        if not resolution > 0 or not smear_deviation > 0:
            raise ValueError("resolution and smear_deviation must be positive")
        pts = _finite(points)
        half = int(round(2.0 * smear_deviation / resolution))  # Karto's GetHalfKernelSize
        if len(pts) == 0:
            return cls(np.zeros((1, 1), np.uint8), (0.0, 0.0), resolution)
        border = max(float(margin), 0.0) + (half + 1) * resolution
        # (per column: numpy reduces an (M, 2) array along axis 0 many times slower)
        lo = np.array([pts[:, 0].min(), pts[:, 1].min()]) - border
        top = np.array([pts[:, 0].max(), pts[:, 1].max()])
        cols, rows = np.ceil((top + border - lo) / resolution).astype(int) + 1
        cells = np.floor((pts - lo) / resolution).astype(np.int64)
        flat = np.unique(cells[:, 1] * cols + cells[:, 0])
        levels = np.zeros((rows, cols), np.uint8)
        _stamp(levels, flat // cols, flat % cols, _kernel(half, resolution, smear_deviation))
        return cls(levels, lo, resolution)

    @property
    def values(self) -> np.ndarray:
        """The grid's values in [0, 1] (``levels / 100``, float32)."""
        return self.levels.astype(np.float32) / OCCUPIED

    def lookup(self, xy: np.ndarray) -> np.ndarray:
        """The values at world points ``xy`` ((..., 2)); 0 off the grid or non-finite."""
        xy = np.asarray(xy, dtype=float)
        with np.errstate(invalid="ignore"):
            u = np.floor((xy - self.origin) / self.resolution)
        rows, cols = self.levels.shape
        inside = (u[..., 0] >= 0) & (u[..., 0] < cols) & (u[..., 1] >= 0) & (u[..., 1] < rows)
        j = np.where(inside, u[..., 0], 0).astype(np.intp)
        i = np.where(inside, u[..., 1], 0).astype(np.intp)
        return np.where(inside, self.levels[i, j], 0).astype(np.float32) / OCCUPIED

    def padded(self, pad: int) -> np.ndarray:
        """``levels`` with ``pad`` zero cells around (kept for the grid's next match)."""
        if pad not in self._padded:
            self._padded[pad] = np.pad(self.levels, pad)
        return self._padded[pad]

    def pooled(self, pad: int, step: int, block: int) -> np.ndarray:
        """Olson's low-resolution table of :meth:`padded`: the maximum of the cells
        ``(i + step a, j + step b)``, ``0 <= a, b < block``, at every cell ``(i, j)``."""
        key = (pad, step, block)
        if key not in self._pooled:
            pooled = self.padded(pad).copy()
            for axis in (0, 1):
                src = pooled.copy()
                for k in range(1, block):
                    s = step * k
                    if axis == 0:
                        np.maximum(pooled[:-s], src[s:], out=pooled[:-s])
                    else:
                        np.maximum(pooled[:, :-s], src[:, s:], out=pooled[:, :-s])
            self._pooled[key] = pooled
        return self._pooled[key]


def _kernel(half: int, resolution: float, smear_deviation: float) -> np.ndarray:
    """Karto's smear kernel: ``round(100 exp(-d² / 2 sigma²))`` over ``(2 half + 1)²``
    cells, ``d`` a cell's distance from the centre."""
    r = np.arange(-half, half + 1) * resolution
    d2 = r[:, None] ** 2 + r[None, :] ** 2
    return np.rint(OCCUPIED * np.exp(-0.5 * d2 / smear_deviation**2)).astype(np.uint8)


@numba.njit(cache=True)
def _stamp(levels, rows, cols, kernel):  # pragma: no cover - compiled
    """Max-combine ``kernel`` centred on each cell ``(rows[p], cols[p])`` into ``levels``
    (Karto's ``SmearPoint``; the cells are at least the kernel's half inside)."""
    h = kernel.shape[0] // 2
    for p in range(rows.shape[0]):
        i0, j0 = rows[p], cols[p]
        for a in range(-h, h + 1):
            for b in range(-h, h + 1):
                v = kernel[a + h, b + h]
                if v > levels[i0 + a, j0 + b]:
                    levels[i0 + a, j0 + b] = v


# -- scoring -------------------------------------------------------------------------
@dataclass
class _Placed:
    """The points rotated to each angle and put into cells of the padded grid, so that
    a translation by ``(di, dj)`` cells reads ``table[rows + di, cols + dj]``."""

    rows: np.ndarray  # (angles, N) int
    cols: np.ndarray
    count: int  # the points' number, the responses' denominator (times 100)


def _place(grid: ResponseGrid, points: np.ndarray, centre: np.ndarray, angles: np.ndarray,
           pad: int, reach: tuple[int, int]) -> _Placed:
    """:class:`_Placed` for the translations ``reach[0]..reach[1]`` cells (both axes)
    around ``centre`` (x, y). A point whose reads would leave the padded grid reads only
    zeros there (it lies off the grid), so it is sent to a corner of the zero pad."""
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    x = c * points[:, 0] - s * points[:, 1] + centre[0]
    y = s * points[:, 0] + c * points[:, 1] + centre[1]
    inv = 1.0 / grid.resolution
    cols = np.floor((x - grid.origin[0]) * inv) + pad
    rows = np.floor((y - grid.origin[1]) * inv) + pad
    height, width = grid.levels.shape[0] + 2 * pad, grid.levels.shape[1] + 2 * pad
    lo, hi = reach
    ok = ((rows + lo >= 0) & (rows + hi < height) & (cols + lo >= 0) & (cols + hi < width))
    rows = np.where(ok, rows, -lo).astype(np.intp)
    cols = np.where(ok, cols, -lo).astype(np.intp)
    return _Placed(rows, cols, points.shape[0])


def _window_sums(table: np.ndarray, rows: np.ndarray, cols: np.ndarray,
                 shape: tuple[int, int], step: int) -> np.ndarray:
    """``Σ_p table[rows[..., p] + step a, cols[..., p] + step b]`` for ``0 <= a < shape[0]``,
    ``0 <= b < shape[1]``: shape ``rows.shape[:-1] + shape`` (int32, so exact in any
    order). Every read must lie inside ``table`` (the compiled loop does not check)."""
    lead = rows.shape[:-1]
    if rows.size and (rows.min() < 0 or cols.min() < 0
                      or rows.max() + step * (shape[0] - 1) >= table.shape[0]
                      or cols.max() + step * (shape[1] - 1) >= table.shape[1]):
        raise IndexError("a window reads outside the table")
    out = np.zeros((math.prod(lead), *shape), np.int32)
    _add_windows(table, rows.reshape(-1, rows.shape[-1]), cols.reshape(-1, cols.shape[-1]),
                 step, out)
    return out.reshape(*lead, *shape)


@numba.njit(cache=True)
def _add_windows(table, rows, cols, step, out):  # pragma: no cover - compiled
    """Add ``table[rows[k, p] + step a, cols[k, p] + step b]`` to ``out[k, a, b]``."""
    height, width = out.shape[1], out.shape[2]
    for k in range(rows.shape[0]):
        for p in range(rows.shape[1]):
            r0, c0 = rows[k, p], cols[k, p]
            for a in range(height):
                row = table[r0 + step * a]
                for b in range(width):
                    out[k, a, b] += row[c0 + step * b]


def _penalty(d2: np.ndarray, params: MatcherParams, angle: bool) -> np.ndarray:
    """Karto's odometry penalty of squared offsets ``d2`` (m² or rad²)."""
    if angle:
        var, floor = params.angle_variance_penalty**2, params.minimum_angle_penalty
        gain = ANGLE_PENALTY_GAIN
    else:
        var, floor = params.distance_variance_penalty**2, params.minimum_distance_penalty
        gain = DISTANCE_PENALTY_GAIN
    return np.maximum(1.0 - gain * np.asarray(d2, dtype=float) / var, floor)


def score_poses(grid: ResponseGrid, points: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Karto's unpenalised response of base-frame ``points`` ((N, 2)) at each of
    ``poses`` ((K, 3), world frame): the mean grid value under the placed points, points
    off the grid counting 0. The brute-force definition :func:`match_scan` searches."""
    pts = _finite(points)
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    if len(pts) == 0:
        return np.zeros(len(poses))
    c, s = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
    x = c * pts[:, 0] - s * pts[:, 1] + poses[:, 0:1]
    y = s * pts[:, 0] + c * pts[:, 1] + poses[:, 1:2]
    return np.asarray(grid.lookup(np.stack([x, y], axis=-1)).astype(float).mean(axis=1))


def _finite(points: np.ndarray) -> np.ndarray:
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    return pts[np.isfinite(pts[:, 0]) & np.isfinite(pts[:, 1])]


# -- the two stages --------------------------------------------------------------------
@dataclass
class _Stage:
    """One stage's candidates and their responses.

    ``responses[a, i, j]`` is the (penalised) response at heading offset ``angles[a]``
    from the prior and translation ``centre + offsets[(j, i)] * res``; -1 where it was not
    scored (below the covariance band). ``raw`` holds the unpenalised responses.
    """

    centre: np.ndarray  # (2,) x, y the offsets are from
    offsets: np.ndarray  # (n,) cells
    angles: np.ndarray  # (angles,) rad, offsets from the prior's heading
    responses: np.ndarray
    raw: np.ndarray

    @property
    def best(self) -> float:
        """The best response (0 when nothing scored)."""
        return max(float(self.responses.max()), 0.0)

    def mean(self, resolution: float) -> tuple[np.ndarray, float]:
        """Karto's result: the mean of the candidates tying with the best, ``(x, y)``
        and the heading offset (the circular mean)."""
        a, i, j = np.nonzero(self.responses >= self.best - TIE)
        xy = self.centre + resolution * np.array([self.offsets[j].mean(),
                                                  self.offsets[i].mean()])
        th = self.angles[a]
        return xy, math.atan2(np.sin(th).mean(), np.cos(th).mean())


def _penalty_factors(stage_centre: np.ndarray, offsets: np.ndarray, angles: np.ndarray,
                     prior: np.ndarray, params: MatcherParams) -> tuple[np.ndarray, np.ndarray]:
    """Both penalties: the angle's ``(angles,)`` and the distance's ``(n, n)``, all
    positive; a candidate's penalty is their product."""
    if not params.penalize:
        return np.ones(len(angles)), np.ones((len(offsets), len(offsets)))
    d = stage_centre - prior[:2]
    dx = d[0] + offsets * params.search_resolution
    dy = d[1] + offsets * params.search_resolution
    dist = _penalty(dy[:, None] ** 2 + dx[None, :] ** 2, params, angle=False)
    return _penalty(angles**2, params, angle=True), dist


def _penalties(stage_centre: np.ndarray, offsets: np.ndarray, angles: np.ndarray,
               prior: np.ndarray, params: MatcherParams) -> np.ndarray:
    """The product of both penalties for every candidate, ``(angles, n, n)``."""
    angle, dist = _penalty_factors(stage_centre, offsets, angles, prior, params)
    return angle[:, None, None] * dist[None]


def _coarse(grid: ResponseGrid, points: np.ndarray, prior: np.ndarray,
            params: MatcherParams, half_angle: float) -> _Stage:
    """The coarse stage, by branch and bound over blocks of the translation lattice."""
    half = params.half_cells
    n = (2 * half) // COARSE_STEP + 1  # Karto: round(2 offset / (2 res)) + 1
    blocks = -(-n // BLOCK)
    lattice = blocks * BLOCK
    offsets = -half + COARSE_STEP * np.arange(lattice)  # cells, the last ones padding
    n_angles = int(round(2.0 * half_angle / params.coarse_angle_resolution)) + 1
    angles = -half_angle + params.coarse_angle_resolution * np.arange(n_angles)
    reach = (-half, -half + COARSE_STEP * (lattice - 1))
    pad = reach[1] - reach[0] + 1
    placed = _place(grid, points, prior[:2], prior[2] + angles, pad, reach)
    table = grid.padded(pad)
    denominator = OCCUPIED * placed.count

    angle_penalty, dist_penalty = _penalty_factors(prior[:2], offsets, angles, prior, params)
    dist_penalty[n:, :] = 0.0  # the padding translations never win
    dist_penalty[:, n:] = 0.0
    penalties = angle_penalty[:, None, None] * dist_penalty[None]
    # A block's largest penalty: the angle's times the distance's largest (rounding keeps
    # the order of products with one positive factor, so this is the max of the products).
    block_penalty = angle_penalty[:, None, None] * dist_penalty.reshape(
        blocks, BLOCK, blocks, BLOCK).max(axis=(1, 3))[None]
    pooled = grid.pooled(pad, COARSE_STEP, BLOCK)
    bounds = _window_sums(pooled, placed.rows + reach[0], placed.cols + reach[0],
                          (blocks, blocks), COARSE_STEP * BLOCK) / denominator * block_penalty

    raw = np.full((n_angles, lattice, lattice), -1.0)
    blocked_raw = raw.reshape(n_angles, blocks, BLOCK, blocks, BLOCK)  # a view, by block
    empty = bounds <= 0.0  # no point reads a non-zero cell: every response is 0
    blocked_raw.transpose(0, 1, 3, 2, 4)[empty] = 0.0
    best = 0.0 if empty.any() else -np.inf

    def score(a: int, rows: slice, cols: slice) -> float:
        """Score the blocks ``rows x cols`` of angle ``a`` exactly; their best response."""
        first = reach[0] + COARSE_STEP * BLOCK * np.array([rows.start, cols.start])
        shape = (BLOCK * (rows.stop - rows.start), BLOCK * (cols.stop - cols.start))
        sums = _window_sums(table, placed.rows[a] + first[0], placed.cols[a] + first[1],
                            shape, COARSE_STEP)
        i, j = slice(rows.start * BLOCK, rows.stop * BLOCK), slice(cols.start * BLOCK,
                                                                     cols.stop * BLOCK)
        raw[a, i, j] = sums / denominator
        return float((raw[a, i, j] * penalties[a, i, j]).max())

    # A first best from the most promising blocks, then every block whose bound reaches
    # the band below it (the band only rises): per angle, the rectangle around them.
    for k in np.argsort(-bounds, axis=None, kind="stable")[:FIRST_BLOCKS]:
        a, bi, bj = np.unravel_index(k, bounds.shape)
        if not empty[a, bi, bj]:
            best = max(best, score(int(a), slice(bi, bi + 1), slice(bj, bj + 1)))
    wanted = (bounds >= best - COVARIANCE_BAND - TIE) & ~empty & (raw[:, ::BLOCK, ::BLOCK] < 0)
    for a in np.flatnonzero(wanted.any(axis=(1, 2))):
        bi, bj = np.nonzero(wanted[a])
        score(int(a), slice(bi.min(), bi.max() + 1), slice(bj.min(), bj.max() + 1))
    responses = np.where(raw >= 0, raw * penalties, -1.0)
    return _Stage(prior[:2].copy(), offsets[:n], angles,
                  responses[:, :n, :n], raw[:, :n, :n])


def _fine(grid: ResponseGrid, points: np.ndarray, prior: np.ndarray, centre: np.ndarray,
          heading: float, params: MatcherParams) -> _Stage:
    """The fine stage, exhaustive: ``±1`` cell, ``±coarse step / 2`` in fine steps around
    ``centre`` and heading offset ``heading`` (from the prior)."""
    n_angles = int(round(params.coarse_angle_resolution / params.fine_angle_resolution)) + 1
    angles = heading - 0.5 * params.coarse_angle_resolution + (
        params.fine_angle_resolution * np.arange(n_angles))
    offsets = np.array([-1, 0, 1])
    placed = _place(grid, points, centre, prior[2] + angles, 3, (-1, 1))
    sums = _window_sums(grid.padded(3), placed.rows - 1, placed.cols - 1, (3, 3), 1)
    raw = sums / (OCCUPIED * placed.count)
    responses = raw * _penalties(centre, offsets, angles, prior, params)
    return _Stage(centre, offsets, angles, responses, raw)


def _positional_covariance(stage: _Stage, mean_xy: np.ndarray, resolution: float,
                           angle_step: float) -> np.ndarray:
    """Karto's ``ComputePositionalCovariance`` of the coarse stage (θθ: 4 steps²)."""
    cov = np.eye(3)
    best = stage.best
    step = COARSE_STEP * resolution
    cov[2, 2] = 4.0 * angle_step**2
    if best < TIE:
        cov[0, 0] = cov[1, 1] = MAX_VARIANCE
        return cov
    cell_best = stage.responses.max(axis=0)  # the best over angles, per translation
    w = np.where(cell_best >= best - COVARIANCE_BAND, np.maximum(cell_best, 0.0), 0.0)
    norm = w.sum()
    if norm > TIE:
        d = mean_xy - stage.centre
        x = stage.offsets[None, :] * resolution - d[0]
        y = stage.offsets[:, None] * resolution - d[1]
        xx = max(float((w * x * x).sum() / norm), 0.1 * step**2)
        yy = max(float((w * y * y).sum() / norm), 0.1 * step**2)
        xy = float((w * x * y).sum() / norm)
        cov[:2, :2] = np.array([[xx, xy], [xy, yy]]) / best
    for k in (0, 1):
        if abs(cov[k, k]) < TIE:
            cov[k, k] = MAX_VARIANCE
    return cov


def _angular_variance(stage: _Stage, mean_xy: np.ndarray, heading: float,
                      resolution: float, angle_step: float) -> float:
    """Karto's ``ComputeAngularCovariance``: the spread of the fine angles' unpenalised
    responses at the best translation."""
    d = np.rint((mean_xy - stage.centre) / resolution).astype(int)
    j, i = (int(np.clip(v + 1, 0, 2)) for v in d)
    raw = stage.raw[:, i, j]
    keep = raw >= stage.best - COVARIANCE_BAND
    norm = float(raw[keep].sum())
    if norm <= TIE:
        return 1000.0 * angle_step**2
    acc = float((raw[keep] * (stage.angles[keep] - heading) ** 2).sum())
    if acc < TIE:
        acc = angle_step**2
    return acc / norm


def _no_match(prior: np.ndarray, params: MatcherParams) -> Match:
    """Karto's answer when nothing can be matched: the prior, maximal variances."""
    cov = np.diag([MAX_VARIANCE, MAX_VARIANCE, 4.0 * params.coarse_angle_resolution**2])
    return Match(prior.copy(), 0.0, cov)


def match_scan(grid: ResponseGrid, points: np.ndarray, prior: np.ndarray,
               params: MatcherParams) -> Match:
    """Match a scan against ``grid`` around ``prior``: Karto's ``MatchScan``.

    Parameters
    ----------
    grid : ResponseGrid
        The reference points' smeared grid, at ``params.search_resolution``.
    points : (N, 2) array
        The scan's endpoints in the robot's base frame (the sensor mount applied);
        non-finite rows are ignored. Points placed off the grid score 0.
    prior : (3,) array
        The predicted base pose ``x, y, theta`` in the grid's world frame.
    params : MatcherParams
        The search; ``params.smear_deviation`` is not read (the grid has its smear).

    Returns
    -------
    Match
        The best pose, its response and covariance; the prior, response 0 and
        :data:`MAX_VARIANCE` when no point scores anywhere (or there are none).

    Raises
    ------
    ValueError
        ``grid``'s resolution is not ``params.search_resolution``.
    """
    prior = np.asarray(prior, dtype=float).reshape(3)
    if not math.isclose(grid.resolution, params.search_resolution, rel_tol=1e-9):
        raise ValueError(f"the grid's resolution {grid.resolution} is not the search's "
                         f"{params.search_resolution}")
    pts = _finite(points)
    if len(pts) == 0 or not np.isfinite(prior).all():
        return _no_match(prior, params)
    half_angle = params.coarse_angle_half_width
    coarse = _coarse(grid, pts, prior, params, half_angle)
    tries = EXPANSION_TRIES if params.use_response_expansion else 0
    while coarse.best < TIE and tries > 0:
        half_angle += EXPANSION_STEP
        coarse = _coarse(grid, pts, prior, params, half_angle)
        tries -= 1
    if coarse.best < TIE:
        return _no_match(prior, params)
    xy, heading = coarse.mean(params.search_resolution)
    cov = _positional_covariance(coarse, xy, params.search_resolution,
                                 params.coarse_angle_resolution)
    best = coarse.best
    if params.refine:
        fine = _fine(grid, pts, prior, xy, heading, params)
        xy, heading = fine.mean(params.search_resolution)
        cov[2, 2] = _angular_variance(fine, xy, heading, params.search_resolution,
                                      params.fine_angle_resolution)
        best = fine.best
    theta = math.atan2(math.sin(prior[2] + heading), math.cos(prior[2] + heading))
    return Match(np.array([xy[0], xy[1], theta]), min(best, 1.0), cov)
