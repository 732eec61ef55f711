"""A Gymnasium single-agent view of the free kick: the env controls the kicker (l1); the opponents
are the built-in ones; the receiver (l2) is, by ``teammate``:

* ``"learner"`` (default): the built-in learning receiver process with frozen weights (its initial
  U[10, 30] weights of the run's seed, services.players.receiver started with ``--frozen``);
* ``"follow"`` (cell level only): a scripted receiver that takes the kicker's cell as its own (the
  receiver's skills, run and interception, played by the env as for a controlled receiver).

    from services.rl.gym_wrapper import KickerEnv
    env = KickerEnv()                        # cell actions: Discrete(35)
    obs, info = env.reset(seed=3)
    obs, reward, terminated, truncated, info = env.step(12)
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from services.rl.env import EnvConfig, FreeKickEnv
from services.run_config import ConfigError

KICKER, RECEIVER = "l1", "l2"
TEAMMATES = ("learner", "follow")


class KickerEnv(gym.Env):
    """The kicker's episodes as a gymnasium.Env (the spaces are FreeKickEnv's of l1)."""

    metadata = {"render_modes": []}

    def __init__(self, action_level: str = "cells", observation: str = "sense", teammate: str = "learner",
                 **kwargs: Any):
        if teammate not in TEAMMATES:
            raise ConfigError(f"teammate must be one of {', '.join(TEAMMATES)}, got {teammate!r}")
        if teammate == "follow" and action_level != "cells":
            raise ConfigError("the scripted 'follow' receiver takes the kicker's cell: it needs action_level='cells'")
        self.teammate = teammate
        agents = (KICKER,) if teammate == "learner" else (KICKER, RECEIVER)
        self.par = FreeKickEnv(EnvConfig(agents=agents, action_level=action_level, observation=observation,
                                         **kwargs))
        self.action_space = self.par.action_space(KICKER)
        self.observation_space = self.par.observation_space(KICKER)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs, infos = self.par.reset(seed=seed, options=options)
        return obs[KICKER], infos[KICKER]

    def step(self, action):
        actions = {KICKER: action} if self.teammate == "learner" else {KICKER: action, RECEIVER: action}
        obs, rewards, terms, truncs, infos = self.par.step(actions)
        return obs[KICKER], float(rewards[KICKER]), bool(terms[KICKER]), bool(truncs[KICKER]), infos[KICKER]

    def close(self) -> None:
        self.par.close()
