"""What the Trilearn-like opponents share (docs/opponents.md; ../shared/REFERENCE-trilearn.md restates
the UvA Trilearn Base behaviour they follow): their knobs, the ball confidence, the reaction delay, the
"fastest to the ball" estimate, the ball search and the geometry of their areas.

The two roles are :mod:`services.players.trilearn_goalie` and :mod:`services.players.trilearn_defender`;
both play from their own noisy world model with the shared skills of :mod:`services.players.skills`.

Knobs, in the opponents' own terms (flags of both processes; the goalie alone has the catch):

* ``--reaction-delay N``: cycles after every kick it sees (the ball's velocity changing by more than
  ``KICK_JUMP`` from the predicted one, or a still ball starting to move) during which the player keeps
  its positioning and does not go for the ball;
* ``--confidence C``: the ball-confidence threshold.  The confidence of the believed ball is
  ``CONF_DECAY ** age`` (age: cycles since it was last seen; Trilearn lets the confidence of an
  unseen object decay by a constant factor a cycle), 0 when it was never seen; below ``C`` the player
  searches the ball;
* ``--dash-power P``: the power of every dash (positioning and interception);
* ``--catch-probability Q`` (goalie): the goalie's own chance of trying a catch when the ball is
  catchable; otherwise it fumbles (no command that cycle, no catch for the server's ``catch_ban_cycle`` cycles, as after a
  failed server catch).  The server's ``catch_probability`` (1.0) stays untouched, so the server's game
  is the same for both opponent models.  The draws come from the goalie's own generator, seeded from
  the run's seed and trial.
"""

from __future__ import annotations

import math
import random
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from common.geometry import PITCH
from common.protocol import PlayerCmd
from services.players import skills
from services.players.agent import Agent
from services.players.world_model import WorldModel

#: confidence factor of an unseen ball, per cycle
CONF_DECAY = 0.99
#: a ball slower than this is lying (no reaction delay for it), m/cycle
MOVING = 0.25
#: a change of the ball's velocity against its prediction this large is a kick, m/cycle
KICK_JUMP = 0.6
#: sightings older than this (cycles) do not count in the "fastest to the ball" estimate
PLAYER_MAX_AGE = 10
#: cycles of the ball's path searched for the interception and the fastest player
HORIZON = 50
#: a player running at dash power 100 covers about 1 m a cycle (skills: steady speed)
FULL_SPEED = 1.0
#: a body turn this far off the ball (degrees) is worth a body command
FACE_TOLERANCE = 1.0
#: the body turn of one search step, degrees (the normal view is 120 degrees wide)
SEARCH_TURN = 90.0


@dataclass(frozen=True)
class TrilearnKnobs:
    """The opponent's knobs (see the module docstring); ``catch_probability`` is the goalie's only."""

    reaction_delay: int = 0
    confidence: float = 0.9
    dash_power: float = 100.0
    catch_probability: float = 1.0

    def validate(self) -> TrilearnKnobs:
        if self.reaction_delay < 0:
            raise ValueError(f"--reaction-delay must be >= 0 cycles, got {self.reaction_delay}")
        if not 0.0 <= self.confidence <= 1.0:
            raise ValueError(f"--confidence must be in [0, 1], got {self.confidence}")
        if not 0.0 < self.dash_power <= 100.0:
            raise ValueError(f"--dash-power must be in (0, 100], got {self.dash_power}")
        if not 0.0 <= self.catch_probability <= 1.0:
            raise ValueError(f"--catch-probability must be in [0, 1], got {self.catch_probability}")
        return self


def _number(text: str, flag: str, kind=float):
    try:
        return kind(text)
    except (TypeError, ValueError):
        raise ValueError(f"{flag} must be {'an integer' if kind is int else 'a number'}, got {text!r}") from None


def in_penalty_area(x: float, y: float, goal_x: float) -> bool:
    """(x, y) inside the penalty area in front of the goal line at ``goal_x`` (+-52.5)."""
    s = 1.0 if goal_x > 0 else -1.0
    return abs(goal_x) - PITCH.penalty_area.depth <= s * x <= abs(goal_x) and abs(y) <= PITCH.penalty_area.half_width


