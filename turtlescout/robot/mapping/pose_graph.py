"""A 2-D pose graph and its optimisation, as in Karto / slam_toolbox, solved by GTSAM.

Nodes are the robot's base poses :math:`x_k = (x, y, \\theta)` at the kept scans; an
edge :math:`(i, j)` is a measurement :math:`z_{ij}` of pose :math:`j` in the frame of
pose :math:`i` (odometry, a scan match to the recent chain, or a loop closure) with a
covariance :math:`\\Sigma_{ij}`. The optimised poses minimise

.. math::

    F(x) = \\sum_{(i,j)} \\rho_{ij}\\left( e_{ij}^T \\Omega_{ij} e_{ij} \\right),
    \\qquad e_{ij} = \\mathrm{Log}\\left( z_{ij}^{-1} \\, (x_i^{-1} x_j) \\right),
    \\qquad \\Omega_{ij} = \\Sigma_{ij}^{-1}

where :math:`x_i^{-1} x_j` is pose :math:`j` seen from pose :math:`i` (for a small error
:math:`e_{ij} \\approx (\\Delta x, \\Delta y, \\mathrm{wrap}(\\Delta\\theta))`, the
measurement's residual in frame :math:`i`), :math:`\\rho_{ij}` is the identity for
odometry and link edges and a robust kernel for loop edges, and a tight prior holds
node 0 where it was put (the map frame's origin stays put).

The solver is GTSAM's Levenberg-Marquardt over the whole graph, every call (no ISAM2:
for 500 nodes and 20 loops it takes some 20-30 ms with the robust stages, 10-20 without,
on the project's 2-core machine: ``benchmarks/pose_graph_speed.py``). With
``robust_loops``, loop edges are solved in two stages:

1. a Huber kernel (:data:`HUBER_K`), whose pull stays bounded but never fades, so that
   correct loops still pull a drifted chain closed from guesses tens of sigmas off;
2. from there, a Cauchy kernel (:data:`CAUCHY_K`), whose pull falls off as
   :math:`k^2 / |e|` for a large whitened residual :math:`|e|`, so that a wrong loop
   closure, which the correct ones leave far from fitting, is all but ignored.

A Cauchy kernel alone would stall when it starts from drifted guesses (it ignores the
correct loops too), and Huber alone still bends the map toward a wrong loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import gtsam
import numpy as np
import numpy.typing as npt

from turtlescout.geometry import wrap_angle

__all__ = ["CAUCHY_K", "COVARIANCE_FLOOR", "EDGE_KINDS", "HUBER_K", "PRIOR_SIGMA", "Edge",
           "EdgeKind", "PoseGraph"]

EdgeKind = Literal["odometry", "link", "loop"]
EDGE_KINDS: tuple[EdgeKind, ...] = ("odometry", "link", "loop")

# A covariance's eigenvalues below this (m², rad²; sigma ~3.2e-5 m or rad) are raised to
# it: a PSD but singular covariance (an exact measurement in some direction) then gives a
# finite, very tight information matrix instead of an infinite one.
COVARIANCE_FLOOR = 1e-9
# How much a covariance may fail symmetry or positivity (relative to its largest entry or
# eigenvalue, at least 1) and still count as rounding.
_TOLERANCE = 1e-9
# Node 0's prior: sigma in m and rad (tight: it fixes the gauge, it is not a measurement).
PRIOR_SIGMA = 1e-6
# The robust kernels' thresholds, in whitened units (sigmas of the edge's covariance).
HUBER_K = 1.345  # the usual 95 %-efficiency constant
CAUCHY_K = 2.0
# Levenberg-Marquardt's iteration cap per stage (it converges in a few on these graphs).
MAX_ITERATIONS = 100
# Sequential Cholesky eliminates these sparse, chain-like graphs ~30 % faster than the
# default multifrontal one (benchmarks/pose_graph_speed.py).
LINEAR_SOLVER = "SEQUENTIAL_CHOLESKY"
# The Huber stage stops once an iteration gains less than this fraction of the error (an
# iteration less than LM's default 1e-5 on the benchmark): it only has to reach the
# Cauchy stage's basin, and that stage converges with the defaults.
HUBER_STAGE_RELATIVE_TOLERANCE = 1e-2

_Array = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Edge:
    """A relative-pose measurement between two nodes (compared by identity).

    Attributes
    ----------
    i, j : int
        The nodes: ``j`` is measured in the frame of ``i``.
    measurement : (3,) array, read-only
        ``dx, dy, dtheta`` (m, m, rad): pose ``j`` in the frame of pose ``i``,
        :math:`z_{ij} = x_i^{-1} x_j`, ``dtheta`` wrapped to ``(-π, π]``.
    covariance : (3, 3) array, read-only
        The measurement's covariance as used: symmetrised, and with eigenvalues below
        :data:`COVARIANCE_FLOOR` raised to it.
    kind : str
        ``"odometry"``, ``"link"`` (a scan match to the recent chain) or ``"loop"``.
    """

    i: int
    j: int
    measurement: _Array
    covariance: _Array
    kind: EdgeKind


def _wrapped(theta: float) -> float:
    """``theta`` wrapped to ``(-π, π]`` (``atan2`` gives ``-π`` for ``-π``; that is ``π``)."""
    a = wrap_angle(theta)
    return np.pi if a <= -np.pi else a


def _read_only(a: _Array) -> _Array:
    a.setflags(write=False)
    return a


def _checked_covariance(covariance: object, name: str) -> _Array:
    """``covariance`` as a symmetric positive definite (3, 3) array, its small eigenvalues
    floored at :data:`COVARIANCE_FLOOR`.

    Raises
    ------
    ValueError
        If it is not a finite, symmetric, positive semi-definite (3, 3) matrix.
    """
    c = np.array(covariance, dtype=float)
    if c.shape != (3, 3):
        raise ValueError(f"{name}: covariance must be 3x3, not of shape {c.shape}")
    if not np.all(np.isfinite(c)):
        raise ValueError(f"{name}: covariance is not finite: {c.tolist()}")
    scale = max(1.0, float(np.abs(c).max()))
    if np.abs(c - c.T).max() > _TOLERANCE * scale:
        raise ValueError(f"{name}: covariance is not symmetric: {c.tolist()}")
    c = (c + c.T) / 2
    eigenvalues, vectors = np.linalg.eigh(c)
    if eigenvalues[0] < -_TOLERANCE * scale:
        raise ValueError(f"{name}: covariance is not positive definite "
                         f"(smallest eigenvalue {eigenvalues[0]:.3g})")
    if eigenvalues[0] < COVARIANCE_FLOOR:
        c = (vectors * np.maximum(eigenvalues, COVARIANCE_FLOOR)) @ vectors.T
        c = (c + c.T) / 2
    return c


def _checked_pose(value: object, name: str, what: str) -> _Array:
    """``value`` as a finite (3,) ``x, y, theta`` array, ``theta`` wrapped.

    Raises
    ------
    ValueError
        If it is not three finite numbers.
    """
    p = np.array(value, dtype=float)
    if p.shape != (3,):
        raise ValueError(f"{name}: {what} must be (x, y, theta), not of shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name}: {what} is not finite: {p.tolist()}")
    p[2] = _wrapped(float(p[2]))
    return p


class PoseGraph:
    """An SE(2) pose graph: nodes are the robot's base poses at kept scans, edges are
    relative-pose measurements with covariances; node 0 is anchored by a tight prior.

    Parameters
    ----------
    robust_loops : bool
        Loop edges get robust kernels (Huber, then Cauchy: the module's docstring), so
        that one wrong loop closure does not wreck the map. Without, every edge is a
        plain Gaussian.

    Notes
    -----
    A node added after the last :meth:`optimize` keeps its guess (the caller composes
    it, typically from the newest optimised pose) until the next one. Each
    :meth:`optimize` starts from the current estimates and solves the whole graph.
    """

    def __init__(self, robust_loops: bool = True):
        self.robust_loops = robust_loops
        self._poses = np.empty((0, 3))
        self._size = 0
        # The same estimates as GTSAM's Values, kept alongside: building 500 of them
        # afresh costs ~6 ms of Python, an optimize()'s share otherwise.
        self._values = gtsam.Values()
        self._edges: list[Edge] = []
        # One graph per solver stage, holding the same factors: a loop's noise model is
        # the stage's kernel (the stages share the Gaussian factors' objects).
        kernels = ((gtsam.noiseModel.mEstimator.Huber.Create(HUBER_K),
                    gtsam.noiseModel.mEstimator.Cauchy.Create(CAUCHY_K))
                   if robust_loops else (None,))
        self._stages = [(gtsam.NonlinearFactorGraph(), kernel) for kernel in kernels]
        # Union-find over the nodes: optimize() needs every node tied to node 0.
        self._parent: list[int] = []

    def __len__(self) -> int:
        """The number of nodes."""
        return self._size

    @property
    def poses(self) -> _Array:
        """``(n, 3)`` current estimates ``x, y, theta`` (a copy; theta in ``(-π, π]``):
        the last :meth:`optimize`'s, and the guesses of the nodes added since."""
        return self._poses[:self._size].copy()

    @property
    def edges(self) -> tuple[Edge, ...]:
        """Every edge, in the order added."""
        return tuple(self._edges)

    def loop_edges(self) -> tuple[Edge, ...]:
        """The loop-closure edges (``kind == "loop"``), in the order added."""
        return tuple(e for e in self._edges if e.kind == "loop")

    def add_node(self, guess: npt.ArrayLike) -> int:
        """Add a node at its initial estimate.

        Parameters
        ----------
        guess : (3,) array_like
            ``x, y, theta`` (m, m, rad) in the map frame; theta is wrapped. Node 0's
            guess is where the prior holds it.

        Returns
        -------
        int
            The node's index (``0, 1, ...`` in the order added).

        Raises
        ------
        ValueError
            If ``guess`` is not three finite numbers.
        """
        index = self._size
        pose = _checked_pose(guess, f"node {index}", "guess")
        if index == len(self._poses):  # double the buffer (amortised growth)
            grown = np.empty((max(64, 2 * index), 3))
            grown[:index] = self._poses[:index]
            self._poses = grown
        self._poses[index] = pose
        self._values.insert(index, gtsam.Pose2(*pose.tolist()))
        self._size += 1
        self._parent.append(index)
        if index == 0:
            prior = gtsam.noiseModel.Isotropic.Sigma(3, PRIOR_SIGMA)
            factor = gtsam.PriorFactorPose2(0, gtsam.Pose2(*pose), prior)
            for graph, _ in self._stages:
                graph.add(factor)
        return index

    def set_guess(self, k: int, guess: npt.ArrayLike) -> None:
        """Replace node ``k``'s current estimate (until the next :meth:`optimize`).

        Raises
        ------
        ValueError
            If there is no node ``k`` or ``guess`` is not three finite numbers.
        """
        if not isinstance(k, int | np.integer) or not 0 <= k < self._size:
            raise ValueError(f"node {k!r}: no such node (the graph has {self._size})")
        pose = _checked_pose(guess, f"node {k}", "guess")
        self._poses[k] = pose
        self._values.update(int(k), gtsam.Pose2(*pose.tolist()))

    def add_edge(self, i: int, j: int, measurement: npt.ArrayLike, covariance: npt.ArrayLike,
                 kind: EdgeKind) -> Edge:
        """Add a measurement of node ``j``'s pose in node ``i``'s frame.

        Parameters
        ----------
        i, j : int
            Two different existing nodes.
        measurement : (3,) array_like
            ``dx, dy, dtheta`` (m, m, rad), :math:`z_{ij} = x_i^{-1} x_j`; ``dtheta`` is
            wrapped to ``(-π, π]``.
        covariance : (3, 3) array_like
            Its covariance (m², m·rad, rad²): symmetric positive definite; a singular
            but positive semi-definite one has its eigenvalues below
            :data:`COVARIANCE_FLOOR` raised to it.
        kind : str
            One of :data:`EDGE_KINDS`; ``"loop"`` edges get the robust kernels.

        Returns
        -------
        Edge
            The edge as stored (measurement wrapped, covariance as used).

        Raises
        ------
        ValueError
            One line naming the edge ``(i, j)``: an unknown node or kind, ``i == j``, a
            non-finite measurement or covariance, or a covariance that is not
            symmetric positive (semi-)definite.
        """
        name = f"edge ({i}, {j})"
        if kind not in EDGE_KINDS:
            raise ValueError(f"{name}: kind must be one of {', '.join(EDGE_KINDS)}, "
                             f"not {kind!r}")
        for node in (i, j):
            if not isinstance(node, int | np.integer) or not 0 <= node < self._size:
                raise ValueError(f"{name}: no node {node!r} (the graph has {self._size})")
        if i == j:
            raise ValueError(f"{name}: an edge needs two different nodes")
        z = _checked_pose(measurement, name, "measurement")
        cov = _checked_covariance(covariance, name)
        edge = Edge(int(i), int(j), _read_only(z), _read_only(cov), kind)
        noise = gtsam.noiseModel.Gaussian.Covariance(cov)
        between = gtsam.Pose2(*z)
        gaussian = gtsam.BetweenFactorPose2(edge.i, edge.j, between, noise)
        for graph, kernel in self._stages:
            if kind == "loop" and kernel is not None:
                robust = gtsam.noiseModel.Robust.Create(kernel, noise)
                graph.add(gtsam.BetweenFactorPose2(edge.i, edge.j, between, robust))
            else:
                graph.add(gaussian)
        self._edges.append(edge)
        self._parent[self._root(edge.i)] = self._root(edge.j)
        return edge

    def optimize(self) -> _Array:
        """Optimise every pose from the current estimates (Levenberg-Marquardt).

        Returns
        -------
        (n, 3) array
            The optimised poses ``x, y, theta`` (theta in ``(-π, π]``), also kept as
            :attr:`poses`. An empty graph gives ``(0, 3)``.

        Raises
        ------
        ValueError
            If some node has no chain of edges to node 0 (its pose would be
            undetermined).
        """
        n = self._size
        if n == 0:
            return self.poses
        root = self._root(0)
        loose = [k for k in range(n) if self._root(k) != root]
        if loose:
            shown = ", ".join(map(str, loose[:10])) + (", ..." if len(loose) > 10 else "")
            raise ValueError(f"pose graph: node(s) {shown} have no chain of edges to node 0")
        values = self._values
        has_loops = any(e.kind == "loop" for e in self._edges)
        stages = self._stages if has_loops else self._stages[:1]  # all Gaussian alike
        for stage, (graph, _) in enumerate(stages):
            params = gtsam.LevenbergMarquardtParams()
            params.setMaxIterations(MAX_ITERATIONS)
            params.setLinearSolverType(LINEAR_SOLVER)
            if stage < len(stages) - 1:
                params.setRelativeErrorTol(HUBER_STAGE_RELATIVE_TOLERANCE)
            values = gtsam.LevenbergMarquardtOptimizer(graph, values, params).optimize()
        self._values = values
        poses = gtsam.utilities.extractPose2(values)
        poses[:, 2] = [_wrapped(float(t)) for t in poses[:, 2]]
        self._poses[:n] = poses
        return self.poses

    def _root(self, k: int) -> int:
        """Node ``k``'s union-find root (path halving)."""
        parent = self._parent
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k
