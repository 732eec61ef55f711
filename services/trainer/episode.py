"""Pure episode logic for the trainer: where everybody stands at the start, and how it ended.

No bus here: ``sample_placement(rng)`` returns positions, ``EpisodeJudge.feed(look)`` reads one
look a cycle (``common.protocol.Look`` or anything with the same attributes / dict keys) and
returns an :class:`EpisodeResult` once the episode is decided.

Placement (choices where the paper is silent are marked *)
----------------------------------------------------------
* ball: the free-kick spot x = 28.5, y ~ U(-20, 20)* (the width of the cell grid).
* l1 (kicker): 0.5 m* behind the ball (x = 28.0), facing +x; the ball is in its kickable area (1.085 m).
* r1 (goalie): uniform in the goal area, x in [47, 52.5], |y| <= 9.16.
* r2 (defender): uniform in the penalty area, x in [36, 52.5], |y| <= 20.16, redrawn* until it is at
  least 9.5 m from the ball: in free_kick_l the server would otherwise teleport it out of the
  9.15 m + player_size circle, so the placement would not be the one sampled.
* l2 (receiver): a cell drawn uniformly among the field cells (not the goal cells) whose centre is
  not beyond the offside line max(second-last opponent x, ball x); the position is uniform in the
  part of that cell that is onside (x <= line)*, so the receiver itself is onside.
* every player at least 1.0 m* from every other one (no collision at t = 0; positions redrawn).

Judging (HFO-style, one look a cycle, the first look fed is t = 0)
------------------------------------------------------------------
Before the pass is received:
* the receiver l2 receives the pass when it kicks (a ``kick`` event by l2) or the ball is within
  the kickable distance 1.085 m of it, before any opponent kicked or controlled the ball;
* GOAL: a ``goal`` event, play mode goal_l, or the ball entirely behind the goal line between the
  posts (x > 52.5 + 0.085, |y| < 7.01).  A goal counts as pass *and* shot success (reward 100)
  even when the receiver never touched the ball: that is the kicker's direct shot into a goal cell*.
* CAPTURED_BY_DEFENSE: a kick or catch by an opponent, an opponent within 1.085 m of the ball on 2
  consecutive looks while no attacker is (HFO's TURNOVER_TIME), or a play mode that gives the ball
  to the defence (free_kick_r, free_kick_fault_l, back_pass_l, foul_*_l, catch_fault_*, ...).
* OUT_OF_BOUNDS: an ``out`` event, a goal_kick/corner_kick/kick_in mode, goal_r, or the ball outside
  HFO's half field: x < 0, or entirely over the goal line outside the posts (x > 52.585) or over a
  touch line (|y| > 34.085), the referee's "whole ball over the line".
* OFFSIDE*: an ``offside`` event or mode offside_l (the pass went to an offside receiver).
* OUT_OF_TIME: 50 cycles after t = 0 (also drop_ball, time_over).
All of these except GOAL mean "pass failed": pass = 0, shot = 0, reward -30.  A direct shot that
misses or is saved is judged the same way (the ball is lost, the judge does not know the target).
After the pass was received (pass = 1), the receiver shoots at once:
* GOAL -> shot = 1, reward 100;
* a capture, catch or opponent kick -> SHOT_SAVED; out, offside, timeout -> SHOT_MISSED; reward 5.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from common.geometry import PITCH, Area
from common.protocol import Look
from services.learning.cells import CELL_BOUNDS, FIELD_CELLS, cell_of, offside_line
from services.learning.experiments import DEFAULT_CONFIG, LearningConfig

# ---- geometry (the pitch of the server parameter table's defaults, common.geometry.PITCH) --------
KICKABLE = PITCH.kickable  # the judge's "touch" distance: player_size + ball_size + kickable_margin
FREE_KICK_X = PITCH.half_length - 24.0  # 28.5
BALL_Y_RANGE = (-20.0, 20.0)
KICKER_BEHIND = 0.5
CLEAR_RADIUS = 9.5  # 9.15 + player_size 0.3, rounded up
MIN_SEPARATION = 1.0
TURNOVER_CYCLES = 2

# ---- outcomes ----------------------------------------------------------------------------------
GOAL = "GOAL"
CAPTURED_BY_DEFENSE = "CAPTURED_BY_DEFENSE"
OUT_OF_BOUNDS = "OUT_OF_BOUNDS"
OUT_OF_TIME = "OUT_OF_TIME"
OFFSIDE = "OFFSIDE"
SHOT_SAVED = "SHOT_SAVED"
SHOT_MISSED = "SHOT_MISSED"
OUTCOMES = (GOAL, CAPTURED_BY_DEFENSE, OUT_OF_BOUNDS, OUT_OF_TIME, OFFSIDE, SHOT_SAVED, SHOT_MISSED)


# ================================================================================================
# Placement
# ================================================================================================
@dataclass(frozen=True)
class Placement:
    """Start positions of one episode (global coordinates, metres)."""

    ball: tuple[float, float]
    l1: tuple[float, float]  # kicker
    l2: tuple[float, float]  # receiver
    r1: tuple[float, float]  # goalie
    r2: tuple[float, float]  # defender
    receiver_cell: int
    offside_line: float

    def positions(self) -> dict[str, tuple[float, float]]:
        return {"ball": self.ball, "l1": self.l1, "l2": self.l2, "r1": self.r1, "r2": self.r2}

    def situation(self):
        """The true start state as a learning Situation (what a noise-free learner would believe)."""
        from services.learning.heuristics import Situation

        return Situation(kicker=self.l1, receiver=self.l2, opponents=(self.r1, self.r2), ball=self.ball)

    def bodies(self) -> dict[str, float]:
        """Body directions (degrees): every player faces the ball (the kicker faces +x)."""
        out = {}
        for pid in ("l1", "l2", "r1", "r2"):
            x, y = getattr(self, pid)
            out[pid] = math.degrees(math.atan2(self.ball[1] - y, self.ball[0] - x))
        return out

    def moves(self) -> list[list]:
        """Trainer commands placing everything: ["move", id|"ball", x, y, body] (ball with vx = vy = 0)."""
        b = self.bodies()
        cmds: list[list] = [["move", "ball", self.ball[0], self.ball[1], 0.0, 0.0, 0.0]]
        for pid in ("l1", "l2", "r1", "r2"):
            x, y = getattr(self, pid)
            cmds.append(["move", pid, x, y, b[pid]])
        return cmds


#: the field cells' centre x and bounds as Python floats (the same doubles as CELL_BOUNDS), and the
#: onside cells' arrays for rng.choice by the tuple of cells
_FIELD_CENTRE_X = tuple((k, float((CELL_BOUNDS[k, 0] + CELL_BOUNDS[k, 1]) / 2.0)) for k in FIELD_CELLS)
_FIELD_BOUNDS = {k: tuple(float(v) for v in CELL_BOUNDS[k]) for k in FIELD_CELLS}
_ELIGIBLE: dict[tuple[int, ...], np.ndarray] = {}


def _uniform_box(rng, area: Area) -> tuple[float, float]:
    """A point uniform in ``area`` (of the goal at x > 0): x first, then y."""
    return float(rng.uniform(area.x_min, area.x_max)), float(rng.uniform(-area.half_width, area.half_width))


def _far(p, others, d) -> bool:
    return all(math.dist(p, o) >= d for o in others)


def sample_placement(rng: np.random.Generator, ball_y_range: tuple[float, float] = BALL_Y_RANGE,
                     max_tries: int = 1000) -> Placement:
    """Draw one episode's start positions with the numpy Generator ``rng`` (see the module doc)."""
    ball = (FREE_KICK_X, float(rng.uniform(*ball_y_range)))
    l1 = (ball[0] - KICKER_BEHIND, ball[1])
    for _ in range(max_tries):
        r1 = _uniform_box(rng, PITCH.goal_area)
        if _far(r1, [l1], MIN_SEPARATION):
            break
    for _ in range(max_tries):
        r2 = _uniform_box(rng, PITCH.penalty_area)
        if math.dist(r2, ball) >= CLEAR_RADIUS and _far(r2, [l1, r1], MIN_SEPARATION):
            break
    else:  # pragma: no cover - the penalty area is far larger than the excluded circle
        raise RuntimeError("could not place the defender")
    line = offside_line([r1[0], r2[0]], ball[0])
    eligible = tuple(k for k, cx in _FIELD_CENTRE_X if cx <= line)
    if not eligible:
        raise ValueError(f"no onside cell for offside line x = {line:.2f}")
    choices = _ELIGIBLE.get(eligible)
    if choices is None:   # the array rng.choice would make of the list, made once per set of cells
        choices = _ELIGIBLE[eligible] = np.array(eligible)
    for _ in range(max_tries):
        k = int(rng.choice(choices))
        x0, x1, y0, y1 = _FIELD_BOUNDS[k]
        l2 = (float(rng.uniform(x0, min(x1, line))), float(rng.uniform(y0, y1)))
        # strictly inside cell k's box no other cell holds the point (cells only share edges):
        # cell_of, a search over all the cells, is only needed on an edge
        if (x0 < l2[0] < x1 and y0 < l2[1] < y1 or cell_of(*l2) == k) \
                and _far(l2, [l1, r1, r2, ball], MIN_SEPARATION):
            break
    else:  # pragma: no cover
        raise RuntimeError("could not place the receiver")
    return Placement(ball=ball, l1=l1, l2=l2, r1=r1, r2=r2, receiver_cell=k, offside_line=line)


