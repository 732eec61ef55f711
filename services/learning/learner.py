"""One learner (the kicker or the receiver) of the paper, as a library object a process drives.

Per episode::

    cell = learner.begin_episode(situation)      # t = 0: U, pi and the sampled cell are stored
    ...                                          # the process kicks to / runs to CELL_CENTRES[cell]
    learner.end_episode(reward)                  # REINFORCE update with the stored U and pi
    if config.should_say(next_episode):          # every 10 episodes
        for msg in learner.weights_messages(): say(msg)
    learner.hear_teammate(msg, sender)           # whenever the teammate's say is heard

Example
-------
>>> import numpy as np
>>> from services.learning import Learner, Situation
>>> k = Learner("kicker", experiment=2, seed=1)
>>> s = Situation(kicker=(28.0, 0.0), receiver=(40.0, 5.0), opponents=[(50.0, 0.0), (42.0, -3.0)])
>>> cell = k.begin_episode(s)
>>> 0 <= cell < 35
True
>>> dw = k.end_episode(100.0)
>>> len(k.weights)
5
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .cells import CELL_CENTRES, N_CELLS
from .codec import encode_weights
from .experiments import (
    DEFAULT_CONFIG,
    DEFAULT_IDS,
    Experiment,
    LearningConfig,
    check_role,
    get_experiment,
    other_role,
)
from .heuristics import Situation, base_matrix, u5
from .policy import boltzmann, initial_weights, sample, update
from .teammate import TeammateModel


@dataclass
class Decision:
    """What was computed at t = 0 of an episode (kept for the update and for logs)."""

    cell: int
    U: np.ndarray  # (35, n_used) heuristic values, columns in the order of Learner.heuristics
    pi: np.ndarray  # (35,) policy
    predicted_teammate: int | None  # a* of the teammate model (None when U5 is not used)


class Learner:
    """Boltzmann-policy learner with the paper's update rule.

    Parameters
    ----------
    role : "kicker" or "receiver".
    experiment : 1..4 (or an Experiment) - which heuristics are used, whether U5 is used.
    seed : seed of the learner's own numpy Generator (initial weights and action sampling).
    config : LearningConfig (eps, T, rewards, say period, teammate prior).
    teammate_id : the teammate's player id, to accept weights only from it; "default" takes the
        contract's ids (kicker l1, receiver l2), None disables the sender check.
    weights : optional initial w1..w5 (None for unused heuristics) instead of random ones (the random
        ones are still drawn first, so the sampling stream of a seed does not depend on this).

    Attributes
    ----------
    heuristics : tuple of the heuristic numbers used (e.g. (1, 2, 3, 5)).
    teammate : TeammateModel of the other learner.
    decision : the pending Decision of the current episode, or None.
    last_decision : the most recent Decision (kept after the update, for logs).
    episodes : number of completed updates.
    """

    def __init__(self, role: str, experiment: int | Experiment = 1, seed: int | None = None,
                 config: LearningConfig = DEFAULT_CONFIG, teammate_id: str | None = "default", weights=None):
        self.role = check_role(role)
        self.experiment = experiment if isinstance(experiment, Experiment) else get_experiment(experiment)
        self.config = config
        self.rng = np.random.default_rng(seed)
        self.heuristics = tuple(self.experiment.heuristics(role))
        self._w = initial_weights(len(self.heuristics), self.rng, config.init_low, config.init_high)
        if weights is not None:
            self.set_weights(weights)
        mate = other_role(role)
        if teammate_id == "default":
            teammate_id = DEFAULT_IDS[mate]
        self.teammate = TeammateModel(mate, self.experiment.base_heuristics(mate), config.teammate_prior, teammate_id)
        self.decision: Decision | None = None
        self.last_decision: Decision | None = None
        self.episodes = 0

    # ---- state -------------------------------------------------------------------------------
    @property
    def weights(self) -> list[float | None]:
        """w1..w5, None for the heuristics this learner does not use."""
        out: list[float | None] = [None] * 5
        for j, w in zip(self.heuristics, self._w, strict=True):
            out[j - 1] = float(w)
        return out

    def set_weights(self, weights) -> None:
        """Replace the weights from a w1..w5 list (entries of unused heuristics are ignored)."""
        ws = list(weights)
        if len(ws) != 5:
            raise ValueError(f"weights must list w1..w5, got {len(ws)} values")
        new = np.array([float(ws[j - 1]) for j in self.heuristics])
        if not np.all(np.isfinite(new)):
            raise ValueError(f"weights must be finite, got {ws!r}")
        self._w = new

    def state_dict(self) -> dict:
        """JSON-able state for a restart: episodes, weights, the teammate model."""
        return {"role": self.role, "experiment": self.experiment.number, "episodes": self.episodes,
                "weights": self.weights, "teammate": list(self.teammate.weights),
                "teammate_known": self.teammate.known}

    def load_state_dict(self, state: dict) -> None:
        """Restore what state_dict() returned (ValueError if it is for another role or experiment)."""
        if state.get("role") != self.role or state.get("experiment") != self.experiment.number:
            raise ValueError(f"state is for {state.get('role')!r} in experiment {state.get('experiment')!r}, "
                             f"not {self.role!r} in experiment {self.experiment.number}")
        self.set_weights(state["weights"])
        self.teammate.restore(state["teammate"], bool(state.get("teammate_known", False)))
        self.episodes = int(state.get("episodes", 0))
        self.decision = None

    @property
    def uses_u5(self) -> bool:
        return 5 in self.heuristics

    # ---- one episode -------------------------------------------------------------------------
    def utilities(self, situation: Situation) -> tuple[np.ndarray, int | None]:
        """(35, n_used) matrix of the used heuristics, and the predicted teammate cell (or None)."""
        base = base_matrix(situation)
        predicted = self.teammate.predict(situation, base) if self.uses_u5 else None
        cols = []
        for j in self.heuristics:
            if j <= 4:
                cols.append(base[:, j - 1])
            else:  # U5 against the teammate's predicted target
                cols.append(u5(CELL_CENTRES[predicted]))
        return np.column_stack(cols), predicted

    def policy(self, situation: Situation) -> np.ndarray:
        """pi over the 35 cells for the situation (no side effects)."""
        U, _ = self.utilities(situation)
        return boltzmann(U, self._w, self.config.temperature)

    def begin_episode(self, situation: Situation, rng: np.random.Generator | None = None) -> int:
        """Choose this episode's cell at t = 0 and remember U and pi for the update."""
        U, predicted = self.utilities(situation)
        pi = boltzmann(U, self._w, self.config.temperature)
        cell = sample(pi, rng if rng is not None else self.rng)
        assert 0 <= cell < N_CELLS
        self.decision = self.last_decision = Decision(cell, U, pi, predicted)
        return cell

    def end_episode(self, reward: float) -> np.ndarray | None:
        """Apply dw = eps * r / T * (U(a) - E_pi[U]); returns dw (used heuristics) or None if no decision."""
        if self.decision is None:
            return None
        r = float(reward)
        if not np.isfinite(r):
            raise ValueError(f"reward must be finite, got {reward!r}")
        d = self.decision
        dw = update(d.U, d.pi, d.cell, r, self.config.eps, self.config.temperature)
        self._w = self._w + dw
        self.decision = None
        self.episodes += 1
        return dw

    # ---- talking to the teammate ---------------------------------------------------------------
    def weights_messages(self) -> list[str]:
        """Say messages (each <= 10 chars of the say alphabet) carrying w1..w4."""
        return encode_weights(self.weights[:4], self.role)

    def hear_teammate(self, msg, sender: str | None = None) -> bool:
        """Feed a heard say message; True if it updated the teammate model."""
        return self.teammate.hear(msg, sender)

    def report(self, episode: int) -> dict:
        """The logging-only report for the trainer: {"ep", "cell", "weights"}."""
        cell = None if self.last_decision is None else self.last_decision.cell
        return {"ep": int(episode), "cell": cell, "weights": self.weights}
