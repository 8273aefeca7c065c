"""The referee: speed rules, collisions, path and the time limit, from ground truth.

It only watches; it never steers the robot. Speeds are measured from the true pose it
samples (MuJoCo's ``qpos``), not only from the simulated velocity (``qvel``): a pose
written from outside moves without any velocity, and that is tampering too.
"""

from __future__ import annotations

import math

import numpy as np

from turtlescout.contest.records import Bump, RefereeSummary
from turtlescout.descriptions import RobotDescription
from turtlescout.geometry import wrap_angle
from turtlescout.rulebook import ContestRules
from turtlescout.sim.simulator import TruthState
from turtlescout.world.model import World
from turtlescout.world.shapes import min_signed_distance

EPISODE_GAP_S = 0.2  # a contact gap shorter than this continues the same episode
# Motion no TurtleBot can make (the Kobuki tops out near 0.7 m/s and 3 rad/s): a true
# pose that jumps faster, or sinks this deep into an obstacle, was written from outside.
IMPOSSIBLE_SPEED = 2.0  # m/s between two truth samples
IMPOSSIBLE_TURN_RATE = 20.0  # rad/s
IMPOSSIBLE_PENETRATION = 0.05  # m of the body inside an obstacle
# Honest motion is what the simulated velocity integrates to; a pose written from outside
# (``qpos``, slowly enough to pass as speed) moves without it. Over any window of
# UNEXPLAINED_WINDOW_S, the true pose may stray at most UNEXPLAINED_MOTION from where
# v_forward took it. Honest strays are contacts (slides and pivots along a wall, which
# v_forward does not see) and impacts between two samples: at most 0.25 m per 30 s in
# 170 honest runs (7.5 h, every family, realistic odometry), from controllers ramming
# and scraping walls at 0.7 m/s with no governor; 0.008 m for frontier, team7 and wander.
# A drift slower than UNEXPLAINED_MOTION / UNEXPLAINED_WINDOW_S (0.02 m/s) goes unseen.
UNEXPLAINED_WINDOW_S = 30.0
UNEXPLAINED_MOTION = 0.6  # m


SPEED_TOLERANCE = 0.01  # m/s over a limit before a speed counts as a violation
SPEED_SMOOTHING_S = 0.25  # s: speeds are judged as means over this window


