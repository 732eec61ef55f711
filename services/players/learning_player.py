"""What the kicker and the receiver share: the paper's learner (services.learning.Learner) driven by
the trainer's episode events, the weight say schedule, the teammate model and the per-learner
state file.

Per episode (docs/services.md, "Episode protocol"):

* ``setup ep n``: look around; when ``config.should_say(n)`` (n = 0, 10, 20, ...) queue the say
  messages of the current weights w1..w4 (``Learner.weights_messages``), one message a cycle, the
  whole set said ``SAY_REPEAT`` (2) times (the setup cycles; a remainder goes on during the episode).
* ``go ep n``: build the :class:`Situation` from the world model, choose the cell (Boltzmann over
  the 35 cells, a generator seeded by (seed, role, n) so a resumed run draws the same), play.
* ``end ep n``: ``Learner.end_episode(reward)``, publish the logging-only report
  ``{"ep", "cell", "weights"}`` on ``fk/{run}/player/{id}/report``, write the state file.

Heard say messages of other players go to ``Learner.hear_teammate(msg, sender)``, which accepts only
a valid weight message of the teammate's role from the teammate's id; anything else (an opponent, a
garbled or foreign message) leaves the model as it was.

State file (``--state FILE``; the launcher uses ``DIR/state_kicker.jsonl`` and ``DIR/state_receiver.jsonl``):
a journal, one JSON line appended (and flushed) after every episode::

    {"role": "kicker", "experiment": 2, "seed": 7, "episode": 41,        # last completed episode
     "weights": [w1, w2, w3, w4, w5 or null], "teammate": [w1..w4 or null], "teammate_known": true}

The last complete line is the state; a line torn by a crash is skipped (the state is then the one of
the episode before, as when a crash falls between the trainer's log row and the learner's save).
Appending costs about 1 us; the earlier write-to-temp-and-rename cost 0.8-1.8 ms per episode on
ext4 (its replace-via-rename flush), a few percent of a whole episode's CPU.  On start an existing
file is loaded (weights and teammate model) and compacted to its last state, so a resumed run
continues where it stopped; otherwise ``--init-weights w1,w2,w3,w4,w5`` (``-`` for unused) or random
U[10, 30].  A file holding one JSON object (the earlier format) is read too.
"""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path

import numpy as np

from common.protocol import PlayerCmd
from common.seeding import rng_from
from services.learning import CELL_CENTRES, Learner, Situation, exact, get_experiment, is_goal_cell
from services.players.agent import Agent
from services.run_config import add_run_arguments, run_config_from_args

log = logging.getLogger("services.learner")

ROLE_SEED = {"kicker": 1, "receiver": 2}
SAY_REPEAT = 2   # the weight messages are said this many times (one message a cycle)


def learner_seed(seed: int, trial: int, role: str) -> int:
    """The seed of a run's learner of ``role`` (its initial weights U[10, 30])."""
    return int(np.random.SeedSequence([int(seed), int(trial), ROLE_SEED[role]]).generate_state(1)[0])


def cell_rng(seed: int, trial: int, role: str, episode: int) -> np.random.Generator:
    """The generator of episode ``episode``'s Boltzmann draw (the same when a run is resumed)."""
    return rng_from(seed, trial, ROLE_SEED[role], episode)


def parse_weights(text: str | None) -> list[float | None] | None:
    """``"12,20.5,-,3,7"`` -> [12.0, 20.5, None, 3.0, 7.0]; ValueError with a one-line message."""
    if text is None:
        return None
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != 5:
        raise ValueError(f"--init-weights needs five comma-separated values w1..w5 ('-' for unused), got {text!r}")
    out: list[float | None] = []
    for p in parts:
        if p in ("-", "", "none", "None"):
            out.append(None)
            continue
        try:
            v = float(p)
        except ValueError:
            raise ValueError(f"--init-weights: {p!r} is not a number") from None
        if not np.isfinite(v):
            raise ValueError(f"--init-weights: {p!r} is not finite")
        out.append(v)
    return out


def policy_concentration(pi: np.ndarray) -> dict[str, float]:
    """How concentrated the episode's policy over the 35 cells was: its largest probability and its
    entropy in nats (log 35 = 3.56 for a uniform policy, 0 for a greedy one)."""
    p = np.asarray(pi, dtype=float)
    nz = p[p > 0.0]
    return {"max_pi": round(float(p.max()), 6), "entropy": round(-exact.fsum(nz * exact.log(nz)), 6)}


