"""A Gymnasium single-agent view of the free kick: the env controls the kicker (l1); the receiver
(l2) is the built-in learning receiver process with frozen weights (its initial U[10, 30] weights
of the run's seed, services.players.receiver started with ``--frozen``); the opponents are the
built-in ones.

    from services.rl.gym_wrapper import KickerEnv
    env = KickerEnv()                        # cell actions: Discrete(35)
    obs, info = env.reset(seed=3)
    obs, reward, terminated, truncated, info = env.step(12)
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from services.rl.env import EnvConfig, FreeKickEnv

KICKER = "l1"


class KickerEnv(gym.Env):
    """The kicker's episodes as a gymnasium.Env (the spaces are FreeKickEnv's of l1)."""

    metadata = {"render_modes": []}

    def __init__(self, action_level: str = "cells", observation: str = "sense", **kwargs: Any):
        self.par = FreeKickEnv(EnvConfig(agents=(KICKER,), action_level=action_level, observation=observation,
                                         **kwargs))
        self.action_space = self.par.action_space(KICKER)
        self.observation_space = self.par.observation_space(KICKER)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs, infos = self.par.reset(seed=seed, options=options)
        return obs[KICKER], infos[KICKER]

    def step(self, action):
        obs, rewards, terms, truncs, infos = self.par.step({KICKER: action})
        return obs[KICKER], float(rewards[KICKER]), bool(terms[KICKER]), bool(truncs[KICKER]), infos[KICKER]

    def close(self) -> None:
        self.par.close()