# ================================================================================================
# Judge
# ================================================================================================
@dataclass(frozen=True)
class EpisodeResult:
    """How an episode ended.

    outcome : one of OUTCOMES (GOAL, SHOT_SAVED, SHOT_MISSED after a received pass; otherwise
              CAPTURED_BY_DEFENSE, OUT_OF_BOUNDS, OUT_OF_TIME, OFFSIDE).
    passed, shot : the paper's flags, 0/1.   reward : -30 / 5 / 100.
    cycles : cycles from t = 0 to the deciding look.
    end : the HFO-style reason (never SHOT_*), e.g. CAPTURED_BY_DEFENSE behind SHOT_SAVED.
    direct : a goal the receiver never touched (the kicker's direct shot).
    by : the player id that decided it, when known (scorer, capturing opponent).
    pass_cycle : cycles from t = 0 to the reception, or None.
    """

    outcome: str
    passed: int
    shot: int
    reward: float
    cycles: int
    end: str
    direct: bool = False
    by: str | None = None
    pass_cycle: int | None = None

    def end_message(self, episode: int) -> dict:
        """The trainer's say for the learners (the end event of docs/services.md's episode protocol)."""
        return {"ev": "end", "ep": int(episode), "outcome": self.outcome, "pass": self.passed,
                "shot": self.shot, "reward": self.reward}