class LearnerAgent(Agent):
    """Base of the kicker and the receiver (subclasses implement ``play``)."""

    role = "kicker"
    teammate_unum = 2

    def __init__(self, side: str, unum: int, experiment: int = 1, seed: int = 0, state: str | None = None,
                 init_weights: list[float | None] | None = None, teammate: str | None = None, trial: int = 0,
                 frozen: bool = False):
        super().__init__(side, unum)
        self.frozen = bool(frozen)
        self.seed = int(seed)
        self.trial = int(trial)
        self.experiment = get_experiment(experiment)
        self.teammate_id = teammate or f"{side}{self.teammate_unum}"
        weights = None
        if init_weights is not None:
            weights = [w if w is not None else 0.0 for w in init_weights]
        self.state_path = Path(state) if state else None
        self._journal = None
        saved = self.read_state(self.state_path) if self.state_path is not None and self.state_path.exists() else None
        if saved is not None:
            if saved.get("role", self.role) != self.role or saved.get("experiment") != self.experiment.number:
                raise ValueError(f"state file {self.state_path} belongs to the {saved.get('role')} of experiment "
                                 f"{saved.get('experiment')}, not to this {self.role} of experiment "
                                 f"{self.experiment.number}")
            weights = [w if w is not None else 0.0 for w in saved["weights"]]
        self.learner = Learner(self.role, self.experiment, seed=learner_seed(self.seed, self.trial, self.role),
                               teammate_id=self.teammate_id, weights=weights)
        self.last_episode = -1
        if saved is not None:
            tm = saved.get("teammate")
            if tm is not None:
                self.learner.teammate.weights = tuple(None if w is None else float(w) for w in tm)
                self.learner.teammate.known = bool(saved.get("teammate_known", False))
            self.last_episode = int(saved.get("episode", -1))
            self.learner.episodes = self.last_episode + 1
            self._compact_state(saved)
        self.say_queue: list[str] = []
        self.cell: int | None = None
        self.target: tuple[float, float] | None = None
        self.said = 0

    # ---------------------------------------------------------------- process hooks
    @classmethod
    def add_arguments(cls, parser) -> None:
        # --fullstate is accepted for symmetry: the world model uses sense.full whenever the server sends it
        add_run_arguments(parser, "experiment", "seed", "trial", "frozen", "fullstate")
        parser.add_argument("--state", default=None, metavar="FILE",
                            help="state file: loaded on start if present, rewritten after every episode")
        parser.add_argument("--init-weights", default=None, metavar="W1,..,W5",
                            help="initial weights w1..w5 ('-' for unused) instead of random U[10,30]")
        parser.add_argument("--teammate", default=None, help="the teammate's player id (default: l2 / l1)")

    @classmethod
    def from_args(cls, ns):
        run = run_config_from_args(ns)
        return cls(ns.side, ns.unum, experiment=run.experiment, seed=run.seed, state=ns.state,
                   init_weights=parse_weights(ns.init_weights), teammate=ns.teammate, trial=run.trial,
                   frozen=run.frozen)

    # ---------------------------------------------------------------- state file
    def state(self) -> dict:
        return {"role": self.role, "experiment": self.experiment.number, "seed": self.seed, "trial": self.trial,
                "episode": self.last_episode, "weights": self.learner.weights,
                "teammate": list(self.learner.teammate.weights), "teammate_known": self.learner.teammate.known}

    def save_state(self) -> None:
        if self.state_path is None:
            return
        if self._journal is None:
            self._journal = open(self.state_path, "a")
        self._journal.write(json.dumps(self.state()) + "\n")
        self._journal.flush()

    def _compact_state(self, state: dict) -> None:
        """Rewrite the journal as its one last state (once, at start: the only rename of a run)."""
        tmp = self.state_path.with_suffix(self.state_path.suffix + ".tmp")
        tmp.write_text(json.dumps(state) + "\n")
        os.replace(tmp, self.state_path)

    def close(self) -> None:
        if self._journal is not None:
            self._journal.close()
            self._journal = None

    @staticmethod
    def read_state(path: Path) -> dict:
        """A state file's last complete state; ValueError (one line) when there is none or it is malformed."""
        try:
            lines = [ln for ln in path.read_text().splitlines() if ln.strip()]
            st = None
            for ln in reversed(lines):   # a torn last line (a crash mid-write) is skipped
                try:
                    st = json.loads(ln)
                    break
                except ValueError:
                    continue
            if st is None:
                raise ValueError("no complete state in it")
            ws = st["weights"]
            if not isinstance(ws, list) or len(ws) != 5:
                raise ValueError("weights must list w1..w5")
            for w in ws:
                if w is not None and not (isinstance(w, (int, float)) and np.isfinite(w)):
                    raise ValueError(f"weight {w!r} is not a finite number")
            int(st.get("episode", -1))
            return st
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"cannot read state file {path}: {exc}") from None

    # ---------------------------------------------------------------- situation and events
    def own_pos(self) -> tuple[float, float]:
        return (self.wm.x, self.wm.y)

    def teammate_pos(self) -> tuple[float, float] | None:
        t = self.wm.find(self.teammate_id)
        return (t.x, t.y) if t is not None and t.known() else None

    def kicker_pos(self) -> tuple[float, float] | None:
        return self.own_pos() if self.role == "kicker" else self.teammate_pos()

    def receiver_pos(self) -> tuple[float, float] | None:
        return self.own_pos() if self.role == "receiver" else self.teammate_pos()

    def situation(self) -> Situation:
        wm = self.wm
        opps = [(t.x, t.y) for t in wm.opponents().values()]
        kicker = self.kicker_pos() or ((wm.ball.x, wm.ball.y) if wm.ball.known() else (wm.x, wm.y))
        ball = (wm.ball.x, wm.ball.y) if wm.ball.known() else None
        return Situation(kicker=kicker, receiver=self.receiver_pos(), opponents=opps, ball=ball)

    def on_setup(self, ev: dict, cmd: PlayerCmd) -> None:
        self.cell = self.target = None
        self.say_queue = []
        if self.learner.config.should_say(self.episode):
            # said in every setup cycle: a listener hears one teammate message a cycle, chosen at
            # random when several speak, so a repeat makes the delivery robust
            self.say_queue = list(self.learner.weights_messages()) * SAY_REPEAT
        self.flush_say(cmd)

    def on_go(self, ev: dict, cmd: PlayerCmd) -> None:
        self.cell = self.choose_cell(self.situation())
        self.target = (float(CELL_CENTRES[self.cell, 0]), float(CELL_CENTRES[self.cell, 1]))
        self.on_target()

    def choose_cell(self, situation: Situation) -> int:
        """The episode's target cell: the Boltzmann policy's draw, from a generator seeded by (seed,
        trial, role, episode).  A subclass may supply the cell from elsewhere (services.rl's
        cell-level agents take it from the env's action); the play that follows is the same."""
        return self.learner.begin_episode(situation, rng=cell_rng(self.seed, self.trial, self.role, self.episode))

    def on_target(self) -> None:
        pass

    def rewards(self) -> frozenset[float]:
        """The paper's reward values, the only ones an end event may carry."""
        c = self.learner.config
        return frozenset((c.reward_pass_failed, c.reward_pass_only, c.reward_goal))

    def on_end(self, ev: dict, cmd: PlayerCmd) -> None:
        reward = ev.get("reward")
        if self.learner.decision is None or not isinstance(reward, (int, float)) or isinstance(reward, bool):
            return
        if ev.get("ep") != self.episode or float(reward) not in self.rewards():
            # not the episode being played, or not one of the paper's rewards: no update from it
            log.warning("%s: ignored an end event %r (episode %d)", self.role, ev, self.episode)
            return
        decision = self.learner.decision
        cell = decision.cell
        concentration = policy_concentration(decision.pi)
        if self.frozen:   # calibration runs: play with the initial weights, never update
            self.learner.decision = None
        else:
            self.learner.end_episode(float(reward))
        self.last_episode = self.episode
        if self.report_fn is not None:
            self.report_fn({"ep": self.episode, "cell": cell, "weights": self.learner.weights, **concentration,
                            "teammate": list(self.learner.teammate.weights),
                            "teammate_updates": self.learner.teammate.updates})
        self.save_state()

    def on_abort(self, ev: dict, cmd: PlayerCmd) -> None:
        if ev.get("ep") == self.episode:   # no update: the trainer sets the same episode up again
            self.learner.decision = None
            self.cell = self.target = None

    def on_heard(self, sender: str, msg) -> None:
        self.learner.hear_teammate(msg, sender)

    def flush_say(self, cmd: PlayerCmd) -> None:
        if self.say_queue and cmd.say is None:
            cmd.say = self.say_queue.pop(0)
            self.said += 1

    def act(self, sense) -> PlayerCmd:
        cmd = super().act(sense)
        self.flush_say(cmd)
        return cmd

    def target_is_goal(self) -> bool:
        return self.cell is not None and is_goal_cell(self.cell)
