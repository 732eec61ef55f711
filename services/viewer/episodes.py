"""The learners' panel of the page: the current episode, the kicker's and the receiver's chosen
cells, each learner's Boltzmann policy over the 35 cells, and the outcome.

Sources (all passive subscriptions, nothing is queried):

* the trainer's says in its cmds on ``fk/{run}/trainer/cmd``: ``setup`` (episode, experiment),
  ``go`` and ``end`` (outcome, pass, shot, reward);
* the learners' per-episode reports on ``fk/{run}/player/{id}/report`` (``{"ep", "cell", "weights",
  "teammate"}``, docs/protocol-extensions.md).

The policy is not on the bus: the viewer computes it itself with services.learning, as the learner
does at ``go`` (:meth:`services.learning.Learner.policy`), from the weights of the learner's last
report (the weights it plays the next episode with), its teammate model, and the true positions of
the monitor frame at ``go``.  The learner's own world model is noisy, so its policy may differ a
little from the one drawn; the chosen cell shown is the learner's own (from its report).
"""

from __future__ import annotations

import logging
import math
import threading
from typing import Any

from services.learning import N_CELLS, Learner, Situation, get_experiment
from sim_server.recent import episode_says

log = logging.getLogger("services.viewer")

ROLES = {"l1": "kicker", "l2": "receiver"}
KEEP = 64   # reports kept per learner, by episode: more than the episodes between two polls (a run plays 20-50
            # episodes a second, a poll comes every 1/FPS s)


def trainer_says(cmd: Any) -> list[dict]:
    """The ``say`` payloads with an ``ev`` in one decoded trainer cmd map."""
    return episode_says(cmd.get("cmds")) if isinstance(cmd, dict) and isinstance(cmd.get("cmds"), list) else []


def policy(role: str, experiment: int, report: dict, positions: dict[str, tuple[float, float]]) -> list[float] | None:
    """The role's Boltzmann policy over the 35 cells for the weights and teammate model of ``report``
    and the true ``positions`` (ids l1, l2, r1, r2, and "ball"); None when it cannot be computed."""
    weights = report.get("weights")
    if not isinstance(weights, list) or len(weights) != 5 or "l1" not in positions:
        return None
    try:
        learner = Learner(role, get_experiment(experiment), seed=0, teammate_id=None,
                          weights=[w if isinstance(w, (int, float)) else 0.0 for w in weights])
        mate = report.get("teammate")
        if isinstance(mate, list) and len(mate) == 4:
            learner.teammate.restore([w if isinstance(w, (int, float)) else None for w in mate], True)
        situation = Situation(kicker=positions["l1"], receiver=positions.get("l2"),
                              opponents=tuple(positions[p] for p in ("r1", "r2") if p in positions),
                              ball=positions.get("ball"))
        pi = learner.policy(situation)
    except (ValueError, TypeError, KeyError) as exc:
        log.debug("no policy for %s: %s", role, exc)
        return None
    if len(pi) != N_CELLS or not all(math.isfinite(p) for p in pi):
        return None
    return [round(float(p), 5) for p in pi]


class EpisodeTracker:
    """The current episode and the last finished one, as the page shows them; fed from zenoh
    callbacks (any thread).

    The trainer says ``end`` of episode n and ``setup`` of n + 1 in one cmd, and the learners report
    their cells after the end, so the chosen cells, the outcome and the policy they were drawn from
    are shown together for the *last finished* episode, while ``current`` says what is being played.

    The two sources do not arrive in order: the says are drained from a ring channel at the page's
    pace (a whole episode can pass between two polls), the reports come through a callback as they
    are put.  So a report may come before the says of its episode; the newest :data:`KEEP` reports
    of each learner are kept by episode, and an episode takes its cells (and its policy, the report
    of the episode before) from them whenever its says are processed.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._reports: dict[str, dict] = {}       # pid -> last report
        self._by_ep: dict[str, dict[int, dict]] = {pid: {} for pid in ROLES}   # pid -> ep -> report (KEEP)
        self._current: dict[str, Any] = {}
        self._last: dict[str, Any] | None = None
        self._go_positions: dict[str, tuple[float, float]] | None = None
        self._pending_policy = False
        self.version = 0                          # bumped on every change the page should see

    def on_say(self, ev: dict, positions: dict[str, tuple[float, float]]) -> None:
        kind = ev.get("ev")
        with self._lock:
            cur = self._current
            if kind == "setup":
                self._current = {"ep": ev.get("ep"), "exp": ev.get("exp"), "trial": ev.get("trial"),
                                 "phase": "setup", "cells": self._cells_of(ev.get("ep")), "policy": {}}
            elif kind == "go" and cur.get("ep") == ev.get("ep"):
                cur["phase"] = "play"
                cur["at_go"] = {k: [round(x, 2), round(y, 2)] for k, (x, y) in positions.items()}
                self._go_positions = dict(positions)
                self._pending_policy = True
            elif kind == "end" and cur.get("ep") == ev.get("ep"):
                cur.update(phase="end", outcome=ev.get("outcome"), reward=ev.get("reward"), passed=ev.get("pass"),
                           shot=ev.get("shot"))
                cur["cells"].update(self._cells_of(cur.get("ep")))
                self._last = cur
            else:
                return
            self.version += 1

    def on_report(self, pid: str, msg: dict) -> None:
        role = ROLES.get(pid)
        if role is None or not isinstance(msg.get("ep"), int):
            return
        with self._lock:
            self._reports[pid] = msg
            kept = self._by_ep[pid]
            kept[msg["ep"]] = msg
            while len(kept) > KEEP:
                del kept[min(kept)]
            for ep in (self._last, self._current):
                if ep is not None and ep.get("ep") == msg["ep"] and isinstance(msg.get("cell"), int):
                    ep["cells"][role] = msg["cell"]
            self.version += 1

    def _cells_of(self, ep: Any) -> dict[str, int]:
        """The chosen cells of episode ``ep`` among the kept reports (lock held)."""
        if not isinstance(ep, int):
            return {}
        return {ROLES[pid]: r["cell"] for pid, kept in self._by_ep.items()
                if (r := kept.get(ep)) is not None and isinstance(r.get("cell"), int)}

    def _policies(self, ep: dict, go: dict[str, tuple[float, float]], before: dict[str, dict]) -> dict:
        """``before``: pid -> the report of the episode before ``ep``, which carries the weights (and
        teammate model) ``ep`` was drawn with."""
        return {ROLES[pid]: policy(ROLES[pid], ep["exp"], rep, go) for pid, rep in before.items()}

    def snapshot(self) -> dict[str, Any]:
        """The panel's message for the page (computes the policies of a new ``go`` here, on the
        caller's thread, never in a bus callback)."""
        with self._lock:
            cur = self._current
            go, pending = self._go_positions, self._pending_policy
            reports = dict(self._reports)
            ep = cur.get("ep")
            before = {pid: r for pid, kept in self._by_ep.items()
                      if isinstance(ep, int) and (r := kept.get(ep - 1)) is not None}
            self._pending_policy = False
        if pending and go is not None and isinstance(cur.get("exp"), int):
            pols = self._policies(cur, go, before)
            with self._lock:
                cur["policy"] = pols
        with self._lock:
            current = {**self._current, "cells": dict(self._current.get("cells") or {})}
            last = None if self._last is None else {**self._last, "cells": dict(self._last.get("cells") or {})}
        return {"t": "episode", "current": current, "last": last,
                "weights": {ROLES[p]: r.get("weights") for p, r in reports.items()}}
