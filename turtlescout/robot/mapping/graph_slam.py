"""``graph``: pose-graph SLAM with loop closure, in the manner of slam_toolbox / Karto.

The pipeline, per scan the robot keeps (moved ``minimum_travel_distance`` or turned
``minimum_travel_heading`` since the last one, and ``minimum_time_interval`` later):

1. **Points.** The scan's valid beams within ``max_laser_range`` as points in the base
   frame (the sensor's mounting applied), thinned to about one per map cell.
2. **Scan matching.** The odometry's motion since the last kept scan predicts the
   pose; a correlative matcher (:mod:`.correlative_matcher`, Olson's real-time CSM with
   smearing and variance penalties) refines it against a local map: the running buffer
   (the last ``scan_buffer_size`` kept scans within ``scan_buffer_maximum_scan_distance``)
   and, as Karto links near chains, up to as many older nodes within
   ``link_scan_maximum_distance``. The match places the node and is its ``link`` edge,
   with the matcher's covariance. A poor match (response under
   ``link_match_minimum_response``, or under ``link_match_minimum_points`` points) leaves
   the node where the odometry puts it, tied by an ``odometry`` edge.
3. **Loop closure.** Older nodes within ``loop_search_maximum_distance`` that the graph
   does not already link to the new node (Karto's ``FindNearLinkedScans``) form chains
   of consecutive nodes; a chain of ``loop_match_minimum_chain_size`` is a candidate. The
   scan is matched against the chain with the wide loop search
   (:meth:`MatcherParams.loop`), then with the fine one, unpenalised; both responses must
   pass (``loop_match_minimum_response_coarse``, ``_fine``). An accepted match is a
   ``loop`` edge to the chain's nearest node, and the graph is optimised
   (:mod:`.pose_graph`: GTSAM, without robust kernels, as slam_toolbox runs Ceres
   without a loss function).
4. **The map.** Rendered from the optimised poses, as a log-odds grid
   (:class:`~.occupancy.LogOddsGrid`), at most once per ``map_update_interval``:
   scans are added as they come, and the whole map is redrawn after an optimisation
   that moved a node.

``pose()`` is the newest node's optimised pose composed with the odometry's motion
since, so the bridge's ``map -> odom`` (``pose ∘ odom⁻¹``,
:func:`turtlescout.ros.topics.map_to_odom`) is what slam_toolbox publishes.

The profile ``slam-toolbox`` has the parameters of the TurtleBot 4's
``turtlebot4_navigation`` ``slam.yaml`` (the 2026 course's), with these departures,
each measured (``benchmarks/graph_slam.py``, docs/mapping.md):

* the matcher's smear is 0.05 m, not 0.1 (on the 360° scan: pose RMSE 0.005-0.018 m
  against 0.007-0.070 m);
* loop matches must be tight along every direction
  (``loop_match_maximum_position_variance``) and may move their node at most
  ``loop_match_maximum_correction_m`` plus ``_per_m`` of the path since the chain
  (parallel corridors look alike to the lidar too);
* for a narrow scan (the Kinect's 60°), a match uses only the points its local map
  could have seen (:meth:`GraphSlamMapper._seen_by`), and a loop is matched with the
  running buffer's view, not one scan's (:meth:`GraphSlamMapper._recent_view`).

On the 60° scan the mapper stays behind ``gmapping-plus-fast``: one view of a wall or a
corridor fits many places, so matches slide and loops alias (docs/mapping.md).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from turtlescout.descriptions import RobotDescription
from turtlescout.geometry import Pose2D, wrap_angle
from turtlescout.msgs import BumperStates, LaserScan, OccupancyGrid, Odometry
from turtlescout.robot.body import scan_bearings
from turtlescout.robot.mapping.correlative_matcher import (
    Match,
    MatcherParams,
    ResponseGrid,
    match_scan,
)
from turtlescout.robot.mapping.occupancy import LogOddsGrid, beam_stride, sensor_pose
from turtlescout.robot.mapping.pose_graph import EdgeKind, PoseGraph

# A redraw of the whole map follows an optimisation that moved a node this far.
REDRAW_SHIFT_M = 0.01


@dataclass(frozen=True)
class GraphSlamParams:
    """slam_toolbox's parameters (names as in its ``slam.yaml``), distances in m, angles
    in rad, times in s."""

    resolution: float = 0.05
    size_m: float = 20.0
    max_laser_range: float = 12.0
    minimum_travel_distance: float = 0.1
    minimum_travel_heading: float = 0.1
    minimum_time_interval: float = 0.5
    map_update_interval: float = 1.0
    scan_buffer_size: int = 10
    link_scan_maximum_distance: float = 1.5
    link_match_minimum_response: float = 0.1
    # Not slam_toolbox's: fewer points than this (after a narrow scan's overlap mask)
    # are no match, and the odometry places the node.
    link_match_minimum_points: int = 30
    scan_buffer_maximum_scan_distance: float = 10.0
    do_loop_closing: bool = True
    loop_search_maximum_distance: float = 3.0
    loop_match_minimum_chain_size: int = 10
    loop_match_minimum_response_coarse: float = 0.35
    loop_match_minimum_response_fine: float = 0.45
    loop_match_maximum_variance_coarse: float = 3.0
    # Not slam_toolbox's: the largest position variance (m², along any direction) of
    # both loop matches. A corridor seen by a narrow scan matches anywhere along itself,
    # and Karto's coarse bound (3 m² along x or y) lets such a match close a wrong loop.
    loop_match_maximum_position_variance: float = 0.01
    # Not slam_toolbox's: how far a loop may move the scan's node, ``m + per_m x`` the
    # path since the chain's node (``narrow_per_m`` for a scan that is not all around).
    # A 360° scan's chains drift under 0.1 % of their path, a 60° scan's some 5 %;
    # parallel corridors and a room's walls alias by 1-5 m.
    loop_match_maximum_correction_m: float = 0.3
    loop_match_maximum_correction_per_m: float = 0.02
    loop_match_maximum_correction_narrow_per_m: float = 0.08
    # Not slam_toolbox's: the deviations of the odometry edge that ties a node without a
    # match, ``sigma + per_m d + per_rad |dθ|`` for a motion of ``d`` m and ``dθ`` rad.
    odometry_sigma_m: float = 0.01
    odometry_sigma_m_per_m: float = 0.05
    odometry_sigma_rad: float = 0.002
    odometry_sigma_rad_per_m: float = 0.02
    odometry_sigma_rad_per_rad: float = 0.02
    matcher: MatcherParams = field(default_factory=MatcherParams)
    loop_matcher: MatcherParams = field(default_factory=MatcherParams.loop)


SLAM_TOOLBOX = GraphSlamParams()
PROFILES: dict[str, tuple[GraphSlamParams, str]] = {
    "graph": (SLAM_TOOLBOX, "slam-toolbox"),
}


@dataclass
class GraphStats:
    """Counters for the run's metrics and benchmarks."""

    nodes: int = 0
    poor_matches: int = 0
    loop_closures: int = 0
    loop_candidates: int = 0
    redraws: int = 0


