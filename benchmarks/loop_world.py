"""A 20 m corridor loop on ``high`` odometry noise: does the mapper close it?

    python3 benchmarks/loop_world.py [--mappers graph,gmapping-plus-fast]
                                     [--robots turtlebot4,turtlebot2] [--time-limit 600]

The world is a square corridor 0.9 m wide between a 6 m room and a 4.2 m block (20.4 m
round its middle line), the robot starting in the middle of one side. ``frontier``
explores it once round with each mapper and robot, on the ``high`` odometry profile.
Printed: map accuracy, pose RMSE, loop closures and coverage; ``report.html`` of each
run (in ``--out``) draws the loop edges.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from turtlescout import play
from turtlescout.geometry import Pose2D
from turtlescout.world.model import Obstacle, World

WALL = 0.15


def ring_world() -> World:
    """The corridor loop: outer walls of a 6 m room, a 4.2 m block in the middle."""
    half, inner, height = 3.0, 2.1, 0.5

    def box(x: float, y: float, sx: float, sy: float, name: str) -> Obstacle:
        return Obstacle("box", x, y, height, size_x=sx, size_y=sy, name=name)

    side = 2 * half + 2 * WALL
    walls = (box(0.0, half + WALL / 2, side, WALL, "north"),
             box(0.0, -half - WALL / 2, side, WALL, "south"),
             box(half + WALL / 2, 0.0, WALL, 2 * half, "east"),
             box(-half - WALL / 2, 0.0, WALL, 2 * half, "west"),
             box(0.0, 0.0, 2 * inner, 2 * inner, "block"))
    return World(walls, Pose2D(-(half + inner) / 2, 0.0, math.pi / 2), name="ring")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mappers", default="graph,gmapping-plus-fast")
    parser.add_argument("--robots", default="turtlebot4,turtlebot2")
    parser.add_argument("--time-limit", type=float, default=600.0)
    parser.add_argument("--out", type=Path, default=Path("runs/loop-world"))
    args = parser.parse_args()
    print(f"{'robot':<12} {'mapper':<20} {'accuracy':>8} {'pose RMSE':>9} {'loops':>5} "
          f"{'coverage':>8}")
    for robot in args.robots.split(","):
        for mapper in args.mappers.split(","):
            result = play(ring_world(), "frontier", mapper, robot=robot,
                          odometry_noise="high", time_limit_s=args.time_limit,
                          out=args.out / f"{robot}-{mapper}")
            m = result.metrics
            print(f"{robot:<12} {mapper:<20} {m['map_accuracy']:8.4f} "
                  f"{m['pose_rmse_m']:8.3f}m {m.get('loop_closures', '-')!s:>5} "
                  f"{m['coverage']:8.3f}", flush=True)


if __name__ == "__main__":
    main()
