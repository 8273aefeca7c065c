"""Steps per second of the Gymnasium environment: one env, then a 2-env AsyncVectorEnv.

    python3 benchmarks/gym_steps.py [--steps 3000] [--world 0] [--mapper odometry]
                                    [--governor strict] [--context spawn]

``turtlescout/Explore-v0`` with the odometry mapper and no rendering, driven by
seeded random actions. Episodes are as long as ``--steps`` (one step = 0.1 s), so no
reset falls inside the timed part. The vector figure counts the steps of both
envs; on a 2-core machine it can at best double the single figure.
"""

from __future__ import annotations

import argparse
import functools
import time

import gymnasium

from turtlescout.gym import ExploreEnv


def world_arg(text: str):
    """An arena seed if it is an integer, else a world file."""
    try:
        return int(text)
    except ValueError:
        return text


def single(make, steps: int) -> float:
    env = make()
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(steps)]
    t0 = time.perf_counter()
    for a in actions:
        env.step(a)
    rate = steps / (time.perf_counter() - t0)
    env.close()
    return rate


def vector(make, steps: int, context: str | None) -> float:
    envs = gymnasium.vector.AsyncVectorEnv([make, make], context=context)
    try:
        envs.reset(seed=0)
        envs.action_space.seed(0)
        actions = [envs.action_space.sample() for _ in range(steps)]
        t0 = time.perf_counter()
        for a in actions:
            envs.step(a)
        return 2 * steps / (time.perf_counter() - t0)
    finally:
        envs.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="steps per env (default 3000)")
    parser.add_argument("--world", type=world_arg, default=0,
                        help="arena seed or world file (default: arena seed 0)")
    parser.add_argument("--mapper", default="odometry")
    parser.add_argument("--governor", default="strict")
    parser.add_argument("--context", default="spawn",
                        help="multiprocessing start method of the vector env (default spawn)")
    args = parser.parse_args()
    # One step more than timed, so that no episode truncates within the timing.
    make = functools.partial(ExploreEnv, world=args.world, mapper=args.mapper,
                             governor=args.governor, time_limit_s=(args.steps + 1) * 0.1)
    one = single(make, args.steps)
    print(f"1 env: {one:8.0f} steps/s  ({one / 10:.0f}x real time)")
    two = vector(make, args.steps, args.context)
    print(f"2 envs (AsyncVectorEnv, {args.context}): {two:.0f} steps/s "
          f"({two / one:.2f}x one env)")


if __name__ == "__main__":
    main()
