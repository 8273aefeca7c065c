"""GMapping's odometry motion model, for all particles at once.

The odometry increment ``δ = odom_old⁻¹ ∘ odom_new`` (in the old robot frame) is
perturbed with zero-mean Gaussian noise whose standard deviation grows linearly with
the motion, then composed onto every particle (OpenSLAM GMapping,
``MotionModel::drawFromMotion``)::

    sigma_x = srr |δx| + str |δθ| + 0.3 srr |δy|
    sigma_y = srr |δy| + str |δθ| + 0.3 srr |δx|
    sigma_θ = stt |δθ| + srt √(δx² + δy²)

As in GMapping's code, ``str`` (named "rotation from translation" in the ROS docs)
scales the translation noise caused by turning, and ``srt`` the heading noise caused
by driving. ``sigma_θ`` can be capped (``max_sigma_yaw``): the filter caps it at what
the odometry itself reports for the increment's yaw.
"""

from __future__ import annotations

import math

import numpy as np

from turtlescout.geometry import Pose2D, wrap_angle


def relative(old: tuple[float, float, float], new: tuple[float, float, float]) -> np.ndarray:
    """``old⁻¹ ∘ new``: pose ``new`` expressed in the frame of pose ``old``."""
    return np.array(Pose2D(*old).relative(Pose2D(*new)).as_tuple())


def compose(poses: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """``poses ∘ delta`` for ``(n, 3)`` poses and a ``(3,)`` or ``(n, 3)`` increment."""
    delta = np.broadcast_to(delta, poses.shape)
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    out = np.empty_like(poses)
    out[:, 0] = poses[:, 0] + c * delta[:, 0] - s * delta[:, 1]
    out[:, 1] = poses[:, 1] + s * delta[:, 0] + c * delta[:, 1]
    out[:, 2] = wrap_angle(poses[:, 2] + delta[:, 2])
    return out


def sample_motion(
    poses: np.ndarray,
    delta: np.ndarray,
    srr: float,
    srt: float,
    str_: float,
    stt: float,
    rng: np.random.Generator,
    max_sigma_yaw: float = math.inf,
) -> np.ndarray:
    """Draw every particle's new pose from the odometry increment ``delta``.

    Parameters
    ----------
    poses : (n, 3) array
        Particle poses ``x, y, θ`` in the map frame.
    delta : (3,) array
        Odometry increment in the old robot frame (see :func:`relative`).
    srr, srt, str_, stt : float
        GMapping's odometry noise coefficients (see the module docstring).
    rng : numpy.random.Generator
        The filter's random source.
    max_sigma_yaw : float
        Cap on ``sigma_θ`` (rad).

    Returns
    -------
    (n, 3) array
        The sampled poses.
    """
    dx, dy, dth = (abs(float(v)) for v in delta)
    sxy = 0.3 * srr
    sigma = np.array([
        srr * dx + str_ * dth + sxy * dy,
        srr * dy + str_ * dth + sxy * dx,
        min(stt * dth + srt * math.hypot(dx, dy), max_sigma_yaw),
    ])
    noisy = delta + rng.standard_normal((len(poses), 3)) * sigma
    return compose(poses, noisy)