def cycles_to(px: float, py: float, path: Sequence[tuple[float, float]], radius: float, speed: float) -> int | None:
    """The first cycle n (1-based) of the ball's predicted ``path`` that a player at (px, py) running
    ``speed`` m/cycle in a straight line can reach within ``radius``; None when none is."""
    for n, (bx, by) in enumerate(path, start=1):
        if math.hypot(bx - px, by - py) - radius <= n * speed:
            return n
    return None


def dash_speed(power: float, wm: WorldModel) -> float:
    """Metres a cycle at a steady dash of ``power`` (accel power * dash_power_rate, times 1 / (1 - decay)),
    capped at player_speed_max."""
    p = wm.params
    return min(p.player_speed_max, power * p.dash_power_rate / (1.0 - p.player_decay))


def am_fastest(wm: WorldModel, power: float, others: str = "all") -> bool:
    """Whether I reach the ball's predicted path first: every player of ``others`` ("all", or "team":
    my side only) seen in the last ``PLAYER_MAX_AGE`` cycles is assumed to run ``FULL_SPEED`` straight
    at it, I run at my dash power; a tie is mine.  A ball that nobody reaches in ``HORIZON`` cycles is
    nobody's, so not mine either."""
    radius = wm.pitch.kickable
    # from the next cycle on (Trilearn's count): the kicker next to a ball it has just kicked hard is
    # not "fastest" to it
    path = wm.ball_path(HORIZON)
    mine = cycles_to(wm.x, wm.y, path, radius, dash_speed(power, wm))
    if mine is None:
        return False
    for t in wm.players.values():
        if wm.cycle - t.seen > PLAYER_MAX_AGE or (others == "team" and t.side != wm.side):
            continue
        theirs = cycles_to(t.x, t.y, path[:mine - 1], radius, FULL_SPEED)
        if theirs is not None and theirs < mine:
            return False
    return True


