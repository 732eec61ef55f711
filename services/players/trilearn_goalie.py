"""The Trilearn-like goalie (side r, not learning): the default opponent model (docs/opponents.md).

It plays UvA Trilearn Base's simple goalie (../shared/REFERENCE-trilearn.md) from its own noisy world
model, one decision a cycle, the neck tracking the ball throughout:

1. ball confidence below ``--confidence``: search the ball (:class:`~services.players.trilearn.TrilearnAgent`);
2. in play_on:

   1. ball **catchable** (within ``catchable_area_l`` less a noise margin, at most 90 degrees off the
      body, inside its penalty area, catch ban over) -> ``catch`` towards it (with ``--catch-probability``;
      else a fumble, see :mod:`services.players.trilearn`);
   2. ball **kickable** -> **clear**: a kick at full speed away from the goal, towards the touch line of
      the ball's side (``CLEAR_TARGET``);
   3. the ball's interception point (:func:`services.players.skills.intercept_point`) lies **inside its
      penalty area** and it is the **fastest of all players** to the ball
      (:func:`services.players.trilearn.am_fastest`), after the reaction delay -> **intercept**;

3. otherwise (and in every other play mode) **position on the rectangle** (:func:`rectangle_position`:
   from the ball's current position towards the goal centre): move there (``skills.move_to``, back and
   side dashes included) when more than ``POSITION_TOLERANCE`` away, else turn the body to the ball.

    python -m services.players.trilearn_goalie --run R --connect E [--reaction-delay N] [--confidence C]
           [--dash-power P] [--catch-probability Q] [--seed S --trial K]
"""

from __future__ import annotations

import math

from common.geometry import PITCH
from common.protocol import PlayerCmd
from services.players import skills
from services.players.process import main_for, run_player
from services.players.trilearn import (
    HORIZON,
    TrilearnAgent,
    TrilearnKnobs,
    am_fastest,
    dash_speed,
    in_penalty_area,
)

#: the rectangle: front edge 0.7 x penalty-area length out, sides at +- penalty-area width / 4
FRONT = 0.7 * PITCH.penalty_area.depth
SIDE = PITCH.penalty_area.half_width / 2.0
#: never deeper than this in front of the goal line
MIN_DEPTH = 1.0
POSITION_TOLERANCE = 0.5
INTERCEPT_TOLERANCE = 0.3
#: the interception point is planned at this fraction of the steady dash speed (the straight-line
#: estimate ignores the start-up and the turns, which a turn at speed makes long)
PLAN_SPEED = 0.7
#: the catch is tried this much inside catchable_area_l (the believed ball is noisy)
CATCH_MARGIN = 0.1
#: the clear: this far out from the goal line, at this |y| on the ball's side
CLEAR_TARGET = (30.0, 30.0)
#: the knobs the calibration chose (docs/results/calibration-trilearn.md)
GOALIE_DEFAULTS = TrilearnKnobs(reaction_delay=0, confidence=0.9, dash_power=100.0, catch_probability=1.0)


def rectangle_position(bx: float, by: float, goal_x: float = PITCH.half_length) -> tuple[float, float]:
    """Where the line from the ball (bx, by) to the centre of the goal at ``goal_x`` crosses the
    rectangle: its front edge ``FRONT`` out from the goal line, or, when that crossing lies beyond
    +-``SIDE``, the side it crosses; never deeper than ``MIN_DEPTH`` from the goal line (nor farther
    out than the front edge)."""
    s = 1.0 if goal_x > 0 else -1.0
    out = s * (goal_x - bx)           # metres the ball lies out from the goal line (< 0: behind it)
    front_x = goal_x - s * FRONT
    if out > 1e-9:
        y = by * FRONT / out          # the line crosses the front edge here
        if abs(y) <= SIDE:
            return front_x, y
    if abs(by) <= 1e-9:               # the ball on the goal line's normal through the centre, at or behind it
        return goal_x - s * MIN_DEPTH, 0.0
    depth = out * SIDE / abs(by)      # the crossing of the side y = +-SIDE, metres out from the line
    depth = min(FRONT, max(MIN_DEPTH, depth))
    return goal_x - s * depth, math.copysign(SIDE, by)


