"""The player logic that runs inside the env, one object per controlled agent.

* cell level: :class:`CellKicker` / :class:`CellReceiver` are the learners' own
  :class:`services.players.kicker.Kicker` / :class:`services.players.receiver.Receiver` (the same
  setup looks, pass, shot, run, interception and shot at goal) with the cell supplied by the env's
  action instead of the Boltzmann draw; their built-in learner is frozen (never updated);
* low level: :class:`LowAgent` is the role-free :class:`services.players.agent.Agent` (world model,
  episode events, the setup and idle looks between episodes); during an episode the env sends the
  user's command instead of the agent's.
"""

from __future__ import annotations

import copy

from common.protocol import Sense
from services.learning import N_CELLS, Situation
from services.players.agent import Agent
from services.players.kicker import Kicker
from services.players.learning_player import LearnerAgent
from services.players.receiver import Receiver


class ExternalCell:
    """Mixin for a LearnerAgent: the episode's cell is :attr:`next_cell`, set by the env before the
    agent sees the "go" sense (none set: the built-in, frozen learner's draw)."""

    next_cell: int | None = None

    def choose_cell(self, situation: Situation) -> int:
        cell, self.next_cell = self.next_cell, None
        if cell is None:   # an episode the env plays out (reset() before its end): the built-in draw
            return super().choose_cell(situation)
        if not 0 <= int(cell) < N_CELLS:
            raise ValueError(f"{self.role}: {cell!r} is not a cell 0..{N_CELLS - 1}")
        return int(cell)

    def situation_after(self, sense: Sense) -> Situation:
        """What :meth:`LearnerAgent.situation` will be once ``sense`` is taken in (the agent itself is
        not changed: its world model is copied)."""
        saved = self.wm
        self.wm = copy.deepcopy(saved, {id(saved.params): saved.params})   # the parameters are read-only
        try:
            self.wm.update(sense)
            return self.situation()
        finally:
            self.wm = saved


class CellKicker(ExternalCell, Kicker):
    pass


class CellReceiver(ExternalCell, Receiver):
    pass


CELL_AGENTS: dict[str, type[LearnerAgent]] = {"l1": CellKicker, "l2": CellReceiver}


class LowAgent(Agent):
    """A player whose episode commands come from outside (the env's low-level actions)."""

    def __init__(self, side: str, unum: int, role: str, goalie: bool):
        super().__init__(side, unum)
        self.role = role
        self.goalie = goalie
