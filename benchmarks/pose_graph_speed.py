"""Milliseconds per ``PoseGraph.optimize()`` (turtlescout/robot/mapping/pose_graph.py).

    python3 benchmarks/pose_graph_speed.py [--nodes 500] [--loops 20] [--repeats 5]

A robot drives laps of a 4 m x 3 m rectangle, a node every 0.1 m, with noisy odometry
(a link edge per node, a heading drift of 0.005 rad a node); ``--loops`` loop edges tie
nodes of later laps to the same place on the first, spread over the run. Two timings,
with and without the robust loop kernels:

- ``incremental``: as the mapper uses it, an ``optimize()`` after each loop edge is
  added, the nodes between them added with dead-reckoned guesses (mean and worst);
- ``full``: the finished graph (``--nodes`` nodes, ``--loops`` loops) optimised again
  from the dead-reckoned guesses (median of ``--repeats``).

Not a test: timings depend on the machine (the target: well under 50 ms for 500 nodes
and 20 loops).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from turtlescout.geometry import Pose2D
from turtlescout.robot.mapping.pose_graph import PoseGraph

WIDTH, HEIGHT, STEP = 4.0, 3.0, 0.1
LINK_COV = np.diag([0.02**2, 0.02**2, 0.01**2])
LOOP_COV = np.diag([0.01**2, 0.01**2, 0.005**2])


def lap_pose(s: float) -> Pose2D:
    """The true pose at arc length ``s`` round the rectangle (corners turned sharply)."""
    s %= 2 * (WIDTH + HEIGHT)
    sides = ((WIDTH, (0.0, 0.0), 0.0), (HEIGHT, (WIDTH, 0.0), np.pi / 2),
             (WIDTH, (WIDTH, HEIGHT), np.pi), (HEIGHT, (0.0, HEIGHT), -np.pi / 2))
    for length, start, yaw in sides:
        if s < length:
            return Pose2D(start[0] + s * np.cos(yaw), start[1] + s * np.sin(yaw), yaw)
        s -= length
    raise AssertionError("unreachable")


def drive(nodes: int, loops: int, robust: bool, seed: int = 0) -> tuple[PoseGraph, list[float]]:
    """Build the graph as a mapper would, optimising after each loop; the times (ms)."""
    rng = np.random.default_rng(seed)
    truth = [lap_pose(k * STEP) for k in range(nodes)]
    lap = int(round(2 * (WIDTH + HEIGHT) / STEP))
    # Loop edges from the later laps' nodes back to the first lap, evenly spread.
    sources = set(np.linspace(lap + 5, nodes - 1, loops).astype(int).tolist())
    graph = PoseGraph(robust_loops=robust)
    graph.add_node([truth[0].x, truth[0].y, truth[0].yaw])
    times = []
    for k in range(1, nodes):
        r = truth[k - 1].relative(truth[k])
        z = np.array([r.x, r.y, r.yaw]) + rng.normal(0, [0.01, 0.01, 0.005]) + [0, 0, 0.005]
        last = Pose2D(*graph.poses[-1]).compose(Pose2D(*z))
        graph.add_node([last.x, last.y, last.yaw])
        graph.add_edge(k - 1, k, z, LINK_COV, "link")
        if k in sources:
            m = truth[k].relative(truth[k % lap])
            graph.add_edge(k, k % lap, [m.x, m.y, m.yaw], LOOP_COV, "loop")
            start = time.perf_counter()
            graph.optimize()
            times.append(1e3 * (time.perf_counter() - start))
    return graph, times


def dead_reckoned(graph: PoseGraph) -> PoseGraph:
    """A new graph with ``graph``'s edges, its guesses composed along the link edges."""
    again = PoseGraph(robust_loops=graph.robust_loops)
    pose = Pose2D(*graph.poses[0])
    again.add_node([pose.x, pose.y, pose.yaw])
    for edge in graph.edges:
        if edge.kind == "link":
            pose = pose.compose(Pose2D(*edge.measurement))
            again.add_node([pose.x, pose.y, pose.yaw])
    for edge in graph.edges:
        again.add_edge(edge.i, edge.j, edge.measurement, edge.covariance, edge.kind)
    return again


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", type=int, default=500)
    parser.add_argument("--loops", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    for robust in (True, False):
        graph, times = drive(args.nodes, args.loops, robust)
        full = []
        for _ in range(args.repeats):
            again = dead_reckoned(graph)
            start = time.perf_counter()
            again.optimize()
            full.append(1e3 * (time.perf_counter() - start))
        print(f"robust_loops={robust!s:5}  {len(graph)} nodes, {len(graph.loop_edges())} loops:"
              f"  incremental {statistics.mean(times):.1f} ms mean, {max(times):.1f} ms worst"
              f" ({len(times)} optimize calls);  full {statistics.median(full):.1f} ms median")


if __name__ == "__main__":
    main()