class TrilearnAgent(Agent):
    """The base of both Trilearn-like opponents: knobs, confidence, reaction delay, ball search."""

    default_side = "r"
    knobs_defaults = TrilearnKnobs()

    def __init__(self, side: str, unum: int, knobs: TrilearnKnobs | None = None, seed: int = 0, trial: int = 0):
        super().__init__(side, unum)
        self.k = (knobs or self.knobs_defaults).validate()
        self.goal_x = PITCH.half_length if side == "r" else -PITCH.half_length   # my own goal
        self.sign = 1.0 if self.goal_x > 0 else -1.0
        self.rng = random.Random(int(np.random.SeedSequence([int(seed), int(trial), self.seed_tag]).generate_state(1)[0]))
        self.since_kick = 0
        self._last_ball: tuple[float, float, int] | None = None
        self.decision = ""   # the rule that decided the last cycle (for tests and traces)
        self.target: tuple[float, float] | None = None

    seed_tag = 0
    #: whether it plays its rules during the trainer's setup, from the cycle after the second placement
    #: on (the play mode is the opponents' free kick then, in which the reference positions). False: like
    #: every player it only turns its neck and view until "go" (Agent.setup_scan), which is one cycle at
    #: the trainer's default two setup cycles. A what-if hook (benchmarks/opponent_checks.py).
    plays_setup = False

    # ---------------------------------------------------------------- process hooks
    @classmethod
    def add_arguments(cls, parser) -> None:
        d = cls.knobs_defaults
        parser.add_argument("--reaction-delay", default=str(d.reaction_delay),
                            help=f"cycles after each kick before it goes for the ball (default {d.reaction_delay})")
        parser.add_argument("--confidence", default=str(d.confidence),
                            help=f"ball-confidence threshold below which it searches the ball (default {d.confidence:g})")
        parser.add_argument("--dash-power", default=str(d.dash_power),
                            help=f"power of every dash (default {d.dash_power:g})")
        parser.add_argument("--seed", default="0", help="run seed (with --trial, seeds the player's own draws)")
        parser.add_argument("--trial", default="0", help="trial number")

    @classmethod
    def knobs_from_args(cls, ns) -> TrilearnKnobs:
        return TrilearnKnobs(reaction_delay=_number(ns.reaction_delay, "--reaction-delay", int),
                             confidence=_number(ns.confidence, "--confidence"),
                             dash_power=_number(ns.dash_power, "--dash-power"),
                             catch_probability=cls.knobs_defaults.catch_probability).validate()

    @classmethod
    def from_args(cls, ns):
        return cls(ns.side, ns.unum, cls.knobs_from_args(ns), seed=_number(ns.seed, "--seed", int),
                   trial=_number(ns.trial, "--trial", int))

    # ---------------------------------------------------------------- beliefs
    def ball_confidence(self) -> float:
        wm = self.wm
        return CONF_DECAY ** wm.ball_age() if wm.ball.known() else 0.0

    def ball_lost(self) -> bool:
        return self.ball_confidence() < self.k.confidence

    def track_kicks(self) -> None:
        """Count the cycles since the last kick seen (see the module docstring), once a cycle."""
        wm = self.wm
        ball = wm.ball
        if not ball.known():
            self._last_ball = None
            return
        v = (ball.vx, ball.vy, wm.cycle)
        last = self._last_ball
        self._last_ball = v
        if last is None:   # a first sighting: a moving ball counts as just kicked
            self.since_kick = 0 if math.hypot(v[0], v[1]) > MOVING else self.since_kick + 1
            return
        if ball.seen != wm.cycle:
            self.since_kick += 1
            return
        steps = max(1, wm.cycle - last[2])
        decay = wm.params.ball_decay ** steps
        jump = math.hypot(v[0] - last[0] * decay, v[1] - last[1] * decay)
        started = math.hypot(last[0], last[1]) <= MOVING < math.hypot(v[0], v[1])
        self.since_kick = 0 if (jump > KICK_JUMP or started) else self.since_kick + 1

    def reacting(self) -> bool:
        """play_on, and the ball lies or the last kick is more than the reaction delay ago."""
        wm = self.wm
        slow = math.hypot(wm.ball.vx, wm.ball.vy) <= MOVING
        return wm.mode == "play_on" and (slow or self.since_kick >= self.k.reaction_delay)

    # ---------------------------------------------------------------- actions
    def search_ball(self, cmd: PlayerCmd) -> None:
        """Turn the body a view's width at a time, the neck aligned with it."""
        wm = self.wm
        side = 1.0
        if wm.ball.known():
            side = 1.0 if wm.rel_dir_to(wm.ball.x, wm.ball.y) >= 0.0 else -1.0
        cmd.body = ["turn", round(skills.turn_moment(wm, side * SEARCH_TURN), 1)]
        cmd.neck = skills.neck_to(wm, 0.0)
        if wm.view != "normal":
            cmd.view = "normal"

    def face_ball(self, cmd: PlayerCmd) -> None:
        wm = self.wm
        rel = wm.rel_dir_to(wm.ball.x, wm.ball.y)
        if abs(rel) > FACE_TOLERANCE:
            cmd.body = ["turn", round(skills.turn_moment(wm, rel), 1)]

    def play(self, cmd: PlayerCmd) -> None:
        self.track_kicks()
        self.look(cmd)   # the neck tracks the ball (scans while it is stale)
        if self.ball_lost():
            self.decision = "search"
            self.search_ball(cmd)
            return
        self.decide(cmd)

    def setup_scan(self, cmd: PlayerCmd, k: int) -> None:
        if self.plays_setup and k >= 1:
            self.play(cmd)
            return
        super().setup_scan(cmd, k)

    def decide(self, cmd: PlayerCmd) -> None:  # pragma: no cover - the roles implement it
        raise NotImplementedError

    def on_setup(self, ev, cmd) -> None:
        self.since_kick = 0
        self._last_ball = None

