"""Vectorised signed distances from points to obstacles (ground truth)."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from turtlescout.world.model import Obstacle


def signed_distance(ob: Obstacle, px: np.ndarray, py: np.ndarray) -> np.ndarray:
    """Signed distance from points to one obstacle's footprint: negative inside."""
    dx = np.asarray(px, dtype=float) - ob.x
    dy = np.asarray(py, dtype=float) - ob.y
    if ob.shape == "cylinder":
        return np.hypot(dx, dy) - ob.radius
    c, s = np.cos(ob.yaw), np.sin(ob.yaw)
    lx = np.abs(c * dx + s * dy) - 0.5 * ob.size_x
    ly = np.abs(-s * dx + c * dy) - 0.5 * ob.size_y
    outside = np.hypot(np.maximum(lx, 0.0), np.maximum(ly, 0.0))
    inside = np.minimum(np.maximum(lx, ly), 0.0)
    return outside + inside


def min_signed_distance(
    obstacles: Iterable[Obstacle], px: np.ndarray, py: np.ndarray
) -> np.ndarray:
    """Signed distance from points to the nearest of several obstacles (inf if none)."""
    px = np.asarray(px, dtype=float)
    best = np.full(np.broadcast(px, np.asarray(py)).shape, np.inf)
    for ob in obstacles:
        np.minimum(best, signed_distance(ob, px, py), out=best)
    return best