class TrilearnGoalie(TrilearnAgent):
    role = "goalie"
    goalie = True
    default_unum = 1
    knobs_defaults = GOALIE_DEFAULTS
    seed_tag = 11
    #: whether a point of the ball's path is reached in n cycles, for skills.intercept_point (None: the
    #: skill's own estimate; a what-if check may give another)
    reachable = None

    def __init__(self, side: str, unum: int, knobs: TrilearnKnobs | None = None, seed: int = 0, trial: int = 0):
        super().__init__(side, unum, knobs, seed, trial)
        self.ban_until = -1

    @classmethod
    def add_arguments(cls, parser) -> None:
        super().add_arguments(parser)
        parser.add_argument("--catch-probability", default=str(cls.knobs_defaults.catch_probability),
                            help="chance of trying a catch when the ball is catchable, else a fumble "
                                 f"(default {cls.knobs_defaults.catch_probability:g})")

    @classmethod
    def knobs_from_args(cls, ns) -> TrilearnKnobs:
        k = super().knobs_from_args(ns)
        try:
            q = float(ns.catch_probability)
        except ValueError:
            raise ValueError(f"--catch-probability must be a number, got {ns.catch_probability!r}") from None
        return TrilearnKnobs(k.reaction_delay, k.confidence, k.dash_power, q).validate()

    # ---------------------------------------------------------------- rules
    def catchable(self) -> tuple[bool, float]:
        """(catchable now, the catch direction relative to the body)."""
        wm = self.wm
        ball = wm.ball
        if wm.ball_age() > 1 or wm.cycle < self.ban_until or not in_penalty_area(ball.x, ball.y, self.goal_x):
            return False, 0.0
        rel = wm.rel_dir_to(ball.x, ball.y)
        ok = wm.ball_dist() <= wm.params.catchable_area_l - CATCH_MARGIN and abs(rel) <= 90.0
        return ok, rel

    def cycles_to_goal_line(self) -> int:
        """The interception search stops before the ball's predicted path crosses my goal line (a ball
        in the goal is not won there): with no reachable point before it, the point where the ball
        crosses is the interception point, and the goalie throws itself at it."""
        line = abs(self.goal_x)
        for n, (x, _) in enumerate(self.wm.ball_path(HORIZON), start=1):
            if self.sign * x >= line:
                return max(1, n - 1)
        return HORIZON

    def clear(self) -> list:
        wm = self.wm
        out, wide = CLEAR_TARGET
        side = 1.0 if wm.ball.y >= 0.0 else -1.0
        return skills.shoot(wm, self.goal_x - self.sign * out, side * wide)

    def decide(self, cmd: PlayerCmd) -> None:
        wm, k = self.wm, self.k
        if wm.mode == "play_on":
            ok, direction = self.catchable()
            if ok:
                self.ban_until = wm.cycle + wm.params.catch_ban_cycle
                if self.rng.random() < k.catch_probability:
                    self.decision = "catch"
                    cmd.body = ["catch", round(direction, 1)]
                else:
                    self.decision = "fumble"
                return
            if wm.kickable():
                self.decision = "clear"
                cmd.body = self.clear()
                return
            if self.reacting():
                reach = wm.params.catchable_area_l - CATCH_MARGIN   # it intercepts to catch
                _, ix, iy = skills.intercept_point(wm, horizon=self.cycles_to_goal_line(),
                                                   speed=PLAN_SPEED * dash_speed(k.dash_power, wm), radius=reach,
                                                   reachable=self.reachable)
                if in_penalty_area(ix, iy, self.goal_x) and am_fastest(wm, k.dash_power, "all"):
                    # like its positioning: back and side dashes where they avoid a turn
                    self.decision, self.target = "intercept", (ix, iy)
                    cmd.body = skills.move_to(wm, ix, iy, tolerance=INTERCEPT_TOLERANCE, power=k.dash_power)
                    if cmd.body is None:
                        self.face_ball(cmd)
                    return
        tx, ty = rectangle_position(wm.ball.x, wm.ball.y, self.goal_x)
        self.decision, self.target = "position", (tx, ty)
        cmd.body = skills.move_to(wm, tx, ty, tolerance=POSITION_TOLERANCE, power=k.dash_power)
        if cmd.body is None:
            self.decision = "face"
            self.face_ball(cmd)

    def on_setup(self, ev, cmd) -> None:
        super().on_setup(ev, cmd)
        self.ban_until = -1


DESCRIPTION = "The Trilearn-like goalie: positions on its rectangle, intercepts when fastest, catches."


def main(argv: list[str] | None = None) -> int:
    return run_player(TrilearnGoalie, argv, "services.players.trilearn_goalie", DESCRIPTION)

if __name__ == "__main__":
    main_for(TrilearnGoalie, "services.players.trilearn_goalie", DESCRIPTION)
