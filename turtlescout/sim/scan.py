"""The Kinect depth image converted to a planar laser scan, with ``mj_multiRay``."""

from __future__ import annotations

import mujoco
import numpy as np

from turtlescout import turtlebot2 as tb
from turtlescout.msgs import LaserScan
from turtlescout.sim.model import OBSTACLE_GROUP


class DepthScanner:
    """Casts the 640 scan beams from the sensor pose at scan height.

    A beam's range is NaN when its depth along the optical axis is under
    ``SCAN_RANGE_MIN`` or over ``SCAN_RANGE_MAX``, or when it hits nothing; never inf.
    """

    def __init__(self, model: mujoco.MjModel, noise_std: float, rng: np.random.Generator):
        self.model = model
        self.noise_std = float(noise_std)
        self.rng = rng
        self.angles = tb.SCAN_ANGLE_MIN + tb.SCAN_ANGLE_INCREMENT * np.arange(tb.SCAN_BEAMS)
        self._cos = np.cos(self.angles)
        self._vec = np.zeros(3 * tb.SCAN_BEAMS)
        self._dist = np.zeros(tb.SCAN_BEAMS)
        self._geomid = np.zeros(tb.SCAN_BEAMS, dtype=np.int32)
        self._groups = np.zeros(6, dtype=np.uint8)
        self._groups[OBSTACLE_GROUP] = 1
        # Depth cut-off at the far limit, as a Euclidean distance for the widest beam.
        self._cutoff = tb.SCAN_RANGE_MAX / float(self._cos.min()) + 0.01

    def scan(self, data: mujoco.MjData, x: float, y: float, yaw: float, stamp: float) -> LaserScan:
        c, s = np.cos(yaw), np.sin(yaw)
        pnt = np.array([x + c * tb.SCAN_OFFSET_X, y + s * tb.SCAN_OFFSET_X, tb.SCAN_HEIGHT])
        world_angles = yaw + self.angles
        self._vec[0::3] = np.cos(world_angles)
        self._vec[1::3] = np.sin(world_angles)
        mujoco.mj_multiRay(
            self.model, data, pnt, self._vec, self._groups, 1, -1,
            self._geomid, self._dist, None, tb.SCAN_BEAMS, self._cutoff,
        )
        ranges = self._dist.copy()
        if self.noise_std > 0.0:
            ranges += self.rng.normal(0.0, self.noise_std, size=ranges.shape)
        depth = ranges * self._cos
        invalid = (self._geomid < 0) | (depth < tb.SCAN_RANGE_MIN) | (depth > tb.SCAN_RANGE_MAX)
        ranges[invalid] = np.nan
        ranges.flags.writeable = False  # every consumer shares it: nobody may change it
        return LaserScan(
            stamp=stamp,
            angle_min=tb.SCAN_ANGLE_MIN,
            angle_max=tb.SCAN_ANGLE_MAX,
            angle_increment=tb.SCAN_ANGLE_INCREMENT,
            range_min=tb.SCAN_RANGE_MIN,
            range_max=tb.SCAN_RANGE_MAX,
            ranges=ranges,
        )
