"""The teammate model: an agent's copy of its teammate's weights w1..w4 and the predicted action.

The kicker predicts the receiver's target a*_R = argmin_a [-sum_{i in H_R, i <= 4} w^R_i U_i(a)] and
symmetrically the receiver predicts a*_K; U_i is evaluated on the *predicting agent's own* believed
situation (no shared perception); the U5 term is left out, which breaks the prediction loop.

Choices where the paper is silent:
* Before the first message the model holds the prior ``prior`` (default 20.0, the mean of the
  initial-weight distribution U[10, 30]) for every heuristic the teammate uses, and predicts with
  it.  ``known`` stays False until a valid message arrives.  Since the learners say their weights at
  episode 0, 10, 20, ... the prior is normally used only until the first message is heard.
* Only a message that decodes (tag of the teammate's role, valid check symbol) *and* carries a value
  exactly for the heuristics the teammate uses in this experiment *and*, when a sender is given,
  comes from the expected teammate id, updates the model.  Anything else is ignored and counted;
  a model that hears nothing keeps its last weights (stale).
* Ties in the argmin go to the lowest cell index (numpy argmin).
"""

from __future__ import annotations

import numpy as np

from .codec import WeightDecoder
from .experiments import check_role
from .heuristics import Situation, base_matrix
from .policy import greedy


class TeammateModel:
    """Copy of one teammate's weights.

    Parameters
    ----------
    teammate_role : "kicker" or "receiver", the role of the modelled teammate.
    heuristics : the teammate's heuristics among 1..4 in this experiment.
    prior : modelled weight before the first message.
    teammate_id : expected sender id (e.g. "l2"); None disables the sender check.
    """

    def __init__(self, teammate_role: str, heuristics, prior: float = 20.0, teammate_id: str | None = None):
        self.teammate_role = check_role(teammate_role)
        self.heuristics = tuple(sorted(int(j) for j in heuristics if int(j) <= 4))
        if not self.heuristics:
            raise ValueError("the teammate must use at least one of U1..U4")
        self.teammate_id = teammate_id
        self.weights: tuple[float | None, ...] = tuple(
            float(prior) if j in self.heuristics else None for j in range(1, 5)
        )
        self.known = False
        self.updates = 0
        self.ignored = 0
        self._decoder = WeightDecoder(self.teammate_role)

    def hear(self, msg, sender: str | None = None) -> bool:
        """Feed one heard message; True if it updated the model."""
        if sender is not None and self.teammate_id is not None and sender != self.teammate_id:
            self.ignored += 1
            return False
        ws = self._decoder.feed(msg)
        if ws is None or any((w is None) != (j not in self.heuristics) for j, w in zip(range(1, 5), ws, strict=True)):
            self.ignored += 1
            return False
        self.weights = tuple(ws)
        self.known = True
        self.updates += 1
        return True

    def restore(self, weights, known: bool = True) -> None:
        """Set the modelled w1..w4 directly (from a saved state); the pattern of None must fit."""
        ws = tuple(None if w is None else float(w) for w in weights)
        if len(ws) != 4 or any((w is None) != (j not in self.heuristics) for j, w in zip(range(1, 5), ws, strict=True)):
            raise ValueError(f"teammate weights {weights!r} do not fit the heuristics {self.heuristics}")
        if any(w is not None and not np.isfinite(w) for w in ws):
            raise ValueError(f"teammate weights must be finite, got {weights!r}")
        self.weights = ws
        self.known = bool(known)

    def weight_vector(self) -> np.ndarray:
        return np.array([self.weights[j - 1] for j in self.heuristics], dtype=float)

    def predict(self, situation: Situation, base: np.ndarray | None = None) -> int:
        """Predicted teammate cell: argmin of the teammate's objective without U5."""
        if base is None:
            base = base_matrix(situation)
        U = base[:, [j - 1 for j in self.heuristics]]
        return greedy(U, self.weight_vector())
