"""The defender (side r, not learning): intercepts the moving ball, otherwise marks the receiver.

Play, one decision a cycle from its own world model:

* ball kickable: clear it (kick it hard away from the goal, towards the touch line);
* once the free kick is taken (play_on: a pass under way, or a loose ball): run to the earliest
  reachable point of the ball's decaying path (:func:`services.players.skills.intercept_point`), after a
  reaction delay;
* otherwise: mark the receiver - stand between the receiver and the ball, ``MARK_DIST`` metres
  from the receiver.

``--strength`` in [0, 1] (default 1) scales three things at once:

* reaction delay: ``round(3 * (1 - strength))`` cycles after the kick before it reacts;
* dash power: ``40 + 60 * strength``;
* interception look-ahead: ``4 + 46 * strength`` cycles of the ball's path are searched (a short
  look-ahead makes it chase the ball instead of cutting the pass off).

    python -m services.players.defender --run R --connect tcp/127.0.0.1:7447 --side r --unum 2 [--strength X]
"""

from __future__ import annotations

import math

from common.protocol import PlayerCmd
from services.players import skills
from services.players.agent import OpponentAgent, StrengthParams
from services.players.process import main_for

MARK_DIST = 2.0


class DefenderParams(StrengthParams):
    def __init__(self, strength: float = 1.0):
        super().__init__(strength, max_lookahead=50)


class Defender(OpponentAgent):
    role = "defender"
    narrow_within = 30.0   # keep the ball in the narrow, every-cycle view: the pass is what it plays
    default_side = "r"
    default_unum = 2

    def __init__(self, side: str, unum: int, strength: float = 1.0):
        super().__init__(side, unum)
        self.p = DefenderParams(strength)
        self.moving_for = 0

    def receiver(self):
        mates = [t for t in self.wm.opponents().values() if not t.goalie]
        if not mates:
            return None
        # the attacker farthest from the ball is the receiver (the kicker stands at the ball)
        return max(mates, key=lambda t: math.hypot(t.x - self.wm.ball.x, t.y - self.wm.ball.y))

    def play(self, cmd: PlayerCmd) -> None:
        wm, p = self.wm, self.p
        self.look(cmd)
        if not wm.ball.known():
            # lost: face the field the play comes from while the head scans
            turn = skills.norm_deg((180.0 if wm.side == "r" else 0.0) - wm.body)
            if abs(turn) > 60.0:
                cmd.body = ["turn", round(skills.turn_moment(wm, turn), 1)]
            return
        if wm.kickable():
            away = 1.0 if wm.y >= 0 else -1.0
            cmd.body = skills.shoot(wm, wm.x - 10.0, wm.y + 30.0 * away)
            return
        # once the free kick is taken (play_on) the ball is fair game, moving or lying loose
        self.moving_for = self.moving_for + 1 if wm.mode == "play_on" else 0
        if self.moving_for > p.delay:
            cmd.body = skills.intercept(wm, power=p.power, lookahead=p.lookahead)
            return
        r = self.receiver()
        if r is None:
            return
        dx, dy = wm.ball.x - r.x, wm.ball.y - r.y
        d = math.hypot(dx, dy) or 1.0
        k = min(MARK_DIST, d / 2.0) / d
        cmd.body = skills.run_to(wm, r.x + dx * k, r.y + dy * k, tolerance=0.5, power=p.power)

    def on_setup(self, ev, cmd) -> None:
        self.moving_for = 0


def main(argv: list[str] | None = None) -> int:
    from services.players.process import run_player
    return run_player(Defender, argv, "services.players.defender", "The defender: intercepts passes, marks the receiver.")


if __name__ == "__main__":
    main_for(Defender, "services.players.defender", "The defender: intercepts passes, marks the receiver.")
