"""Every particle's trajectory as one tree of shared nodes (GMapping's ``TNode``).

Each processed scan adds a node per particle (its stamp and pose), whose parent is
the particle's previous node; resampling copies the particles' pointers to their
newest nodes, so that the copies of a particle share its past. A trajectory is read
by following the parents back.
"""

from __future__ import annotations

import numpy as np

# nodes: the arrays' first allocation; they double when full (amortised growth), so
# this only sets when the first copy happens (tuned)
INITIAL_NODES = 1024
NO_NODE = -1  # the parent of a first node, and the newest node of a fresh particle


class TrajectoryTree:
    """The trajectory tree of ``particles`` particles.

    Attributes
    ----------
    parent : (capacity,) int array
        Every node's parent node (:data:`NO_NODE` for none).
    data : (capacity, 4) array
        Every node's ``t, x, y, yaw`` (s, m, m, rad; map frame).
    size : int
        Nodes in use (the first ``size`` rows).
    newest : (particles,) int array
        Every particle's newest node (:data:`NO_NODE` before the first scan).
    """

    def __init__(self, particles: int):
        self.parent = np.empty(0, dtype=np.intp)
        self.data = np.empty((0, 4))
        self.size = 0
        self.newest = np.full(particles, NO_NODE, dtype=np.intp)

    def grow(self, stamp: float, poses: np.ndarray) -> None:
        """A new node for every particle at ``poses`` ``(n, 3)``, its parent the
        particle's previous node."""
        n = len(poses)
        base = self.size
        if base + n > len(self.parent):
            cap = max(2 * len(self.parent), INITIAL_NODES)
            self.parent = np.resize(self.parent, cap)
            self.data = np.resize(self.data, (cap, 4))
        self.parent[base:base + n] = self.newest
        self.data[base:base + n, 0] = stamp
        self.data[base:base + n, 1:] = poses
        self.newest = base + np.arange(n)
        self.size = base + n

    def resample(self, parents: np.ndarray) -> None:
        """Particle ``i`` continues particle ``parents[i]``'s trajectory."""
        self.newest = self.newest[parents]

    def chain(self, particle: int) -> list[int]:
        """A particle's trajectory nodes, oldest first."""
        node = int(self.newest[particle])
        chain = []
        while node >= 0:
            chain.append(node)
            node = int(self.parent[node])
        return chain[::-1]

    def pose(self, node: int) -> np.ndarray:
        """A node's ``(x, y, yaw)``."""
        return self.data[node, 1:]
