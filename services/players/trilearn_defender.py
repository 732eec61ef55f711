"""The Trilearn-like defender (side r, not learning): the default opponent model (docs/opponents.md).

It plays UvA Trilearn Base's simple field player (../shared/REFERENCE-trilearn.md) from its own noisy
world model, one decision a cycle, the neck tracking the ball throughout:

1. ball confidence below ``--confidence``: search the ball;
2. ball kickable (play_on) -> kick at full speed to the opponents' goal line (x = -52.5 for side r) at
   y = +-0.4 x goal width, the sign alternating with the cycle's parity
   (:func:`services.players.skills.trilearn_shot_target`);
3. the fastest of its own team to the ball (:func:`services.players.trilearn.am_fastest`), in play_on
   and after the reaction delay -> intercept (:func:`services.players.skills.intercept`); with low
   stamina (below recover_dec_thr x stamina_max + 200) the dash power is cut to 30 x recovery;
4. farther than 1.5 + |x_self - x_ball| / 10 from its strategic position (:func:`strategic_position`)
   -> go there while the stamina is above the recovery threshold + 800, else turn to the ball;
5. else turn to the ball when more than 1 degree off.

The **strategic position** (Trilearn: the formation's home position shifted with the ball) is ours:
home ``HOME_OUT`` metres out from its goal line on the centre line, pulled towards the ball by
``ATTRACTION`` (x, y), never nearer the ball than ``BALL_GAP`` along x towards the ball's side
(it stays goal-side of the ball) and inside its half of the pitch width.  With the free kick at
x = 28.5 the defender stands 9.9 m goal-side of the kicker's line, between the ball and the
goal centre, before the kick, and outside the 9.15 m the free kick keeps it from the ball (at y = 0).

    python -m services.players.trilearn_defender --run R --connect E [--reaction-delay N] [--confidence C]
           [--dash-power P] [--seed S --trial K]
"""

from __future__ import annotations

import math

from common.geometry import PITCH
from common.protocol import PlayerCmd
from services.players import skills
from services.players.process import main_for, run_player
from services.players.trilearn import TrilearnAgent, TrilearnKnobs, am_fastest

HOME_OUT = 13.0
ATTRACTION = (0.1, 0.4)
BALL_GAP = 2.0
#: stamina thresholds (rcssserver 19: recover_dec_thr 0.3 x stamina_max 8000)
RECOVER_THRESHOLD = 0.3 * 8000.0
LOW_STAMINA = RECOVER_THRESHOLD + 200.0
HIGH_STAMINA = RECOVER_THRESHOLD + 800.0
#: the sense carries no recovery value: taken as its initial 1.0 (a 50-cycle episode never lowers it)
RECOVERY = 1.0
TIRED_POWER = 30.0
#: the knobs the calibration chose (docs/results/calibration-trilearn.md)
DEFENDER_DEFAULTS = TrilearnKnobs(reaction_delay=0, confidence=0.9, dash_power=100.0)


def strategic_position(bx: float, by: float, goal_x: float = PITCH.half_length) -> tuple[float, float]:
    """The defender's strategic position with the ball at (bx, by), defending the goal at ``goal_x``
    (see the module docstring)."""
    s = 1.0 if goal_x > 0 else -1.0
    hx = goal_x - s * HOME_OUT
    ax, ay = ATTRACTION
    x = hx + ax * (bx - hx)
    y = ay * by
    if s * (x - bx) < BALL_GAP:                # goal-side of the ball, by BALL_GAP at least
        x = bx + s * BALL_GAP
    x = max(-PITCH.half_length, min(PITCH.half_length, x))
    return x, max(-PITCH.half_width, min(PITCH.half_width, y))


class TrilearnDefender(TrilearnAgent):
    role = "defender"
    default_unum = 2
    knobs_defaults = DEFENDER_DEFAULTS
    seed_tag = 12

    def decide(self, cmd: PlayerCmd) -> None:
        wm, k = self.wm, self.k
        if wm.mode == "play_on" and wm.kickable():
            self.decision, self.target = "kick", skills.trilearn_shot_target(-self.goal_x, wm.cycle, wm.pitch.goal_half_width)
            cmd.body = skills.shoot(wm, *self.target)
            return
        if self.reacting() and am_fastest(wm, k.dash_power, "team"):
            power = k.dash_power if wm.stamina >= LOW_STAMINA else TIRED_POWER * RECOVERY
            self.decision, self.target = "intercept", None
            cmd.body = skills.intercept(wm, power=power)
            return
        sx, sy = strategic_position(wm.ball.x, wm.ball.y, self.goal_x)
        self.target = (sx, sy)
        if math.hypot(sx - wm.x, sy - wm.y) > 1.5 + abs(wm.x - wm.ball.x) / 10.0 and wm.stamina > HIGH_STAMINA:
            self.decision = "position"
            cmd.body = skills.run_to(wm, sx, sy, tolerance=0.0, power=k.dash_power)
            return
        self.decision = "face"
        self.face_ball(cmd)


DESCRIPTION = "The Trilearn-like defender: intercepts when fastest of its team, else holds its strategic position."


def main(argv: list[str] | None = None) -> int:
    return run_player(TrilearnDefender, argv, "services.players.trilearn_defender", DESCRIPTION)


if __name__ == "__main__":
    main_for(TrilearnDefender, "services.players.trilearn_defender", DESCRIPTION)
