"""Scan matching by hill climbing, for all particles at once (GMapping's ``optimize``).

A pose is scored as in GMapping's ``ScanMatcher::score``: every scan endpoint adds
``exp(-d² / sigma)``, where ``d`` is its distance to the nearest surface point
recorded around its cell (:mod:`.likelihood_field`). The log-likelihood of a beam is
``-d² / lsigma``, or ``null_likelihood`` when it finds no point.

The search is GMapping's: try the six moves (``±lstep`` in x and y, ``±astep`` in
heading), take the best if it improves the score, else halve the steps; stop after
``iterations`` halvings. A candidate's score can be scaled by
``exp(-k_lin |Δxy|² - k_ang Δθ²)`` for its distance from the start pose (GMapping's
odometry reliabilities), with ``Δθ`` measured from a per-particle ``yaw_prior`` if given.
Unlike GMapping, the climb can ignore beams whose endpoint lies in a never-observed
cell (``skip_unknown``). All particles climb together: every round scores
``particles x 6 x beams`` endpoints in one vectorised look-up.

Units: a perfectly matching beam scores 1, so ``minimumScore`` counts well-matched
beams of the full scan; the matched beams are a subsample, each standing for
``weight`` beams. Design notes and the experiments behind the choices:
``docs/scan_matching.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from turtlescout.robot.mapping.likelihood_field import NearestPointField

# The six GMapping moves (Front, Back, Left, Right, TurnLeft, TurnRight) as unit
# steps in x, y (map axes, scaled by the linear step) and θ (by the angular step).
MOVES = np.array(
    [[1, 0, 0], [-1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, 1], [0, 0, -1]], dtype=float
)

# Points this far inside the map (cells) stay on it through any plausible climb.
SAFE_MARGIN_CELLS = 40
# The beams that see the map are chosen again at the first halvings of the steps, if
# the pose moved this much (m, rad) since they were chosen.
REFRESH_HALVINGS = 2
REFRESH_MOVE = 0.02
REFRESH_TURN = 0.005


@dataclass(frozen=True)
class MatchSettings:
    """GMapping's matcher parameters (see :class:`~.gmapping.GMappingParams`)."""

    lstep: float = 0.05
    astep: float = 0.05
    iterations: int = 5
    sigma: float = 0.05
    lsigma: float = 0.075
    null_likelihood: float = -0.5
    skip_unknown: bool = True
    linear_odometry_reliability: float = 0.0
    angular_odometry_reliability: float = 0.0