def _get(obj, name, default=None):
    if isinstance(obj, dict):
        return obj.get(name, default)
    return getattr(obj, name, default)


def _player_id(p) -> str | None:
    pid = _get(p, "id")
    if pid is None and _get(p, "side") is not None and _get(p, "unum") is not None:
        pid = f"{_get(p, 'side')}{_get(p, 'unum')}"
    return pid


_OUT_MODES = ("goal_kick_", "corner_kick_", "kick_in_")
_NEUTRAL_MODES = {"play_on", "free_kick_l", "before_kick_off", "offside_r"}
_GOAL_LINE_OUT = PITCH.half_length + PITCH.ball_size   # the whole ball over the goal line
_TOUCH_OUT = PITCH.half_width + PITCH.ball_size        # ... or over a touch line


class _Ev(NamedTuple):   # a generic look's event, as the judge reads it
    type: Any
    by: Any


class _Pl(NamedTuple):   # a generic look's player
    id: Any
    x: float
    y: float


class _End(NamedTuple):  # one step's decision: the HFO-style end and who decided it (a tuple, so truthy)
    end: str
    by: str | None = None


class EpisodeJudge:
    """Decides one episode from the trainer's looks (feed one look per cycle).

    Parameters
    ----------
    kicker, receiver : ids of the two learners (attacking side ``side``).
    side : "l" (attacks +x, the only orientation the geometry here supports).
    max_cycles : episode length (50).
    kickable : kickable distance used for "touches" (1.085 m).
    config : LearningConfig providing the rewards.

    ``feed(look)`` returns None while the episode goes on and the EpisodeResult from the deciding
    look on (later looks are ignored).  Use a new judge for every episode.
    """

    def __init__(self, kicker: str = "l1", receiver: str = "l2", side: str = "l", max_cycles: int = 50,
                 kickable: float = KICKABLE, config: LearningConfig = DEFAULT_CONFIG):
        if side != "l":
            raise ValueError("EpisodeJudge supports the attacking side 'l' only")
        self.kicker, self.receiver, self.side = kicker, receiver, side
        self.max_cycles = int(max_cycles)
        self.kickable = float(kickable)
        self.config = config
        self.start_cycle: int | None = None
        self.elapsed = 0
        self.passed = False
        self.pass_cycle: int | None = None
        self._near_count = 0
        self.result: EpisodeResult | None = None

    @property
    def done(self) -> bool:
        return self.result is not None

    # ---- helpers --------------------------------------------------------------------------------
    def _is_opponent(self, pid) -> bool:
        return isinstance(pid, str) and len(pid) > 1 and pid[0] != self.side and pid[0] in "lr"

    def _finish(self, end: str, by: str | None = None) -> EpisodeResult:
        if end == GOAL:
            outcome, passed, shot = GOAL, 1, 1
        elif self.passed:
            outcome = SHOT_SAVED if end == CAPTURED_BY_DEFENSE else SHOT_MISSED
            passed, shot = 1, 0
        else:
            outcome, passed, shot = end, 0, 0
        self.result = EpisodeResult(
            outcome=outcome, passed=passed, shot=shot, reward=float(self.config.reward(passed, shot)),
            cycles=self.elapsed, end=end, direct=(end == GOAL and not self.passed), by=by,
            pass_cycle=self.pass_cycle)
        return self.result

    def _receive(self):
        if not self.passed:
            self.passed = True
            self.pass_cycle = self.elapsed

    @staticmethod
    def _mode_end(mode: str) -> str | None:
        if mode in _NEUTRAL_MODES or not mode:
            return None
        if mode == "goal_l":
            return GOAL
        if mode == "goal_r" or mode.startswith(_OUT_MODES):
            return OUT_OF_BOUNDS
        if mode == "offside_l":
            return OFFSIDE
        if mode in ("drop_ball", "time_over"):
            return OUT_OF_TIME
        return CAPTURED_BY_DEFENSE  # free_kick_r, fouls/faults of l, catch_fault, back_pass_l, ...

    # ---- the decision ----------------------------------------------------------------------------
    def feed(self, look) -> EpisodeResult | None:
        if self.result is not None:
            return self.result
        if type(look) is Look:   # the decoder's message (every cycle of a run): its attributes as they are
            ball = look.ball
            return self._judge(look.cycle, look.mode, ball.x, ball.y, look.events, look.players)
        ball = _get(look, "ball")
        return self._judge(
            int(_get(look, "cycle", 0)), str(_get(look, "mode", "") or ""),
            float(_get(ball, "x", 0.0)), float(_get(ball, "y", 0.0)),
            [_Ev(_get(ev, "type"), _get(ev, "by")) for ev in _get(look, "events", None) or ()],
            [_Pl(_player_id(p), float(_get(p, "x", 0.0)), float(_get(p, "y", 0.0)))
             for p in _get(look, "players", None) or ()])

    def _judge(self, cycle: int, mode: str, bx: float, by_: float, events, players) -> EpisodeResult | None:
        """One look: ``events`` items have .type/.by, ``players`` items .id/.x/.y (list order kept).

        The steps, in this order, each deciding the episode or passing on to the next: the events of
        the step into this look, the play mode, the ball's position, who is at the ball, the time.
        """
        self._advance_clock(cycle)
        decided = (self._end_by_events(events, mode, bx)
                   or self._end_by_play_mode(mode, bx)
                   or self._end_by_ball_position(bx, by_)
                   or self._end_by_who_is_at_the_ball(players, bx, by_)
                   or self._end_by_time())
        return None if decided is None else self._finish(decided.end, decided.by)

    def _advance_clock(self, cycle: int) -> None:
        """The first look fed is t = 0; ``elapsed`` never runs backwards below 0."""
        if self.start_cycle is None:
            self.start_cycle = cycle
        elapsed = cycle - self.start_cycle
        self.elapsed = elapsed if elapsed > 0 else 0

    def _end_by_events(self, events, mode: str, bx: float) -> _End | None:
        """The events of the step into this look, in order: a touch by the receiver is the reception;
        an opponent's kick or catch, or an offside, ends it at once; a goal or out is checked after
        all the touches (a goal event or goal_l with the ball on the wrong side is out of bounds)."""
        if not events:
            return None
        goal_by, goal_seen, out_seen = None, False, False
        for ev in events:
            et, who = ev.type, ev.by
            if et == "kick":
                if who == self.receiver:
                    self._receive()
                elif who != self.kicker and self._is_opponent(who):
                    return _End(CAPTURED_BY_DEFENSE, who)
            elif et == "catch":
                if who is None or self._is_opponent(who):
                    return _End(CAPTURED_BY_DEFENSE, who)
            elif et == "offside":
                return _End(OFFSIDE, who)
            elif et == "goal":
                goal_seen, goal_by = True, who
            elif et == "out":
                out_seen = True
        if goal_seen or mode == "goal_l":
            return _End(OUT_OF_BOUNDS if mode == "goal_r" or bx < 0 else GOAL, goal_by)
        if out_seen:
            return _End(OUT_OF_BOUNDS)
        return None

    def _end_by_play_mode(self, mode: str, bx: float) -> _End | None:
        """The play mode (the common modes are neutral: one set lookup); goal_l without a goal event
        is judged as the events' step judges it."""
        if mode in _NEUTRAL_MODES:
            return None
        if mode == "goal_l":
            return _End(OUT_OF_BOUNDS if bx < 0 else GOAL)
        end = self._mode_end(mode)
        return None if end is None else _End(end)

    @staticmethod
    def _end_by_ball_position(bx: float, by_: float) -> _End | None:
        """The ball entirely behind the goal line between the posts is a goal; entirely over a line of
        HFO's half field (by more than the ball's radius, the referee's rule) is out of bounds."""
        if bx < 0 or bx > _GOAL_LINE_OUT or by_ > _TOUCH_OUT or by_ < -_TOUCH_OUT:
            if bx > _GOAL_LINE_OUT and abs(by_) < PITCH.goal_half_width:
                return _End(GOAL)
            return _End(OUT_OF_BOUNDS)
        return None

    def _end_by_who_is_at_the_ball(self, players, bx: float, by_: float) -> _End | None:
        """The receiver within the kickable distance receives the pass; an opponent within it while no
        attacker is, on TURNOVER_CYCLES consecutive looks, captures the ball (HFO's TURNOVER_TIME)."""
        # |dx| or |dy| beyond the kickable distance is beyond it: hypot is only needed near the ball
        opp_near, att_near = None, False
        k = self.kickable
        for p in players:
            dx = p.x - bx
            if dx > k or dx < -k:
                continue
            dy = p.y - by_
            if dy > k or dy < -k or math.hypot(dx, dy) > k:
                continue
            pid = p.id
            if pid == self.receiver:
                self._receive()
                att_near = True
            elif pid == self.kicker:
                att_near = True
            elif opp_near is None and self._is_opponent(pid):
                opp_near = pid
        if opp_near is None or att_near:
            self._near_count = 0
            return None
        self._near_count += 1
        return _End(CAPTURED_BY_DEFENSE, opp_near) if self._near_count >= TURNOVER_CYCLES else None

    def _end_by_time(self) -> _End | None:
        """max_cycles after t = 0 the episode is out of time."""
        return _End(OUT_OF_TIME) if self.elapsed >= self.max_cycles else None