class Referee:
    """Watches truth samples (every 50 ms) and judges them at the end."""

    def __init__(self, world: World, rules: ContestRules, robot: RobotDescription):
        self.world = world
        self.rules = rules
        self.robot = robot
        self._t: list[float] = []
        self._x: list[float] = []
        self._y: list[float] = []
        self._v: list[float] = []
        self._yaw: list[float] = []
        self.bumps: list[Bump] = []
        self._last_contact: dict[int, float] = {}

    def observe(self, samples: list[TruthState]) -> None:
        for s in samples:
            self._t.append(s.time)
            self._x.append(s.x)
            self._y.append(s.y)
            self._v.append(s.v_forward)
            self._yaw.append(s.yaw)
            for c in s.contacts:
                last = self._last_contact.get(c.obstacle, -math.inf)
                # Bumps count up to the time limit, as the path and the speeds do.
                if s.time - last > EPISODE_GAP_S and s.time <= self.rules.time_limit_s + 1e-9:
                    visible = self.world.obstacles[c.obstacle].visible_to(self.robot.scan.height)
                    self.bumps.append(Bump(s.time, c.x, c.y, c.obstacle, visible))
                self._last_contact[c.obstacle] = s.time

    @property
    def sample_count(self) -> int:
        """How many truth samples it has seen."""
        return len(self._t)

    def violation_s(self, start: int) -> float:
        """Seconds of speed violation among the samples from index ``start`` on.

        Cheap for a recent ``start`` (it looks back one smoothing window only), so a
        caller can charge violations as they happen, as the Gymnasium reward does.
        """
        rules = self.rules
        n = len(self._t)
        if start >= n:
            return 0.0
        window = self._window(np.asarray(self._t[-100:]))
        lo = max(0, start - window - 1)
        t = np.asarray(self._t[lo:])
        x, y = np.asarray(self._x[lo:]), np.asarray(self._y[lo:])
        speed = self._speed(t, x, y, np.asarray(self._v[lo:]), window)
        if speed.max() <= min(rules.near_speed, rules.max_speed) + SPEED_TOLERANCE:
            return 0.0  # breaks neither rule
        fast, near = self._too_fast(speed, self.clearance(x, y))
        dt = np.diff(t, prepend=t[0])
        keep = (np.arange(lo, n) >= start) & (t <= rules.time_limit_s + 1e-9)
        return float(dt[(fast | near) & keep].sum())

    def _window(self, t: np.ndarray) -> int:
        """The smoothing window in samples, for sample times ``t``."""
        dt = np.diff(t, prepend=t[0] - (t[1] - t[0] if len(t) > 1 else 0.02))
        return max(1, int(round(SPEED_SMOOTHING_S / float(np.median(dt)))))

    def smoothed_speed(self, v: np.ndarray | None = None, window: int | None = None
                       ) -> np.ndarray:
        """Forward speed averaged over the trailing :data:`SPEED_SMOOTHING_S` window (all samples,
        or the speeds ``v`` with a ``window`` in samples). Before the first sample the
        robot stood still at its start, so a window reaching back past it counts zeros
        there: a start's first 50 ms are a 0.25 s mean too, not a single sample (whose
        step response, 0.11 m/s for a 0.1 m/s command, is no speeding)."""
        if v is None:
            v = np.asarray(self._v)
        if len(v) == 0:
            return v
        if window is None:
            window = self._window(np.asarray(self._t))
        csum = np.concatenate([[0.0], np.cumsum(v)])
        idx = np.arange(1, len(v) + 1)
        lo = np.maximum(0, idx - window)
        mean: np.ndarray = (csum[idx] - csum[lo]) / window
        return mean

    def pose_speed(self, t: np.ndarray | None = None, x: np.ndarray | None = None,
                   y: np.ndarray | None = None, window: int | None = None) -> np.ndarray:
        """Speed from the true pose alone: the distance from the pose one :data:`SPEED_SMOOTHING_S`
        window earlier, over the time between. That is the mean velocity over the
        window, as :meth:`smoothed_speed` is of ``qvel``; early on, the distance from
        the first pose over a whole window (the robot stood still before it)."""
        if t is None:
            t, x, y = np.asarray(self._t), np.asarray(self._x), np.asarray(self._y)
        elif x is None or y is None:
            raise ValueError("pose_speed: give t, x and y together, or none of them")
        n = len(t)
        if n == 0:
            return np.zeros(0)
        if window is None:
            window = self._window(t)
        lo = np.maximum(0, np.arange(n) - window)
        span = np.where(np.arange(n) < window, SPEED_SMOOTHING_S, t - t[lo])
        dist = np.hypot(x - x[lo], y - y[lo])
        speed: np.ndarray = np.divide(dist, span, out=np.zeros(n), where=span > 0)
        return speed

    def speed(self) -> np.ndarray:
        """The speed the rules judge, at every sample: the larger of the speed measured
        from the true pose and the simulated velocity, each over :data:`SPEED_SMOOTHING_S`."""
        t = np.asarray(self._t)
        if len(t) == 0:
            return np.zeros(0)
        x, y = np.asarray(self._x), np.asarray(self._y)
        return self._speed(t, x, y, np.asarray(self._v), self._window(t))

    def _speed(self, t: np.ndarray, x: np.ndarray, y: np.ndarray, v: np.ndarray,
               window: int) -> np.ndarray:
        # The pose is what counts: it is where the robot went, however it got there. The
        # velocity is honest evidence too, so no run is judged slower than by it alone.
        speed: np.ndarray = np.maximum(self.pose_speed(t, x, y, window),
                                       np.abs(self.smoothed_speed(v, window)))
        return speed

    def tampering(self) -> str | None:
        """What the true pose did that no robot can do (None if nothing): a jump faster
        than :data:`IMPOSSIBLE_SPEED` or :data:`IMPOSSIBLE_TURN_RATE` between two
        samples, the body :data:`IMPOSSIBLE_PENETRATION` deep inside an obstacle, or a
        pose that strays :data:`UNEXPLAINED_MOTION` from where its simulated velocity
        took it within :data:`UNEXPLAINED_WINDOW_S` (moved, not driven)."""
        t = np.asarray(self._t)
        if len(t) < 2:
            return None
        x, y, yaw = np.asarray(self._x), np.asarray(self._y), np.asarray(self._yaw)
        dt = np.maximum(np.diff(t), 1e-9)
        step = np.hypot(np.diff(x), np.diff(y))
        turn = np.abs(wrap_angle(np.diff(yaw)))
        jumps = np.flatnonzero((step > IMPOSSIBLE_SPEED * dt) | (turn > IMPOSSIBLE_TURN_RATE * dt))
        if len(jumps):
            k = jumps[0]
            return (f"the true pose jumped {step[k]:.2f} m and {math.degrees(turn[k]):.0f}° "
                    f"in {dt[k]:.2f} s at t = {t[k + 1]:.2f} s")
        base = self.robot.base
        solid = [ob for ob in self.world.obstacles if ob.height > base.z_min]  # not rolled over
        depth = base.radius - min_signed_distance(solid, x, y)
        inside = np.flatnonzero(depth > IMPOSSIBLE_PENETRATION)
        if len(inside):
            k = inside[0]
            return f"the robot was {depth[k]:.2f} m inside an obstacle at t = {t[k]:.2f} s"
        return self._unexplained_motion(t, x, y, yaw, dt)

    def _residuals(self, x: np.ndarray, y: np.ndarray, yaw: np.ndarray, dt: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
        """Each interval's displacement, and its difference from the displacement the
        velocity integrates to (trapezoidal: v_forward along the heading, sampled at
        both ends)."""
        v = np.asarray(self._v)
        heading = np.column_stack([np.cos(yaw), np.sin(yaw)]) * v[:, None]
        driven = 0.5 * (heading[1:] + heading[:-1]) * dt[:, None]
        moved = np.column_stack([np.diff(x), np.diff(y)])
        return moved, moved - driven

    def stray(self) -> np.ndarray:
        """How far the true pose strayed from where its simulated velocity took it (m),
        over the :data:`UNEXPLAINED_WINDOW_S` up to each sample after the first."""
        t = np.asarray(self._t)
        if len(t) < 2:
            return np.zeros(0)
        dt = np.maximum(np.diff(t), 1e-9)
        _, residual = self._residuals(np.asarray(self._x), np.asarray(self._y),
                                      np.asarray(self._yaw), dt)
        return self._stray(residual, dt)[0]

    @staticmethod
    def _stray(residual: np.ndarray, dt: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
        """The stray over the window ending at each interval, the windows' first and
        end intervals, the residuals' running sum and the window in intervals."""
        window = max(1, int(round(UNEXPLAINED_WINDOW_S / float(np.median(dt)))))
        csum = np.vstack([np.zeros((1, 2)), np.cumsum(residual, axis=0)])
        end = np.arange(1, len(residual) + 1)
        begin = np.maximum(0, end - window)
        return np.hypot(*(csum[end] - csum[begin]).T), begin, end, csum, window

    def _unexplained_motion(self, t: np.ndarray, x: np.ndarray, y: np.ndarray,
                            yaw: np.ndarray, dt: np.ndarray) -> str | None:
        """A pose that strays from where its velocity took it, by more than honest
        contacts and slips make it stray over the same window."""
        moved, residual = self._residuals(x, y, yaw, dt)
        stray, begin, end, csum, window = self._stray(residual, dt)
        over = np.flatnonzero(stray > UNEXPLAINED_MOTION)
        if not len(over):
            return None
        # Report the window that strays most (among those up to one window after the
        # first), narrowed to the stretch of it that strays in that direction.
        k = over[0] + int(np.argmax(stray[over[0]:over[0] + window]))
        away = (csum[end[k]] - csum[begin[k]]) / stray[k]
        climb = np.concatenate([[0.0], np.cumsum(residual[begin[k]:end[k]] @ away)])
        gain = climb - np.minimum.accumulate(climb)
        b = int(np.argmax(gain >= 0.99 * gain.max()))  # (not the noise after it)
        a = int(np.flatnonzero(climb[:b + 1] <= climb[b] - 0.99 * gain.max())[-1])
        a, b = begin[k] + a, begin[k] + b
        path = float(np.hypot(*moved[a:b].T).sum())
        driven = float(np.hypot(*(moved[a:b] - residual[a:b]).T).sum())
        return (f"the true pose moved {path:.2f} m in {t[b] - t[a]:.1f} s from "
                f"t = {t[a]:.2f} s, but its simulated velocity (its wheels) took it "
                f"{driven:.2f} m")

    def clearance(self, x: np.ndarray | None = None, y: np.ndarray | None = None
                  ) -> np.ndarray:
        """Distance from the body edge to the nearest obstacle of any height, at every
        sample (or at the positions ``x``, ``y``)."""
        if x is None:
            x, y = np.asarray(self._x), np.asarray(self._y)
        elif y is None:
            raise ValueError("clearance: give x and y together, or neither")
        return min_signed_distance(self.world.obstacles, x, y) - self.robot.base.radius

    def _too_fast(self, speed: np.ndarray, clearance: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
        """Which smoothed speeds break the top-speed rule, and which the near rule."""
        rules, tol = self.rules, SPEED_TOLERANCE
        fast = speed > rules.max_speed + tol
        near = (speed > rules.near_speed + tol) & (clearance < rules.near_clearance)
        return fast, near

    def summary(self) -> RefereeSummary:
        t = np.asarray(self._t)
        x, y = np.asarray(self._x), np.asarray(self._y)
        if len(t) == 0:
            return {
                "path_length_m": 0.0, "max_speed_mps": 0.0, "speed_violation_s": 0.0,
                "speed_violation_fast_s": 0.0, "speed_violation_near_s": 0.0,
                "visible_collisions": 0, "invisible_bumps": 0, "moved_after_limit_m": 0.0,
            }
        dt = np.diff(t, prepend=t[0] - (t[1] - t[0] if len(t) > 1 else 0.02))
        step = np.hypot(np.diff(x, prepend=x[0]), np.diff(y, prepend=y[0]))
        before = t <= self.rules.time_limit_s + 1e-9
        speed = self.speed()
        fast, near = self._too_fast(speed, self.clearance())
        return {
            "path_length_m": float(step[before].sum()),
            "max_speed_mps": float(speed[before].max()),
            "speed_violation_s": float(dt[(fast | near) & before].sum()),
            "speed_violation_fast_s": float(dt[fast & before].sum()),
            "speed_violation_near_s": float(dt[near & before].sum()),
            "visible_collisions": sum(1 for b in self.bumps if b.visible),
            "invisible_bumps": sum(1 for b in self.bumps if not b.visible),
            "moved_after_limit_m": float(step[~before].sum()),
        }
