"""Heuristics U1..U5 of the paper, vectorised over the 35 target cells.

Every heuristic maps an action (a cell centre) to a number in [0, 10] (values are clipped, the
paper's "normalised not to exceed 10.0").  They are evaluated on the *believed* state of the agent
that evaluates them (a :class:`Situation`), never on the true state.

* U1 (opponent in the pass direction): 2.0 when the opponent nearest to the centre of cell k lies
  within 15 degrees of the pass direction kicker -> centre(k) and d_k >= d_opp - 2.0, else 10.0.
* U2 (closeness to the goal mouth): (-|X_G| - |Y_G| + 37.5) / 3.5, (X_G, Y_G) = centre(k) - (52.5, 0).
* U3 (free space): (|X_O| + |Y_O|) / 5.0, (X_O, Y_O) = centre(k) - nearest opponent to centre(k).
* U4 (closeness to the receiver): (-|X_r| - |Y_r| + 50.0) / 5.0, (X_r, Y_r) = centre(k) - receiver.
* U5 (interaction): (-|X_KR| - |Y_KR| + 50.0) / 5.0 between the kicker's and the receiver's targets.

Choices where the paper is silent (documented in docs/learning.md):
* No opponent believed at all: U1 = 10 (nothing in the way) and U3 = 10 (all space free).
* Receiver position unknown: U4 = 0 for every cell.  A heuristic that is the same for every action
  changes neither the Boltzmann policy nor the update (U_j(a) - E_pi[U_j] = 0), so any constant works.
* Kicker exactly at a cell centre or at the opponent (zero-length direction): the angle counts as 0
  (the opponent is "in the direction").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import exact
from .cells import CELL_CENTRES, GOAL_MOUTH_CENTRE

U_MIN = 0.0
U_MAX = 10.0
U1_BLOCKED = 2.0
U1_FREE = 10.0
U1_ANGLE_DEG = 15.0
U1_DIST_MARGIN = 2.0


def _point(p, name: str) -> np.ndarray | tuple[float, float] | None:
    if p is None:
        return None
    if type(p) is tuple and len(p) == 2:   # the agents' usual (x, y) of floats: no array needed
        x, y = p
        if type(x) is float and type(y) is float and x - x == 0.0 and y - y == 0.0:
            return p
    a = np.asarray(p, dtype=float).reshape(-1)
    if a.shape != (2,) or not np.all(np.isfinite(a)):
        raise ValueError(f"Situation.{name} must be a finite (x, y) pair, got {p!r}")
    return a


@dataclass(frozen=True)
class Situation:
    """What one agent believes at t = 0 of an episode (global coordinates, metres).

    Parameters
    ----------
    kicker : (x, y) of the kicker (the agent itself for the kicker).
    receiver : (x, y) of the receiver, or None when unknown.
    opponents : sequence of (x, y) of the opponents the agent believes in (may be empty).
    ball : (x, y) of the ball, or None (not used by U1..U5, kept for the agents' logic and logs).
    """

    kicker: tuple[float, float]
    receiver: tuple[float, float] | None
    opponents: tuple[tuple[float, float], ...] = field(default_factory=tuple)
    ball: tuple[float, float] | None = None

    def __post_init__(self):
        k = _point(self.kicker, "kicker")
        if k is None:
            raise ValueError("Situation.kicker is required")
        object.__setattr__(self, "kicker", (float(k[0]), float(k[1])))
        r = _point(self.receiver, "receiver")
        object.__setattr__(self, "receiver", None if r is None else (float(r[0]), float(r[1])))
        b = _point(self.ball, "ball")
        object.__setattr__(self, "ball", None if b is None else (float(b[0]), float(b[1])))
        opps = []
        for i, o in enumerate(() if self.opponents is None else self.opponents):
            p = _point(o, f"opponents[{i}]")
            opps.append((float(p[0]), float(p[1])))
        object.__setattr__(self, "opponents", tuple(opps))

    def opponents_array(self) -> np.ndarray:
        return np.asarray(self.opponents, dtype=float).reshape(-1, 2)


def _clip(u: np.ndarray) -> np.ndarray:
    return np.clip(u, U_MIN, U_MAX)


def _targets(targets) -> np.ndarray:
    return targets if targets is CELL_CENTRES else np.asarray(targets, dtype=float).reshape(-1, 2)


def _length(v: np.ndarray) -> np.ndarray:
    """Euclidean length over the last axis (x, y): sqrt(x * x + y * y), each step rounded on its own."""
    x, y = v[..., 0], v[..., 1]
    return np.sqrt(x * x + y * y)


def _nearest_opponent(opp: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """(n_targets, 2) position of the opponent nearest (Euclidean) to each target."""
    d = _length(targets[:, None, :] - opp[None, :, :])
    return opp[np.argmin(d, axis=1)]


# The _u* functions take what several heuristics share (the targets as an array, the opponents, the
# opponent nearest to each target), so that base_matrix works each out once; u1..u4 are the same
# arithmetic for one heuristic at a time.
def _u1(kicker: tuple[float, float], targets: np.ndarray, opp: np.ndarray, near: np.ndarray | None) -> np.ndarray:
    if len(opp) == 0:
        return np.full(len(targets), U1_FREE)
    kick = np.asarray(kicker)
    v_pass = targets - kick
    v_opp = near - kick
    d_k = _length(v_pass)
    d_opp = _length(v_opp)
    denom = d_k * d_opp
    dot = v_pass[:, 0] * v_opp[:, 0] + v_pass[:, 1] * v_opp[:, 1]
    cosang = np.where(denom > 0, dot / np.where(denom > 0, denom, 1.0), 1.0)
    angle = np.degrees(exact.arccos(np.clip(cosang, -1.0, 1.0)))
    blocked = (angle <= U1_ANGLE_DEG) & (d_k >= d_opp - U1_DIST_MARGIN)
    return np.where(blocked, U1_BLOCKED, U1_FREE)


def _u2(targets: np.ndarray) -> np.ndarray:
    d = np.abs(targets - np.asarray(GOAL_MOUTH_CENTRE)).sum(axis=1)
    return _clip((-d + 37.5) / 3.5)


def _u3(targets: np.ndarray, opp: np.ndarray, near: np.ndarray | None) -> np.ndarray:
    if len(opp) == 0:
        return np.full(len(targets), U_MAX)
    return _clip(np.abs(targets - near).sum(axis=1) / 5.0)


def _u4(receiver: tuple[float, float] | None, targets: np.ndarray) -> np.ndarray:
    if receiver is None:
        return np.zeros(len(targets))
    d = np.abs(targets - np.asarray(receiver)).sum(axis=1)
    return _clip((-d + 50.0) / 5.0)


def _opponents_near(s: Situation, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    opp = s.opponents_array()
    return opp, (_nearest_opponent(opp, targets) if len(opp) else None)


def u1(s: Situation, targets: np.ndarray = CELL_CENTRES) -> np.ndarray:
    """U1: 2.0 if the nearest opponent to the target is in the pass direction and not beyond reach."""
    targets = _targets(targets)
    return _u1(s.kicker, targets, *_opponents_near(s, targets))


def u2(s: Situation, targets: np.ndarray = CELL_CENTRES) -> np.ndarray:
    """U2: (-|X_G| - |Y_G| + 37.5) / 3.5 relative to the goal-mouth centre (52.5, 0), clipped."""
    return _U2_CELLS.copy() if targets is CELL_CENTRES else _u2(_targets(targets))


def u3(s: Situation, targets: np.ndarray = CELL_CENTRES) -> np.ndarray:
    """U3: (|X_O| + |Y_O|) / 5 to the opponent nearest to the target, clipped."""
    targets = _targets(targets)
    return _u3(targets, *_opponents_near(s, targets))


def u4(s: Situation, targets: np.ndarray = CELL_CENTRES) -> np.ndarray:
    """U4: (-|X_r| - |Y_r| + 50) / 5 to the receiver's current position, clipped (0 if unknown)."""
    return _u4(s.receiver, _targets(targets))


def u5(other_target, targets: np.ndarray = CELL_CENTRES) -> np.ndarray:
    """U5: (-|X_KR| - |Y_KR| + 50) / 5 between each target and the teammate's (predicted) target."""
    targets = _targets(targets)
    o = np.asarray(other_target, dtype=float).reshape(2)
    d = np.abs(targets - o).sum(axis=1)
    return _clip((-d + 50.0) / 5.0)


def u5_pair(target_k, target_r) -> float:
    """U5(a_K, a_R) for one pair of points."""
    return float(u5(target_r, np.asarray(target_k, dtype=float).reshape(1, 2))[0])


#: U2 of the 35 cells does not depend on the situation: worked out once
_U2_CELLS = _u2(CELL_CENTRES)
_U2_CELLS.flags.writeable = False


def base_matrix(s: Situation, targets: np.ndarray = CELL_CENTRES) -> np.ndarray:
    """(n_targets, 4) matrix with columns U1..U4 for the situation (the nearest opponents found once)."""
    targets = _targets(targets)
    opp, near = _opponents_near(s, targets)
    u2_col = _U2_CELLS if targets is CELL_CENTRES else _u2(targets)
    return np.column_stack([_u1(s.kicker, targets, opp, near), u2_col, _u3(targets, opp, near),
                            _u4(s.receiver, targets)])