class ScanMatcher:
    """Scores and optimises base poses of particles against their own maps.

    Parameters
    ----------
    field : NearestPointField
        The particles' fields (:mod:`.likelihood_field`).
    ex, ey : (b,) arrays
        Scan endpoints in the robot's base frame (m).
    weight : float
        Each endpoint stands for this many beams of the full scan.
    settings : MatchSettings
    """

    def __init__(self, field: NearestPointField, ex: np.ndarray, ey: np.ndarray,
                 weight: float, settings: MatchSettings):
        self.field = field
        inv = 1.0 / field.resolution
        self.ex, self.ey = ex * inv, ey * inv  # in cells
        self.weight = weight
        self.settings = settings
        res2 = field.resolution**2
        self._score_gain = -res2 / settings.sigma  # per cell² of distance
        self._lik_gain = -res2 / settings.lsigma
        self.safe = True

    def _endpoints(self, poses: np.ndarray, ex=None, ey=None) -> tuple[np.ndarray, np.ndarray]:
        """Cell coordinates ``(..., b)`` of the endpoints (or of base-frame points
        ``ex, ey`` in cells) for poses ``(..., 3)``."""
        ex = self.ex if ex is None else ex
        ey = self.ey if ey is None else ey
        xc, yc = self.field.to_cells(poses[..., 0, None], poses[..., 1, None])
        th = poses[..., 2, None]
        c, s = np.cos(th), np.sin(th)
        return xc + c * ex - s * ey, yc + s * ex + c * ey

    def _distances(self, k: np.ndarray, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Squared distance (cells²) and found flag of every endpoint, ``(..., b)``, for
        poses ``(..., 3)`` of particles ``k`` (broadcast against the poses' leading
        axes)."""
        u, v = self._endpoints(poses)
        return self.field.lookup_cells(k[..., None], u, v, self.safe)

    def _score_points(self, k: np.ndarray, u: np.ndarray, v: np.ndarray, use) -> np.ndarray:
        """Score of endpoints ``(..., b)`` (cell coordinates) of particles ``k``."""
        d2, found = self.field.lookup_cells(k[..., None], u, v, self.safe)
        if use is not None:
            found &= use
        d2 *= self._score_gain
        per_beam = np.exp(d2, out=d2)
        per_beam[~found] = 0.0
        return self.weight * per_beam.sum(axis=-1)

    def score(self, k: np.ndarray, poses: np.ndarray, use=None) -> np.ndarray:
        """GMapping's score (full-scan beam units) of poses ``(..., 3)`` of particles
        ``k``; ``use`` (broadcast to the endpoints) selects beams."""
        return self._score_points(k, *self._endpoints(poses), use)

    def likelihood_and_score(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Log-likelihood and score of every particle's pose, ``poses`` ``(n, 3)``."""
        st = self.settings
        d2, found = self._distances(np.arange(len(poses)), poses)
        loglik = np.where(found, d2 * self._lik_gain, st.null_likelihood)
        score = np.where(found, np.exp(d2 * self._score_gain), 0.0)
        return self.weight * loglik.sum(axis=1), self.weight * score.sum(axis=1)

    def _odo_gain(self, d: np.ndarray):
        """GMapping's odometry gain of pose offsets ``(..., 3)`` from the prior's centre."""
        st = self.settings
        k_lin, k_ang = st.linear_odometry_reliability, st.angular_odometry_reliability
        if k_lin == 0 and k_ang == 0:
            return 1.0
        dth = (d[..., 2] + np.pi) % (2.0 * np.pi) - np.pi
        return np.exp(-k_lin * (d[..., 0] ** 2 + d[..., 1] ** 2) - k_ang * dth**2)

    def _seen(self, k: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``(n, b)``: the beams of particles ``k`` whose endpoint ``(u, v)`` lies in
        an observed cell."""
        return self.field.observed_cells(k[:, None], u, v)

    def optimize(self, poses: np.ndarray, yaw_prior: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Hill-climb every particle's pose from ``poses`` ``(n, 3)``; returns the poses
        and their (odometry-weighted) scores.

        The odometry gain measures headings from ``yaw_prior`` ``(n,)`` if given, else
        from the start poses (as GMapping), positions always from the start poses. The
        four translated candidates reuse the current pose's endpoints, shifted; only
        the two turned ones are computed anew.
        """
        st = self.settings
        n = len(poses)
        idx = np.arange(n)
        cur = poses.copy()
        centre = poses.copy()  # of the odometry gain
        if yaw_prior is not None:
            centre[:, 2] = yaw_prior
        u0, v0 = self._endpoints(cur)  # the current poses' endpoints, cells
        # Skip the off-map checks when every endpoint is far inside the map.
        self.safe = not self.field.well_inside(u0, v0, SAFE_MARGIN_CELLS)
        use = self._seen(idx, u0, v0) if st.skip_unknown else None
        use_pose = cur.copy()  # where ``use`` was chosen
        cur_score = self._score_points(idx, u0, v0, use)
        if yaw_prior is not None:  # else the gain is 1 at the start
            cur_score *= self._odo_gain(cur - centre)
        best_score = np.full(n, -1.0)
        steps = np.tile(np.array([st.lstep, st.lstep, st.astep]), (n, 1))
        refinement = np.zeros(n, dtype=int)
        active = np.ones(n, dtype=bool)
        inv = 1.0 / self.field.resolution
        while active.any():
            a = np.flatnonzero(active)
            shrink = best_score[a] >= cur_score[a]
            refinement[a] += shrink
            steps[a] *= np.where(shrink, 0.5, 1.0)[:, None]
            early = shrink & (refinement[a] <= REFRESH_HALVINGS)
            if use is not None and early.any():
                self._refresh(a[early], cur, centre, u0, v0, use, use_pose, cur_score)
            best_score[a] = cur_score[a]
            na, nb = len(a), u0.shape[1]
            ua, va = u0[a], v0[a]
            shift = (steps[a, 0] * inv)[:, None]
            cu, cv = np.empty((na, 6, nb)), np.empty((na, 6, nb))
            cu[:, 0], cu[:, 1], cu[:, 2], cu[:, 3] = ua + shift, ua - shift, ua, ua
            cv[:, 0], cv[:, 1], cv[:, 2], cv[:, 3] = va, va, va - shift, va + shift
            cand = cur[a, None, :] + MOVES[None] * steps[a, None, :]
            cu[:, 4:], cv[:, 4:] = self._endpoints(cand[:, 4:])
            sc = self._score_points(a[:, None], cu, cv, None if use is None else use[a, None, :])
            sc *= self._odo_gain(cand - centre[a, None, :])
            m = np.argmax(sc, axis=1)
            s_best = sc[np.arange(na), m]
            better = s_best > cur_score[a]
            up, mb = a[better], m[better]
            cur[up] = cand[better, mb]
            u0[up], v0[up] = cu[better, mb], cv[better, mb]
            cur_score[up] = s_best[better]
            active[a] = (cur_score[a] > best_score[a]) | (refinement[a] < st.iterations)
        return cur, cur_score

    def _refresh(self, r, cur, centre, u0, v0, use, use_pose, cur_score) -> None:
        """Choose the beams of particles ``r`` again, if they moved since the last
        choice, and re-score their current poses with them."""
        d = cur[r] - use_pose[r]
        moved = (np.hypot(d[:, 0], d[:, 1]) > REFRESH_MOVE) | (np.abs(d[:, 2]) > REFRESH_TURN)
        r = r[moved]
        if r.size == 0:
            return
        use[r] = self._seen(r, u0[r], v0[r])
        use_pose[r] = cur[r]
        cur_score[r] = (self._score_points(r, u0[r], v0[r], use[r])
                        * self._odo_gain(cur[r] - centre[r]))
