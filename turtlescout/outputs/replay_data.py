"""Replay data: a compact record of a run, captured while it plays, for ``report.html``.

:class:`ReplayRecorder` is an always-on run observer. Every :data:`CAPTURE_PERIOD_S`
of simulated time it keeps the true pose, the robot's own pose estimate (map frame)
and a decimated scan fan; every :data:`MAP_PERIOD_S`, the map cells that changed
since the previous map capture. It
also logs events: controller status changes, bumps, coverage milestones, the end.

Map deltas are cheap to keep (a 900 s contest changes some 20 000 cells in all), and
replaying them from the start is cheap too, so no full frames are stored.
"""

from __future__ import annotations

import base64
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from turtlescout.msgs import OccupancyGrid
from turtlescout.rulebook import DEFAULT_CONTEST

if TYPE_CHECKING:
    from turtlescout.contest.observers import StepFrame
    from turtlescout.contest.records import RunConfig, RunRecord

CAPTURE_PERIOD_S = 0.2  # poses and scan at 5 Hz
MAP_PERIOD_S = 0.4  # map deltas at 2.5 Hz ...
MAP_BUDGET_CELLS = 600_000  # ... unless a restless map would pass this many per contest
MAP_PERIOD_MAX_S = 8.0
SCAN_STRIDE = 16  # 640 beams -> 40
SCAN_STEP_M = 0.025  # ranges as uint8 in 2.5 cm steps (6.4 m max); 0 = no return
OCCUPIED_MIN = 50  # grid values at or above this are occupied, 0..49 free, < 0 unknown

# Map cell codes in the replay: 0 unknown, 1 free, 2 occupied.
UNKNOWN, FREE, OCCUPIED = 0, 1, 2


@dataclass(frozen=True)
class MapGeometry:
    """Where a grid lies in its frame; a change of geometry starts a new map segment."""

    resolution: float
    origin_x: float
    origin_y: float
    rows: int
    cols: int
    frame_id: str

    @classmethod
    def of(cls, grid: OccupancyGrid) -> MapGeometry:
        rows, cols = grid.data.shape
        return cls(grid.resolution, grid.origin_x, grid.origin_y, rows, cols, grid.frame_id)


@dataclass
class MapUpdate:
    """Cells (flat indices into the segment's grid) that took new codes at a capture."""

    frame: int
    segment: int
    idx: np.ndarray
    codes: np.ndarray


@dataclass
class ReplayData:
    """Everything the HTML replay animates. Poses: true in world, estimate in map frame."""

    t: list[float] = field(default_factory=list)
    true_pose: list[tuple[float, float, float]] = field(default_factory=list)
    est_pose: list[tuple[float, float, float]] = field(default_factory=list)
    scan: list[np.ndarray] = field(default_factory=list)  # uint8 per capture
    scan_angles: np.ndarray | None = None  # rad, in the base's heading (mounting yaw added)
    scan_offset: float = 0.0  # m, the scan's origin ahead of the base centre
    segments: list[MapGeometry] = field(default_factory=list)
    updates: list[MapUpdate] = field(default_factory=list)
    events: list[dict] = field(default_factory=list)
    loops: list[list[float]] = field(default_factory=list)  # t, x0, y0, x1, y1 (map)

    def to_dict(self) -> dict:
        """JSON-ready form: numbers rounded, bulk arrays base64 (little-endian)."""
        n = len(self.t)
        n_beams = 0 if self.scan_angles is None else len(self.scan_angles)
        scan = np.zeros((n, n_beams), np.uint8)
        for k, fan in enumerate(self.scan):
            if len(fan) == n_beams:
                scan[k] = fan
        return {
            "t": [round(t, 2) for t in self.t],
            "truePose": _b64(_quantise_poses(self.true_pose, n)),
            "estPose": _b64(_quantise_poses(self.est_pose, n)),
            "poseScale": [1e-3, 1e-4],  # metres and radians per count
            "scanAngles": [] if self.scan_angles is None else
            [round(float(a), 4) for a in self.scan_angles],
            "scanStep": SCAN_STEP_M,
            "scanOffset": self.scan_offset,
            "scan": _b64(scan),
            "map": self._map_dict(),
            "events": self.events,
            "loops": self.loops,
        }

    def _map_dict(self) -> dict:
        """Segments cropped to the cells that ever changed; updates re-indexed into the crop."""
        segs: list[dict[str, Any]] = []
        crops = []
        for s, geo in enumerate(self.segments):
            cells = [u.idx for u in self.updates if u.segment == s]
            flat = np.concatenate(cells) if cells else np.zeros(0, np.int64)
            if len(flat):
                r, c = np.divmod(flat, geo.cols)
                i0, j0 = int(r.min()), int(c.min())
                h, w = int(r.max()) - i0 + 1, int(c.max()) - j0 + 1
            else:
                i0 = j0 = 0
                h = w = 1
            crops.append((i0, j0, w))
            segs.append({
                "res": geo.resolution, "ox": round(geo.origin_x + j0 * geo.resolution, 4),
                "oy": round(geo.origin_y + i0 * geo.resolution, 4), "h": h, "w": w,
                "frameId": geo.frame_id,
            })
        idx = []
        for u in self.updates:
            i0, j0, w = crops[u.segment]
            r, c = np.divmod(u.idx, self.segments[u.segment].cols)
            idx.append((r - i0) * w + (c - j0))
        big = any(s["h"] * s["w"] > 65535 for s in segs)
        dtype = np.uint32 if big else np.uint16
        cat = np.concatenate(idx).astype(dtype) if idx else np.zeros(0, dtype)
        codes = [u.codes for u in self.updates]
        return {
            "segments": segs,
            "frame": [u.frame for u in self.updates],
            "segment": [u.segment for u in self.updates],
            "count": [len(u.idx) for u in self.updates],
            "idxBytes": np.dtype(dtype).itemsize,
            "idx": _b64(cat),
            "codes": _b64(np.concatenate(codes).astype(np.uint8) if codes else np.zeros(0)),
        }


