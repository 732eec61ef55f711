"""Play modes and the rules of the game, after rcssserver 19's referees (physics.py knows none of this).

The :class:`Referee` holds the play mode, score and rule state.  Once a cycle, after the physics
step, :meth:`Referee.analyse` runs its rules in order; each rule is one small class with an
``analyse(ref, world, cycle)`` method and can be left out (``use_offside``, ``free_kick_faults``
and ``back_passes`` switch theirs off).  What a rule decides is a mode change (announced by the
referee, heard by every player) and perhaps events for the trainer's look.

Mode names are rcssserver's.  Sides: a mode ``X_l`` favours (or, for goal/offside/faults, names) the
team ``l``; ``l`` attacks +x.  ``offside_l``, ``free_kick_fault_l``, ``catch_fault_l`` and
``back_pass_l`` name the offending team, and the restart then goes to the other one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from sim_server.physics import World, place_ball

#: restarts that go to play_on as soon as somebody kicks (rcssserver's FreeKickRef)
KICK_RESTARTS = ("free_kick", "indirect_free_kick", "kick_in", "corner_kick", "kick_off")
#: restarts after which the attackers may be offside (not goal kick, kick in, corner kick)
OFFSIDE_RESTARTS = ("free_kick", "indirect_free_kick", "kick_off")
#: stoppages: time stands still, nobody may kick; after a wait the restart follows
STOPPAGES = ("goal", "offside", "foul_charge", "foul_push", "foul_multiple_attack", "foul_ballout",
             "back_pass", "free_kick_fault", "catch_fault", "illegal_defense")

_STOPPAGE_MODES = {f"{m}_{s}" for m in STOPPAGES for s in "lr"}
_NO_KICK_MODES = _STOPPAGE_MODES | {"before_kick_off", "time_over", "first_half_over", "pause", "human_judge"}


def other(side: str) -> str:
    return "r" if side == "l" else "l"


def split_mode(mode: str) -> tuple[str, str | None]:
    """``"free_kick_l"`` -> ``("free_kick", "l")``; ``"play_on"`` -> ``("play_on", None)``."""
    if mode.endswith(("_l", "_r")):
        return mode[:-2], mode[-1]
    return mode, None


def kick_allowed(mode: str) -> bool:
    return mode not in _NO_KICK_MODES


def catch_allowed(mode: str) -> bool:
    return mode == "play_on"


def time_runs(mode: str) -> bool:
    return mode not in _NO_KICK_MODES


@dataclass(slots=True)
class Referee:
    """The play mode and everything the rules remember between cycles."""

    world: World
    mode: str = "before_kick_off"
    kind: str = "before_kick_off"  # split_mode(mode), kept in step with it by set_mode
    side: str | None = None
    score: dict[str, int] = field(default_factory=lambda: {"l": 0, "r": 0})
    time: int = 0  # game time in cycles: advances only while time_runs(mode)
    mode_since: int = 0  # cycle the current mode started
    last_toucher: str | None = None
    last_kicker: str | None = None
    indirect_by: str | None = None  # the taker of an indirect free kick while "indirect mode" holds
    taker: str | None = None  # who took the last restart (free-kick fault watch)
    taker_dashed: bool = False
    offside_candidates: dict[str, tuple[float, float]] = field(default_factory=dict)
    restart_at: tuple[float, float] | None = None  # where the restart after a stoppage goes
    goal_kick_taken: bool = False
    kick_mark: int = 0  # kicks of this step made before the current mode began (set_mode mid-step)
    stuck_at: tuple[float, float] = (0.0, 0.0)
    stuck_since: int = 0
    #: mode changes in this step (heard as {"from": "referee", "msg": mode})
    calls: list[str] = field(default_factory=list)
    #: (type, by) for the look: goal, out, offside (kick/catch/collision come from the physics)
    events: list[tuple[str, str | None]] = field(default_factory=list)
    rules: list = field(default_factory=list)

    def __post_init__(self) -> None:
        if not self.rules:
            self.rules = default_rules(self.world.params)

    # ---- mode changes -------------------------------------------------------------------
    def set_mode(self, mode: str, cycle: int) -> None:
        """Change the play mode (a referee decision or the trainer's change_mode) and announce it."""
        self.mode = mode
        self.kind, self.side = kind, _side = split_mode(mode)
        self.mode_since = cycle
        self.kick_mark = len(self.world.kickers)
        self.calls.append(mode)
        if kind in KICK_RESTARTS or kind == "goal_kick":
            self.goal_kick_taken = False
            self.offside_candidates.clear()
        if mode == "play_on":
            self.stuck_at = (self.world.ball.x, self.world.ball.y)
            self.stuck_since = cycle

    def change_mode(self, mode: str, cycle: int) -> None:
        """The trainer's change_mode: no ball placement, rule memory of the old mode dropped."""
        self.taker = None
        self.indirect_by = None
        self.restart_at = None
        self.offside_candidates.clear()
        self.set_mode(mode, cycle)

    def begin_step(self) -> None:
        self.calls.clear()
        self.events.clear()
        self.kick_mark = 0

    # ---- the per-cycle analysis ---------------------------------------------------------
    def analyse(self, cycle: int, prev_ball: tuple[float, float]) -> None:
        """Run every rule once, after the physics step of ``cycle`` -> ``cycle + 1``."""
        w = self.world
        if w.touches:
            self.last_toucher = w.touches[-1]
        if w.kickers:
            self.last_kicker = w.kickers[-1]
        for rule in self.rules:
            rule.analyse(self, w, cycle, prev_ball)

    def on_catch(self, goalie_id: str, cycle: int) -> None:
        """A goalie caught the ball: free kick, or catch_fault outside its penalty area, or back_pass."""
        w = self.world
        g = w.players[goalie_id]
        self.offside_candidates.clear()
        if not in_penalty_area(w.params, g.side, w.ball.x, w.ball.y):
            w.ball.holder = None
            self.restart_at = (w.ball.x, w.ball.y)
            self.set_mode(f"catch_fault_{g.side}", cycle)
            return
        kicker = w.players.get(self.last_kicker) if self.last_kicker else None
        if (w.params.back_passes and kicker is not None and kicker.side == g.side and kicker.id != g.id
                and self.last_toucher == kicker.id):
            w.ball.holder = None
            self.restart_at = (w.ball.x, w.ball.y)
            self.set_mode(f"back_pass_{g.side}", cycle)
            return
        self.set_mode(f"free_kick_{g.side}", cycle)
        self.last_toucher = goalie_id

    def on_failed_kick(self, pid: str, dist: float, cycle: int) -> None:
        """An offside candidate that tries to kick within offside_active_area_size of the ball (and
        misses it) is offside too (rcssserver's OffsideRef)."""
        p = self.world.params
        if (p.use_offside and self.mode == "play_on" and pid in self.offside_candidates
                and dist <= p.offside_active_area_size):
            self.restart_at = self.offside_candidates.pop(pid)
            self.offside_candidates.clear()
            self.events.append(("offside", pid))
            self.set_mode(f"offside_{self.world.players[pid].side}", cycle)

    def move_problem(self, pid: str) -> str | None:
        """Why a player's own move is not allowed now, or None."""
        w = self.world
        if self.mode in ("before_kick_off", "goal_l", "goal_r"):
            return None
        pl = w.players[pid]
        if pl.goalie and w.ball.holder == pid and self.mode == f"free_kick_{pl.side}":
            if pl.goalie_moves >= w.params.goalie_max_moves:
                return "too_many_moves"
            return None
        return f"move is not allowed in {self.mode}"


# --------------------------------------------------------------------------------------
# Geometry helpers
# --------------------------------------------------------------------------------------
def in_penalty_area(p, side: str, x: float, y: float) -> bool:
    """Inside the penalty area that ``side`` defends (l defends -x)."""
    half = p.pitch_length / 2.0
    if abs(y) > p.penalty_area_width / 2.0:
        return False
    if side == "l":
        return -half <= x <= -half + p.penalty_area_length
    return half - p.penalty_area_length <= x <= half


def out_of_penalty_areas(p, x: float, y: float) -> tuple[float, float]:
    """Move a point out of both penalty areas (to the area's front line), as drop ball does."""
    half = p.pitch_length / 2.0
    front = half - p.penalty_area_length
    if abs(y) <= p.penalty_area_width / 2.0 and abs(x) > front:
        x = math.copysign(front, x)
    return x, y


# --------------------------------------------------------------------------------------
# The rules, in the order they run
# --------------------------------------------------------------------------------------
class OffsideRule:
    """Candidates at each kick (play_on and the offside restarts); called when one touches the ball."""

    def analyse(self, ref: Referee, w: World, cycle: int, prev_ball) -> None:
        kind = ref.kind
        if ref.mode != "play_on" and kind not in OFFSIDE_RESTARTS:
            return
        kickers = set(w.kickers)
        for pid in w.touches:
            toucher = w.players.get(pid)
            if toucher is None:
                continue
            if pid in ref.offside_candidates:
                x, y = ref.offside_candidates[pid]
                ref.offside_candidates.clear()
                ref.restart_at = (x, y)
                ref.events.append(("offside", pid))
                ref.set_mode(f"offside_{toucher.side}", cycle)
                return
            if ref.offside_candidates and w.players[next(iter(ref.offside_candidates))].side != toucher.side:
                ref.offside_candidates.clear()
            if pid in kickers:
                ref.offside_candidates = self.candidates(w, toucher.id)

    @staticmethod
    def candidates(w: World, kicker_id: str) -> dict[str, tuple[float, float]]:
        kicker = w.players[kicker_id]
        sign = 1.0 if kicker.side == "l" else -1.0  # l attacks +x
        opp = sorted((sign * p.x for p in w.players.values() if p.side != kicker.side), reverse=True)
        second_last = opp[1] if len(opp) >= 2 else 0.0
        line = max(second_last, sign * w.ball.x, 0.0)
        return {p.id: (p.x, p.y) for p in w.players.values()
                if p.side == kicker.side and p.id != kicker_id and sign * p.x > line}


class FreeKickFaultRule:
    """The taker of a restart kicks again, having dashed, before anyone else touched the ball."""

    def analyse(self, ref: Referee, w: World, cycle: int, prev_ball) -> None:
        if ref.taker is None or ref.mode != "play_on":
            return
        kickers = set(w.kickers)
        for pid in w.touches:
            if pid != ref.taker:
                ref.taker = None
                return
            if pid in kickers and ref.taker_dashed:
                side = w.players[pid].side
                ref.taker = None
                ref.restart_at = (w.ball.x, w.ball.y)
                ref.set_mode(f"free_kick_fault_{side}", cycle)
                return
        if ref.taker in w.dashers:
            ref.taker_dashed = True


class IndirectRule:
    """Indirect mode (a goal does not count) ends when a player other than the taker touches."""

    def analyse(self, ref: Referee, w: World, cycle: int, prev_ball) -> None:
        if ref.indirect_by is not None and ref.mode == "play_on":
            if any(pid != ref.indirect_by for pid in w.touches):
                ref.indirect_by = None


class RestartTakenRule:
    """free_kick, indirect_free_kick, kick_in, corner_kick, kick_off -> play_on in the cycle of the
    kick (or when the ball moves); goal_kick -> play_on once the kicked ball leaves the area."""

    def analyse(self, ref: Referee, w: World, cycle: int, prev_ball) -> None:
        kind, side = ref.kind, ref.side
        b = w.ball
        kickers = w.kickers[ref.kick_mark:]  # not the kicks made before this mode began (a catch mid-step)
        if kind == "goal_kick":
            if kickers:
                ref.goal_kick_taken = True
            if ref.goal_kick_taken and not in_penalty_area(w.params, side, b.x, b.y):
                self._taken(ref, w, cycle, None)
            return
        if kind not in KICK_RESTARTS:
            return
        if kickers:
            self._taken(ref, w, cycle, kickers[0])
            if kind == "indirect_free_kick":
                ref.indirect_by = kickers[0]
        elif b.holder is None and math.hypot(b.vx, b.vy) > w.params.stopped_ball_vel:
            self._taken(ref, w, cycle, None)

    @staticmethod
    def _taken(ref: Referee, w: World, cycle: int, taker: str | None) -> None:
        ref.taker = taker if w.params.free_kick_faults else None
        ref.taker_dashed = False
        ref.set_mode("play_on", cycle)


class GoalRule:
    """The ball wholly over a goal line between the posts; not while indirect mode holds."""

    def analyse(self, ref: Referee, w: World, cycle: int, prev_ball) -> None:
        if ref.mode != "play_on":
            return
        p, b = w.params, w.ball
        line = p.pitch_length / 2.0 + p.ball_size
        if abs(b.x) <= line or abs(prev_ball[0]) > line:
            return
        x0, y0 = prev_ball
        edge = math.copysign(line, b.x)
        t = (edge - x0) / (b.x - x0) if b.x != x0 else 1.0
        y_cross = y0 + t * (b.y - y0)
        if abs(y_cross) >= p.goal_width / 2.0:
            return  # wide: the out-of-bounds rule handles it
        if ref.indirect_by is not None:
            ref.indirect_by = None
            OutOfBoundsRule.goal_line(ref, w, cycle, b.x, b.y)
            return
        scorer_side = "l" if b.x > 0 else "r"
        ref.score[scorer_side] += 1
        b.vx = b.vy = 0.0
        ref.events.append(("goal", ref.last_kicker))
        ref.restart_at = (0.0, 0.0)
        ref.set_mode(f"goal_{scorer_side}", cycle)


class OutOfBoundsRule:
    """Over a touch line -> kick_in; over a goal line (no goal) -> goal_kick or corner_kick."""

    def analyse(self, ref: Referee, w: World, cycle: int, prev_ball) -> None:
        if ref.mode != "play_on":
            return
        p, b = w.params, w.ball
        hx, hy = p.pitch_length / 2.0 + p.ball_size, p.pitch_width / 2.0 + p.ball_size
        if abs(b.x) > hx:
            self.goal_line(ref, w, cycle, b.x, b.y)
        elif abs(b.y) > hy:
            toucher = w.players.get(ref.last_toucher) if ref.last_toucher else None
            side = other(toucher.side) if toucher else ("r" if b.x < 0 else "l")
            x = max(-p.pitch_length / 2.0, min(p.pitch_length / 2.0, b.x))
            ref.events.append(("out", ref.last_toucher))
            place_ball(w, x, math.copysign(p.pitch_width / 2.0, b.y))
            ref.set_mode(f"kick_in_{side}", cycle)

    @staticmethod
    def goal_line(ref: Referee, w: World, cycle: int, x: float, y: float) -> None:
        p = w.params
        defender = "r" if x > 0 else "l"
        toucher = w.players.get(ref.last_toucher) if ref.last_toucher else None
        ref.events.append(("out", ref.last_toucher))
        if toucher is not None and toucher.side == defender:
            place_ball(w, math.copysign(p.pitch_length / 2.0 - p.ckick_margin, x),
                       math.copysign(p.pitch_width / 2.0 - p.ckick_margin, y))
            ref.set_mode(f"corner_kick_{other(defender)}", cycle)
        else:
            place_ball(w, math.copysign(p.pitch_length / 2.0 - p.goal_area_length, x),
                       math.copysign(p.goal_area_width / 2.0, y))
            ref.set_mode(f"goal_kick_{defender}", cycle)


class StoppageRule:
    """After a stoppage's wait: goal -> kick_off of the side that conceded; offside, faults ->
    free kick (indirect for catch_fault and back_pass) of the other side where the fault was."""

    def analyse(self, ref: Referee, w: World, cycle: int, prev_ball) -> None:
        kind, side = ref.kind, ref.side
        if kind not in STOPPAGES or side is None:
            return
        p = w.params
        wait = {"goal": p.after_goal_wait, "offside": p.after_offside_wait}.get(kind, p.after_fault_wait)
        if cycle + 1 - ref.mode_since < wait:
            return
        x, y = ref.restart_at or (w.ball.x, w.ball.y)
        ref.restart_at = None
        if kind == "goal":
            place_ball(w, 0.0, 0.0)
            ref.set_mode(f"kick_off_{other(side)}", cycle)
            return
        restart = "indirect_free_kick" if kind in ("catch_fault", "back_pass") else "free_kick"
        if kind == "back_pass":
            x, y = out_of_goal_area(p, side, x, y)
        place_ball(w, x, y)
        ref.set_mode(f"{restart}_{other(side)}", cycle)


def out_of_goal_area(p, side: str, x: float, y: float) -> tuple[float, float]:
    half = p.pitch_length / 2.0
    sign = -1.0 if side == "l" else 1.0
    if abs(y) <= p.goal_area_width / 2.0 and sign * x > half - p.goal_area_length:
        x = sign * (half - p.goal_area_length)
    return x, y


class DropBallRule:
    """A restart not taken within drop_ball_time cycles, or a ball stuck within ball_stuck_area in
    play_on for drop_ball_time cycles -> drop_ball (out of the penalty areas), then play_on."""

    def analyse(self, ref: Referee, w: World, cycle: int, prev_ball) -> None:
        p, b = w.params, w.ball
        if p.drop_ball_time <= 0:
            return
        kind = ref.kind
        if kind in KICK_RESTARTS or kind == "goal_kick":
            if cycle + 1 - ref.mode_since > p.drop_ball_time:
                self.drop(ref, w, cycle)
            return
        if ref.mode != "play_on":
            return
        if w.kickers or math.hypot(b.x - ref.stuck_at[0], b.y - ref.stuck_at[1]) > p.ball_stuck_area:
            ref.stuck_at = (b.x, b.y)
            ref.stuck_since = cycle + 1
        elif cycle + 1 - ref.stuck_since > p.drop_ball_time:
            self.drop(ref, w, cycle)

    @staticmethod
    def drop(ref: Referee, w: World, cycle: int) -> None:
        x, y = out_of_penalty_areas(w.params, w.ball.x, w.ball.y)
        place_ball(w, x, y)
        ref.taker = None
        ref.set_mode("drop_ball", cycle)
        ref.set_mode("play_on", cycle)


class ClearBallAreaRule:
    """While a restart is pending, the other side is moved out of a circle of 9.15 + player_size
    around the ball every cycle (offside_kick_margin for the offending side of an offside); in a
    goal kick also out of the kicking side's penalty area."""

    def analyse(self, ref: Referee, w: World, cycle: int, prev_ball) -> None:
        kind, side = ref.kind, ref.side
        if side is None:
            return
        p = w.params
        if kind in KICK_RESTARTS or kind == "goal_kick":
            away, radius = other(side), p.center_circle_r + p.player_size
        elif kind == "offside":
            away, radius = side, p.offside_kick_margin + p.player_size
        else:
            return
        bx, by = w.ball.x, w.ball.y
        for pl in w.players.values():
            if pl.side != away:
                continue
            if kind == "goal_kick" and in_penalty_area(p, side, pl.x, pl.y):  # out of the area, to its front
                half = p.pitch_length / 2.0 - p.penalty_area_length
                pl.x = (-half + p.player_size) if side == "l" else (half - p.player_size)
                pl.vx = pl.vy = 0.0
            dx, dy = pl.x - bx, pl.y - by
            d = math.hypot(dx, dy)
            if d >= radius:
                continue
            if d < 1e-6:  # on the ball: back towards its own goal
                dx, dy, d = (-1.0 if pl.side == "l" else 1.0), 0.0, 1.0
            pl.x, pl.y = bx + dx / d * radius, by + dy / d * radius
            pl.vx = pl.vy = 0.0


class TimeRule:
    """Game time runs outside before_kick_off and the stoppages; time_over after the normal halves.
    A negative half_time ignores time (the training launcher passes half_time=-1)."""

    def analyse(self, ref: Referee, w: World, cycle: int, prev_ball) -> None:
        if not time_runs(ref.mode):
            return
        ref.time += 1
        half = w.params.half_time_cycles
        if half > 0 and ref.time >= half * w.params.nr_normal_halfs:
            ref.set_mode("time_over", cycle)


def default_rules(p) -> list:
    rules: list = []
    if p.use_offside:
        rules.append(OffsideRule())
    if p.free_kick_faults:
        rules.append(FreeKickFaultRule())
    rules += [IndirectRule(), RestartTakenRule(), GoalRule(), OutOfBoundsRule(), StoppageRule(),
              DropBallRule(), ClearBallAreaRule(), TimeRule()]
    return rules
