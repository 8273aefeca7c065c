"""Planar geometry for every layer: angle wrapping and 2-D rigid transforms.

Poses are ``(x, y, yaw)`` in metres and radians, yaw counter-clockwise. ``a ∘ b`` is
pose ``b`` (given in the frame of ``a``) expressed in ``a``'s parent frame, so the
robot's map-frame pose ``p`` lies at ``start ∘ p`` in the world.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def wrap_angle(a):
    """Angles wrapped to ``(-π, π]``; a float for a float, an array for an array."""
    if isinstance(a, np.ndarray):
        return np.arctan2(np.sin(a), np.cos(a))
    return math.atan2(math.sin(a), math.cos(a))


@dataclass(frozen=True)
class Pose2D:
    """A planar pose: position in metres, yaw in radians (counter-clockwise)."""

    x: float
    y: float
    yaw: float = 0.0

    def compose(self, other: Pose2D) -> Pose2D:
        """``self ∘ other``: ``other``, given in this pose's frame, in the parent frame."""
        x, y = self.apply(other.x, other.y)
        return Pose2D(x, y, wrap_angle(self.yaw + other.yaw))

    def relative(self, other: Pose2D) -> Pose2D:
        """``self⁻¹ ∘ other``: ``other``, given in the parent frame, in this pose's frame."""
        x, y = self.apply_inverse(other.x, other.y)
        return Pose2D(x, y, wrap_angle(other.yaw - self.yaw))

    def inverse(self) -> Pose2D:
        """``self⁻¹``, so that ``self ∘ self⁻¹`` is the identity."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Pose2D(-c * self.x - s * self.y, s * self.x - c * self.y, wrap_angle(-self.yaw))

    def apply(self, x, y):
        """Points given in this pose's frame, in the parent frame (floats or arrays)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return self.x + c * x - s * y, self.y + s * x + c * y

    def apply_inverse(self, x, y):
        """Points given in the parent frame, in this pose's frame (floats or arrays)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dy = x - self.x, y - self.y
        return c * dx + s * dy, -s * dx + c * dy

    def as_tuple(self) -> tuple[float, float, float]:
        return self.x, self.y, self.yaw