def _b64(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a).astype(a.dtype.newbyteorder("<")).tobytes()
                            ).decode("ascii")


def _quantise_poses(poses: list[tuple[float, float, float]], n: int) -> np.ndarray:
    """(n, 3) int16: millimetres and 1e-4 rad; NaN (no estimate) becomes -32768."""
    p = np.asarray(poses, dtype=float).reshape(n, 3)
    q = np.round(p * (1e3, 1e3, 1e4))
    q = np.where(np.isfinite(q), np.clip(q, -32767, 32767), -32768)
    return q.astype(np.int16)


def grid_codes(data: np.ndarray) -> np.ndarray:
    """Occupancy values (-1, 0..100) to replay codes (0 unknown, 1 free, 2 occupied)."""
    codes = np.where(data >= OCCUPIED_MIN, OCCUPIED, FREE).astype(np.uint8)
    codes[data < 0] = UNKNOWN
    return codes


class ReplayRecorder:
    """Run observer that captures :class:`ReplayData` at a few hertz.

    Parameters
    ----------
    period_s : float
        Simulated time between captures.
    map_period_s : float
        Simulated time between map captures (a multiple of ``period_s``). It doubles,
        up to :data:`MAP_PERIOD_MAX_S`, whenever the changed cells run ahead of
        :data:`MAP_BUDGET_CELLS` per contest, so that a map that keeps changing cannot
        bloat ``report.html``.
    scan_stride : int
        Keep every ``scan_stride``-th beam of the scan.
    """

    def __init__(self, period_s: float = CAPTURE_PERIOD_S, scan_stride: int = SCAN_STRIDE,
                 map_period_s: float = MAP_PERIOD_S):
        self.period_s = period_s
        self.scan_stride = scan_stride
        self.map_period_s0 = map_period_s
        self._reset()

    def _reset(self, time_limit_s: float = DEFAULT_CONTEST.rules.time_limit_s) -> None:
        self.data = ReplayData()
        self.map_period_s = self.map_period_s0
        self._time_limit = max(time_limit_s, 1.0)
        self._cells = 0
        self._next = self._next_map = 0.0
        self._status: str | None = None
        self._grid: OccupancyGrid | None = None  # the grid message seen last
        self._geometry: MapGeometry | None = None
        self._prev: np.ndarray | None = None  # flat int8 copy of the map at the last change
        self._scan_yaw = 0.0  # the scan's mounting yaw (rad), from the run's robot

    def on_start(self, config: RunConfig) -> None:
        self._reset(config.time_limit_s)
        self.data.scan_offset = config.robot.scan.offset_x
        self._scan_yaw = config.robot.scan.offset_yaw

    def on_step(self, frame: StepFrame) -> None:
        t = frame.time
        if frame.controller_status != self._status:
            self._status = frame.controller_status
            if self._status is not None:
                self._event(t, "status", self._status)
        if t < self._next - 1e-6:
            return
        self._next = t + self.period_s
        d = self.data
        obs = frame.observation
        d.t.append(t)
        d.true_pose.append((frame.truth.x, frame.truth.y, frame.truth.yaw))
        pose = obs.pose
        d.est_pose.append((pose.x, pose.y, pose.yaw) if pose else (math.nan,) * 3)
        d.scan.append(self._scan_fan(obs.scan))
        if obs.map is not None and obs.map is not self._grid and t >= self._next_map - 1e-6:
            self._grid = obs.map
            self._next_map = t + self.map_period_s
            self._map_delta(obs.map, len(d.t) - 1)
            budget = MAP_BUDGET_CELLS * max(t, 60.0) / self._time_limit
            if self._cells > budget:
                self.map_period_s = min(2 * self.map_period_s, MAP_PERIOD_MAX_S)

    def on_end(self, record: RunRecord) -> None:
        d = self.data
        if record.final_map is not None and d.t:
            self._map_delta(record.final_map, len(d.t) - 1)
        for b in record.bumps:
            ob = record.config.world.obstacles[b.obstacle]
            name = ob.name or f"obstacle {b.obstacle}"
            kind, what = ("collision", "collision with") if b.visible else ("bump", "bumped")
            self._event(b.time, kind, f"{what} {name}", x=round(b.x, 3), y=round(b.y, 3))
        m = record.metrics
        for level in (90, 95, 99):
            t = m.get(f"t{level}_s")
            if isinstance(t, float | int):
                self._event(t, "coverage", f"coverage reached {level}%")
        self._event(record.sim_time_s, "end", f"run {record.status}")
        d.loops = [[round(v, 3) for v in row] for row in record.loop_segments]
        for row in record.loop_segments:
            self._event(row[0], "loop", "loop closed")
        d.events.sort(key=lambda e: e["t"])

    def _event(self, t: float, kind: str, text: str, **extra) -> None:
        self.data.events.append({"t": round(float(t), 2), "kind": kind, "text": text, **extra})

    def _scan_fan(self, scan) -> np.ndarray:
        d = self.data
        if scan is None:
            n = 0 if d.scan_angles is None else len(d.scan_angles)
            return np.zeros(n, np.uint8)
        if d.scan_angles is None:
            d.scan_angles = scan.angles[:: self.scan_stride] + self._scan_yaw
        r = scan.ranges[:: self.scan_stride] * (1.0 / SCAN_STEP_M) + 0.5
        r[~(r < 255.5)] = 0.0  # NaN: no return (and nothing reaches 6.4 m)
        return r.astype(np.uint8)

    def _map_delta(self, grid: OccupancyGrid, frame: int) -> None:
        """Keep the cells whose code changed since the last capture."""
        geo = MapGeometry.of(grid)
        flat = np.ascontiguousarray(grid.data, dtype=np.int8).reshape(-1)
        if geo != self._geometry:  # a new map: everything known is new
            self._geometry = geo
            self.data.segments.append(geo)
            self._prev = np.full(flat.shape, OccupancyGrid.UNKNOWN, np.int8)
        prev = self._prev
        assert prev is not None  # set with the geometry
        changed = _changed_cells(flat, prev)
        if not len(changed):
            return
        new_codes = grid_codes(flat[changed])
        old_codes = grid_codes(prev[changed])
        prev[changed] = flat[changed]
        keep = new_codes != old_codes  # e.g. 60 -> 80 is still "occupied"
        if keep.any():
            self._cells += int(keep.sum())
            self.data.updates.append(MapUpdate(frame, len(self.data.segments) - 1,
                                               changed[keep], new_codes[keep]))


def _changed_cells(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Flat indices where two int8 arrays differ, comparing 8 cells at a time."""
    n8 = len(a) // 8 * 8
    words = np.flatnonzero(a[:n8].view(np.int64) != b[:n8].view(np.int64))
    idx = (words[:, None] * 8 + np.arange(8)).reshape(-1)
    tail = np.arange(n8, len(a))
    idx = np.concatenate([idx, tail]) if len(tail) else idx
    return idx[a[idx] != b[idx]]
