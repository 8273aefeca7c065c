"""Kobuki odometry: translation from the wheel encoders, yaw from encoders or gyro.

The ``odom`` frame starts at (0, 0, 0) at the start pose. Every message carries the
pose covariance that the profile's own noise model implies (see
:class:`OdometryModel`), accumulated by dead reckoning as
:class:`~turtlescout.msgs.Odometry` documents.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from turtlescout.errors import InputError
from turtlescout.geometry import wrap_angle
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
        raise InputError(f"unknown odometry noise profile '{name}' (expected {known})") from None


# Calibration errors (radius, mismatch) are fixed per run: their share of the variance
# is counted as a random walk of ``error²`` per metre driven and per radian turned
# (too much for shorter increments, too little for longer ones).
CALIBRATION_LENGTH = 1.0  # m
CALIBRATION_ANGLE = 1.0  # rad
# The encoders' own physical slip, which no profile models but MuJoCo's wheels have:
# relative error per wheel, counted as the calibration errors are.
PHYSICAL_SLIP = 0.002


class OdometryModel:
    """Integrates wheel increments (and the gyro) into an odometry pose and its covariance.

    The ``(x, y, yaw)`` covariance is propagated through every physics chunk as an EKF
    would, ``P = F P Fᵀ + G Q Gᵀ``, with ``Q`` the covariance of the chunk's driven
    distance and turn from the profile's noise model: the slip noise exactly (from the
    measured wheel increments), the gyro's white noise, and the calibration errors
    and physical slip as random walks (:data:`CALIBRATION_LENGTH`). Only the profile's
    magnitudes are used, never the signs drawn for the run. The yaw variance is thus
    a sum of the chunks' turn variances: about 2.5e-9 rad² per 50 ms with the
    ``gazebo`` gyro, about 1e-3 rad² per metre with ``realistic`` encoder yaw.
    """

    def __init__(self, profile: OdometryNoise, rng: np.random.Generator,
                 wheel_separation: float):
        self.profile = profile
        self.rng = rng
        self.wheel_separation = wheel_separation  # m
        common, diff = np.where(rng.random(2) < 0.5, -1.0, 1.0)
        common *= profile.radius_error
        diff *= 0.5 * profile.wheel_mismatch
        self.scale = (float(1.0 + common - diff), float(1.0 + common + diff))  # left, right
        self.x = self.y = self.yaw = 0.0
        self.linear_x = self.angular_z = 0.0
        self._cov = (0.0,) * 6  # xx, xy, x-yaw, yy, y-yaw, yaw-yaw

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
        wheels = (d_left * self.scale[0], d_right * self.scale[1])
        if p.slip_std > 0.0:
            slip_left, slip_right = self.rng.normal(0.0, p.slip_std, size=2).tolist()
            wheels = (wheels[0] * (1.0 + slip_left), wheels[1] * (1.0 + slip_right))
        dist = 0.5 * (wheels[0] + wheels[1])
        if p.yaw == "encoders":
            dyaw = (wheels[1] - wheels[0]) / self.wheel_separation
        else:
            dyaw = true_dyaw
            if p.gyro_noise_std > 0.0:
                dyaw += self.rng.normal(0.0, p.gyro_noise_std) * dt
        mid = self.yaw + 0.5 * dyaw
        self._propagate(wheels, dist, mid, dt)
        self.x += dist * math.cos(mid)
        self.y += dist * math.sin(mid)
        self.yaw = wrap_angle(self.yaw + dyaw)
        if dt > 0:
            self.linear_x, self.angular_z = dist / dt, dyaw / dt

    def increment_covariance(self, wheels: tuple[float, float], dt: float
                             ) -> tuple[float, float, float]:
        """Variance of one chunk's driven distance, its covariance with the turn and the
        turn's variance, by the profile's noise model, from the measured wheel
        increments."""
        p = self.profile
        b, length, angle = self.wheel_separation, CALIBRATION_LENGTH, CALIBRATION_ANGLE
        wl, wr = float(wheels[0]), float(wheels[1])
        slip = p.slip_std**2 * (wl * wl + wr * wr)  # white, per wheel
        path = abs(wl + wr) / 2.0 * length  # m², for the random walks
        turn = abs(wr - wl) / b * angle  # rad²
        common, mismatch = p.radius_error**2, p.wheel_mismatch**2
        phys = PHYSICAL_SLIP**2 * (abs(wl) + abs(wr)) * length  # independent per wheel
        var_d = (slip + phys) / 4 + common * path + mismatch * b * b / 16 * turn
        if p.yaw == "encoders":
            var_t = (slip + phys + mismatch * path) / (b * b) + common * turn
            return var_d, p.slip_std**2 * (wr * wr - wl * wl) / (2 * b), var_t
        # the gyro's (or the truth's) turn, independent of the wheels
        return var_d, 0.0, (p.gyro_noise_std * dt) ** 2 if p.yaw == "gyro" else 0.0

    def _propagate(self, wheels: tuple[float, float], dist: float, mid: float,
                   dt: float) -> None:
        """``P = F P Fᵀ + G Q Gᵀ`` for one chunk, written out (it runs every 50 ms)."""
        xx, xy, xt, yy, yt, tt = self._cov
        c, s = math.cos(mid), math.sin(mid)
        u0, u1 = -dist * s, dist * c  # F = I + u e_yawᵀ
        xx += 2 * u0 * xt + u0 * u0 * tt
        xy += u0 * yt + u1 * xt + u0 * u1 * tt
        yy += 2 * u1 * yt + u1 * u1 * tt
        xt += u0 * tt
        yt += u1 * tt
        qd, qc, qt = self.increment_covariance(wheels, dt)
        # G = [[c, u0 / 2], [s, u1 / 2], [0, 1]]
        h0, h1 = 0.5 * u0, 0.5 * u1
        qx = (qd * c + qc * h0, qc * c + qt * h0)  # Q g_x
        qy = (qd * s + qc * h1, qc * s + qt * h1)
        self._cov = (
            xx + c * qx[0] + h0 * qx[1], xy + c * qy[0] + h0 * qy[1], xt + qx[1],
            yy + s * qy[0] + h1 * qy[1], yt + qy[1], tt + qt,
        )

    @property
    def cov(self) -> np.ndarray:
        """The ``(x, y, yaw)`` covariance of the odometry pose, 3x3."""
        xx, xy, xt, yy, yt, tt = self._cov
        return np.array([[xx, xy, xt], [xy, yy, yt], [xt, yt, tt]])

    def message(self, stamp: float) -> Odometry:
        xx, xy, xt, yy, yt, tt = self._cov
        return Odometry(
            stamp=stamp, x=float(self.x), y=float(self.y), yaw=float(self.yaw),
            linear_x=float(self.linear_x), angular_z=float(self.angular_z),
            pose_covariance=Odometry.planar_covariance(((xx, xy, xt), (xy, yy, yt),
                                                        (xt, yt, tt))),
        )
