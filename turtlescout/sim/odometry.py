"""Kobuki odometry: translation from the wheel encoders, yaw from encoders or gyro.

The ``odom`` frame starts at (0, 0, 0) at the start pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from turtlescout import turtlebot2 as tb
from turtlescout.errors import InputError
from turtlescout.msgs import Odometry


@dataclass(frozen=True)
class OdometryNoise:
    """How odometry is made and how it errs.

    Attributes
    ----------
    translation : "truth" or "encoders".
    yaw : "truth", "gyro" (the true yaw rate plus a little white noise) or "encoders".
    radius_error : relative error of the assumed wheel radius, both wheels alike
        (sign drawn per run): distances come out this much too long or short.
    wheel_mismatch : relative radius difference between the wheels (sign drawn per
        run): a steady turn the robot does not know about.
    slip_std : relative noise on each wheel's increment, redrawn every physics chunk.
    gyro_noise_std : white noise on the gyro's rate, rad/s per 50 ms sample.
    """

    name: str
    translation: str
    yaw: str
    radius_error: float = 0.0
    wheel_mismatch: float = 0.0
    slip_std: float = 0.0
    gyro_noise_std: float = 0.0


NOISE_PROFILES: dict[str, OdometryNoise] = {
    "none": OdometryNoise("none", translation="truth", yaw="truth"),
    "gazebo": OdometryNoise("gazebo", translation="encoders", yaw="gyro", gyro_noise_std=1e-3),
    "realistic": OdometryNoise(
        "realistic", translation="encoders", yaw="encoders",
        radius_error=0.01, wheel_mismatch=0.002, slip_std=0.05,
    ),
    "high": OdometryNoise(
        "high", translation="encoders", yaw="encoders",
        radius_error=0.02, wheel_mismatch=0.006, slip_std=0.15,
    ),
}


def noise_profile(name: str) -> OdometryNoise:
    """Look a profile up by name, or fail with a one-line error."""
    try:
        return NOISE_PROFILES[name]
    except KeyError:
        known = ", ".join(NOISE_PROFILES)
        raise InputError(f"--odometry-noise: unknown profile '{name}' (expected {known})") from None


def wrap_angle(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


class OdometryModel:
    """Integrates wheel increments (and the gyro) into an odometry pose."""

    def __init__(self, profile: OdometryNoise, rng: np.random.Generator):
        self.profile = profile
        self.rng = rng
        common, diff = np.where(rng.random(2) < 0.5, -1.0, 1.0)
        common *= profile.radius_error
        diff *= 0.5 * profile.wheel_mismatch
        self.scale = np.array([1.0 + common - diff, 1.0 + common + diff])  # left, right
        self.x = self.y = self.yaw = 0.0
        self.linear_x = self.angular_z = 0.0

    def update(
        self,
        d_left: float,
        d_right: float,
        true_rel: tuple[float, float, float],
        true_dyaw: float,
        dt: float,
    ) -> None:
        """Advance by one physics chunk.

        ``d_left``/``d_right`` are wheel arc lengths from the encoders, ``true_rel`` the
        true pose relative to the start, ``true_dyaw`` the true yaw change.
        """
        p = self.profile
        if p.translation == "truth":
            x, y, yaw = true_rel
            mid = self.yaw + 0.5 * wrap_angle(yaw - self.yaw)
            dist = (x - self.x) * math.cos(mid) + (y - self.y) * math.sin(mid)
            self.linear_x = dist / dt if dt > 0 else 0.0
            self.angular_z = wrap_angle(yaw - self.yaw) / dt if dt > 0 else 0.0
            self.x, self.y, self.yaw = x, y, yaw
            return
        wheels = np.array([d_left, d_right]) * self.scale
        if p.slip_std > 0.0:
            wheels *= 1.0 + self.rng.normal(0.0, p.slip_std, size=2)
        dist = 0.5 * (wheels[0] + wheels[1])
        if p.yaw == "encoders":
            dyaw = (wheels[1] - wheels[0]) / tb.WHEEL_SEPARATION
        else:
            dyaw = true_dyaw
            if p.gyro_noise_std > 0.0:
                dyaw += self.rng.normal(0.0, p.gyro_noise_std) * dt
        mid = self.yaw + 0.5 * dyaw
        self.x += dist * math.cos(mid)
        self.y += dist * math.sin(mid)
        self.yaw = wrap_angle(self.yaw + dyaw)
        if dt > 0:
            self.linear_x, self.angular_z = dist / dt, dyaw / dt

    def message(self, stamp: float) -> Odometry:
        return Odometry(
            stamp=stamp, x=self.x, y=self.y, yaw=self.yaw,
            linear_x=self.linear_x, angular_z=self.angular_z,
        )