@dataclass(frozen=True)
class KeptScan:
    """A node's scan: its points in the base frame, and the time it was taken."""

    stamp: float
    points: np.ndarray  # (n, 2), base frame
    scan: LaserScan


def make_graph(name: str, seed: int, robot: RobotDescription) -> GraphSlamMapper:
    """The built-in mapper ``name`` of :data:`PROFILES` for ``robot`` (``seed``: unused,
    the pipeline draws nothing at random)."""
    params, profile = PROFILES[name]
    return GraphSlamMapper(params, robot=robot, name=name, profile=profile)


class GraphSlamMapper:
    """Pose-graph SLAM (see the module docstring)."""

    def __init__(self, params: GraphSlamParams = SLAM_TOOLBOX, *, robot: RobotDescription,
                 name: str = "graph", profile: str | None = "slam-toolbox"):
        self.params = params
        self.robot = robot
        self.name = name
        self.profile = profile
        self.graph = PoseGraph(robust_loops=False)  # slam_toolbox: no loss function
        self.scans: list[KeptScan] = []
        self._neighbours: list[list[int]] = []  # the graph's adjacency, for loop search
        self.stats = GraphStats()
        self.map = LogOddsGrid(params.size_m, params.resolution)
        self._max_range = min(params.max_laser_range, robot.scan.range_max)
        self._odom: Odometry | None = None
        self._node_odom: Pose2D | None = None  # the odometry at the newest node
        self._last_stamp = -math.inf
        self._drawn = 0  # nodes already in self.map
        self._redraw = False
        self._published = -math.inf
        self._grid: OccupancyGrid | None = None
        self._stamp = 0.0

    # -- the Mapper interface -----------------------------------------------------------
    def update(self, scan: LaserScan | None, odom: Odometry, bumpers: BumperStates) -> None:
        self._odom = odom
        if scan is not None and self._due(odom, scan.stamp):
            self._process(scan, odom)
        stamp = scan.stamp if scan is not None else odom.stamp
        if stamp - self._published >= self.params.map_update_interval:
            self._publish(stamp)

    def grid(self) -> OccupancyGrid:
        if self._grid is None:
            self._publish(self._stamp)
        assert self._grid is not None
        return self._grid

    def pose(self) -> Pose2D | None:
        """The newest node's pose composed with the odometry's motion since."""
        if self._odom is None or self._node_odom is None or not len(self.graph):
            return None if self._odom is None else _odom_pose(self._odom)
        x, y, yaw = self.graph.poses[-1]
        moved = self._node_odom.relative(_odom_pose(self._odom))
        return Pose2D(float(x), float(y), float(yaw)).compose(moved)

    def trajectory(self) -> np.ndarray:
        """``(n, 4)`` rows ``t, x, y, yaw`` of the nodes' optimised poses."""
        if not self.scans:
            return np.zeros((0, 4))
        t = np.array([s.stamp for s in self.scans])
        return np.column_stack([t, self.graph.poses])

    @property
    def loop_closures(self) -> int:
        """Loop-closure edges accepted so far."""
        return self.stats.loop_closures

    def loop_segments(self) -> list[tuple[float, float, float, float, float]]:
        """The loop-closure edges: ``t`` (when the later node was kept) and both nodes'
        ``x, y`` at their optimised poses (map frame)."""
        poses = self.graph.poses
        rows = []
        for e in self.graph.loop_edges():
            t = self.scans[e.j].stamp if e.j < len(self.scans) else self._last_stamp
            (x0, y0), (x1, y1) = poses[e.i, :2], poses[e.j, :2]
            rows.append((float(t), float(x0), float(y0), float(x1), float(y1)))
        return rows

    # -- keeping scans ------------------------------------------------------------------
    def _due(self, odom: Odometry, stamp: float) -> bool:
        p = self.params
        if self._node_odom is None:
            return True
        if stamp - self._last_stamp < p.minimum_time_interval:
            return False
        moved = self._node_odom.relative(_odom_pose(odom))
        return (math.hypot(moved.x, moved.y) >= p.minimum_travel_distance
                or abs(moved.yaw) >= p.minimum_travel_heading)

    def _points(self, scan: LaserScan) -> np.ndarray:
        """The valid beams' end points in the base frame, about one per map cell."""
        spec = self.robot.scan
        r = np.asarray(scan.ranges, dtype=float)
        a = scan_bearings(scan, spec)
        ok = np.isfinite(r) & (r >= spec.range_min) & (r <= self._max_range)
        if not ok.any():
            return np.zeros((0, 2))
        r, a = r[ok], a[ok]
        x = spec.offset_x + r * np.cos(a)
        y = r * np.sin(a)
        cells = np.floor(np.column_stack([x, y]) / self.params.resolution).astype(np.int64)
        i, j = cells[:, 0] - cells[:, 0].min(), cells[:, 1] - cells[:, 1].min()
        # each cell's first beam (one key a cell: unique(axis=0) is many times slower)
        _, first = np.unique(i * (int(j.max()) + 1) + j, return_index=True)
        keep = np.sort(first)
        return np.column_stack([x[keep], y[keep]])

    def _process(self, scan: LaserScan, odom: Odometry) -> None:
        p = self.params
        here = _odom_pose(odom)
        points = self._points(scan)
        if not len(self.graph):
            self.graph.add_node(np.array(here.as_tuple()))
            self._neighbours.append([])
        else:
            x, y, yaw = self.graph.poses[-1]
            last = Pose2D(float(x), float(y), float(yaw))
            assert self._node_odom is not None
            moved = self._node_odom.relative(here)
            match = self._link_match(points, last.compose(moved))
            j = self.graph.add_node(np.array(last.compose(moved).as_tuple()))
            self._neighbours.append([])
            if match is None or match.response < p.link_match_minimum_response:
                # Karto's edges are matches only; without one, the odometry ties the node
                self.stats.poor_matches += 1
                self._add_edge(j - 1, j, moved, self._odometry_covariance(moved), "odometry")
            else:
                matched = Pose2D(*(float(v) for v in match.pose))
                self._add_edge(j - 1, j, last.relative(matched),
                               _in_frame(match.covariance, matched.yaw), "link")
                self.graph.set_guess(j, match.pose)
            if p.do_loop_closing:
                self._close_loops(j, points)
        self.scans.append(KeptScan(scan.stamp, points, scan))
        self._node_odom = here
        self._last_stamp = scan.stamp
        self.stats.nodes = len(self.graph)

    def _odometry_covariance(self, moved: Pose2D) -> np.ndarray:
        """The odometry edge's covariance for the motion ``moved`` (the params' model)."""
        p = self.params
        d, turn = math.hypot(moved.x, moved.y), abs(moved.yaw)
        s_xy = p.odometry_sigma_m + p.odometry_sigma_m_per_m * d
        s_th = (p.odometry_sigma_rad + p.odometry_sigma_rad_per_m * d
                + p.odometry_sigma_rad_per_rad * turn)
        return np.diag([s_xy**2, s_xy**2, s_th**2])

    # -- matching -------------------------------------------------------------------------
    def _world_points(self, nodes: Sequence[int] | np.ndarray) -> np.ndarray:
        """The kept scans' points of ``nodes``, in the map frame at their optimised poses."""
        poses = self.graph.poses
        out = []
        for k in nodes:
            pts = self.scans[k].points
            x, y, yaw = poses[k]
            c, s = math.cos(yaw), math.sin(yaw)
            out.append(np.column_stack([x + c * pts[:, 0] - s * pts[:, 1],
                                        y + s * pts[:, 0] + c * pts[:, 1]]))
        return np.concatenate(out) if out else np.zeros((0, 2))

    def _link_match(self, points: np.ndarray, prior: Pose2D) -> Match | None:
        """The scan matched against the running buffer's local map (step 2)."""
        p = self.params
        n = len(self.scans)
        poses = self.graph.poses
        dist = np.hypot(poses[:, 0] - prior.x, poses[:, 1] - prior.y)
        running = np.arange(n) >= n - p.scan_buffer_size
        # ... and, as Karto links near chains, the older nodes nearest the prior
        near = np.flatnonzero(~running & (dist <= p.link_scan_maximum_distance))
        near = near[np.argsort(dist[near], kind="stable")[:p.scan_buffer_size]]
        recent = sorted({*np.flatnonzero(running & (dist <= p.scan_buffer_maximum_scan_distance))
                         .tolist(), *near.tolist()})
        if not recent or not len(points):
            return None
        if not self.robot.scan.all_around:
            points = points[self._seen_by(recent, points, prior)]
        if not len(points) or len(points) < p.link_match_minimum_points:
            return None
        grid = ResponseGrid.from_points(self._world_points(recent),
                                        p.matcher.search_resolution,
                                        p.matcher.smear_deviation,
                                        margin=p.matcher.search_half_width)
        return match_scan(grid, points, np.array(prior.as_tuple()), p.matcher)

    def _seen_by(self, nodes: list[int], points: np.ndarray, prior: Pose2D) -> np.ndarray:
        """Which base-frame ``points``, placed at ``prior``, lie in the field of view of
        some of ``nodes``' scans.

        A narrow scan's points beyond the local map's view have nothing to match, but
        the smear around the map's last points pulls the nearest of them in: turning
        into new ground, the match lags the turn (a Kinect's 60° scan lost about 0.3 rad
        a turn so). Only the points the map could have seen are matched.
        """
        spec = self.robot.scan
        c, s = math.cos(prior.yaw), math.sin(prior.yaw)
        wx = prior.x + c * points[:, 0] - s * points[:, 1]
        wy = prior.y + s * points[:, 0] + c * points[:, 1]
        poses = self.graph.poses[nodes]
        sx = poses[:, 0] + spec.offset_x * np.cos(poses[:, 2])
        sy = poses[:, 1] + spec.offset_x * np.sin(poses[:, 2])
        dx, dy = wx[None, :] - sx[:, None], wy[None, :] - sy[:, None]
        bearing = wrap_angle(np.arctan2(dy, dx) - (poses[:, 2] + spec.offset_yaw)[:, None])
        seen = ((bearing >= spec.angle_min) & (bearing <= spec.angle_max)
                & (np.hypot(dx, dy) <= self._max_range))
        return np.asarray(seen.any(axis=0))

    def _add_edge(self, i: int, j: int, measured: Pose2D, cov: np.ndarray,
                  kind: EdgeKind) -> None:
        self.graph.add_edge(i, j, np.array(measured.as_tuple()), cov, kind)
        self._neighbours[i].append(j)
        self._neighbours[j].append(i)

    def _near_linked(self, j: int, reach: float) -> set[int]:
        """Karto's ``FindNearLinkedScans``: the nodes that a walk along the graph's edges
        from node ``j`` reaches without leaving the disc of radius ``reach`` about it."""
        poses = self.graph.poses
        centre = poses[j, :2]
        seen, todo = {j}, [j]
        while todo:
            k = todo.pop()
            for m in self._neighbours[k]:
                if m not in seen and math.dist(poses[m, :2], centre) <= reach:
                    seen.add(m)
                    todo.append(m)
        return seen

    def _loop_candidates(self, j: int) -> list[np.ndarray]:
        """Karto's ``FindPossibleLoopClosure``: runs of consecutive older nodes within
        ``loop_search_maximum_distance`` of node ``j`` that the graph does not already
        link to it, each at least ``loop_match_minimum_chain_size`` long."""
        p = self.params
        poses = self.graph.poses
        near = (np.hypot(poses[:j, 0] - poses[j, 0], poses[:j, 1] - poses[j, 1])
                <= p.loop_search_maximum_distance)
        if not near.any():
            return []
        linked = self._near_linked(j, p.loop_search_maximum_distance)
        near[[k for k in linked if k < j]] = False
        return [c for c in _chains(np.flatnonzero(near))
                if len(c) >= p.loop_match_minimum_chain_size]

    def _recent_view(self, j: int, points: np.ndarray) -> np.ndarray:
        """Node ``j``'s ``points`` and the running buffer's before it, in node ``j``'s
        frame: what a narrow scan matches a loop with. One 60° view of a wall fits
        anywhere along any wall of an old chain's map, often tightly enough to pass both
        loop thresholds; the last few scans' wider view seldom does."""
        first = max(0, j - self.params.scan_buffer_size + 1)
        world = self._world_points(range(first, j))
        x, y, yaw = self.graph.poses[j]
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = world[:, 0] - x, world[:, 1] - y
        return np.concatenate([points, np.column_stack([c * dx + s * dy, -s * dx + c * dy])])

    def _close_loops(self, j: int, points: np.ndarray) -> None:
        """Try to close a loop from node ``j`` to an older chain (step 3)."""
        p = self.params
        if not len(points):
            return
        candidates = self._loop_candidates(j)
        if candidates and not self.robot.scan.all_around:
            points = self._recent_view(j, points)
        for chain in candidates:
            poses = self.graph.poses
            self.stats.loop_candidates += 1
            world = self._world_points(chain)
            loop = p.loop_matcher
            coarse = match_scan(
                ResponseGrid.from_points(world, loop.search_resolution, loop.smear_deviation,
                                         margin=loop.search_half_width),
                points, poses[j].copy(), loop)
            if (coarse.response < p.loop_match_minimum_response_coarse
                    or max(coarse.covariance[0, 0], coarse.covariance[1, 1])
                    > p.loop_match_maximum_variance_coarse
                    or _spread(coarse) > p.loop_match_maximum_position_variance):
                continue
            fine_params = replace(p.matcher, penalize=False)
            fine = match_scan(
                ResponseGrid.from_points(world, fine_params.search_resolution,
                                         fine_params.smear_deviation,
                                         margin=fine_params.search_half_width),
                points, coarse.pose, fine_params)
            if (fine.response < p.loop_match_minimum_response_fine
                    or _spread(fine) > p.loop_match_maximum_position_variance):
                continue
            nearest = int(chain[int(np.argmin(np.hypot(poses[chain, 0] - fine.pose[0],
                                                       poses[chain, 1] - fine.pose[1])))])
            path = float(np.hypot(*np.diff(poses[nearest:j + 1, :2], axis=0).T).sum())
            per_m = (p.loop_match_maximum_correction_per_m if self.robot.scan.all_around
                     else p.loop_match_maximum_correction_narrow_per_m)
            if math.dist(fine.pose[:2], poses[j, :2]) > (p.loop_match_maximum_correction_m
                                                        + per_m * path):
                continue
            anchor = Pose2D(*(float(v) for v in poses[nearest]))
            matched = Pose2D(*(float(v) for v in fine.pose))
            self._add_edge(nearest, j, anchor.relative(matched),
                           _in_frame(fine.covariance, matched.yaw), "loop")
            self.stats.loop_closures += 1
            after = self.graph.optimize()
            if np.max(np.hypot(*(after[:, :2] - poses[:, :2]).T)) > REDRAW_SHIFT_M:
                self._redraw = True
            return  # one loop per kept scan: the next scan finds the rest

    # -- the map ----------------------------------------------------------------------
    def _publish(self, stamp: float) -> None:
        if self._redraw:
            self.map = LogOddsGrid(self.params.size_m, self.params.resolution)
            self._drawn = 0
            self._redraw = False
            self.stats.redraws += 1
        poses = self.graph.poses
        for k in range(self._drawn, len(self.scans)):
            x, y, yaw = (float(v) for v in poses[k])
            scan = self.scans[k].scan
            self.map.integrate(*sensor_pose(x, y, yaw, self.robot.scan), scan,
                               beam_stride(self.map.resolution, scan))
        self._drawn = len(self.scans)
        self._stamp = stamp
        self._published = stamp
        self._grid = self.map.to_message(stamp, "map")


def _odom_pose(odom: Odometry) -> Pose2D:
    return Pose2D(odom.x, odom.y, odom.yaw)


def _in_frame(covariance: np.ndarray, yaw: float) -> np.ndarray:
    """A map-frame pose covariance expressed in a frame turned by ``yaw``."""
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    return rot @ covariance @ rot.T


def _spread(match: Match) -> float:
    """A match's largest position variance, along any direction (m²)."""
    return float(np.linalg.eigvalsh(match.covariance[:2, :2]).max())


def _chains(nodes: np.ndarray) -> list[np.ndarray]:
    """``nodes`` (sorted indices) split into runs of consecutive indices."""
    if not len(nodes):
        return []
    breaks = np.flatnonzero(np.diff(nodes) > 1) + 1
    return np.split(nodes, breaks)
