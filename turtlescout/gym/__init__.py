"""Gymnasium environments: importing this module registers ``turtlescout/Explore-v0``.

::

    import gymnasium
    import turtlescout.gym  # registers the environment

    env = gymnasium.make("turtlescout/Explore-v0", world=0, time_limit_s=300)

See :class:`~turtlescout.gym.explore_env.ExploreEnv` for the spaces, the reward and
the options. The environment truncates itself at its time limit, so it is registered
without ``max_episode_steps`` (no ``TimeLimit`` wrapper).
"""

from __future__ import annotations

import gymnasium

from turtlescout.gym.explore_env import ExploreEnv

__all__ = ["ENV_ID", "ExploreEnv"]

ENV_ID = "turtlescout/Explore-v0"

if ENV_ID not in gymnasium.registry:  # importing again (or reloading) must not warn
    gymnasium.register(id=ENV_ID, entry_point="turtlescout.gym.explore_env:ExploreEnv",
                       max_episode_steps=None)
