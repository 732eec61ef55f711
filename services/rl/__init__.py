"""The free kick for standard RL libraries: a PettingZoo ParallelEnv over the real bus
(:class:`FreeKickEnv`) and a Gymnasium single-agent wrapper (:class:`KickerEnv`); docs/env.md."""

from services.rl.env import EnvConfig, FreeKickEnv, Outcome
from services.rl.link import EnvError

__all__ = ["EnvConfig", "EnvError", "FreeKickEnv", "Outcome"]
