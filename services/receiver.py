"""The receiver (l2, learning): at "go" chooses a target cell with the Boltzmann policy and runs to
its centre; once the free kick is taken (play mode play_on) it intercepts the ball (earliest
reachable point of its path) and shoots at once into the goal cell farthest from the goalie when
it gets the ball.  It never dribbles.

    python -m services.receiver --run R --connect tcp/127.0.0.1:7447 --side l --unum 2 --experiment N --seed S
           [--trial K] [--state FILE] [--init-weights W1,..,W5]
"""

from __future__ import annotations

from common.protocol import PlayerCmd
from services import skills
from services.learner_agent import LearnerAgent
from services.learning import CELL_CENTRES, GOAL_CELLS
from services.player_base import main_for, run_player

GOAL_TARGETS = [(float(CELL_CENTRES[k, 0]), float(CELL_CENTRES[k, 1])) for k in GOAL_CELLS]


class Receiver(LearnerAgent):
    role = "receiver"
    default_side = "l"
    default_unum = 2
    teammate_unum = 1

    def kicker_pos(self):
        t = self.wm.player(self.teammate_id)
        return (t.x, t.y) if t is not None and t.known() else None

    def receiver_pos(self):
        return (self.wm.x, self.wm.y)

    def on_target(self) -> None:
        self.shots = 0

    def setup_scan(self, cmd: PlayerCmd, k: int) -> None:
        """Wide look at the ball side first, then turn round and look at the goal side (normal view)."""
        cmd.neck = skills.neck_to(self.wm, 0.0)
        if k % 2 == 0:
            cmd.view = "wide"
        else:
            cmd.view = "normal"
            cmd.body = ["turn", 180.0]

    def play(self, cmd: PlayerCmd) -> None:
        wm = self.wm
        self.look(cmd)
        if self.target is None:
            return
        if wm.kickable() and wm.mode == "play_on":
            gx, gy = skills.shoot_target(wm, 52.5, GOAL_TARGETS)
            cmd.body = skills.shoot(wm, gx, gy)
            self.shots += 1
            return
        if wm.mode == "play_on" and wm.ball.known() and wm.ball_age() <= 3:
            cmd.body = skills.intercept(wm)
        else:
            cmd.body = skills.run_to(wm, *self.target, tolerance=0.8)


def main(argv: list[str] | None = None) -> int:
    return run_player(Receiver, argv, "services.receiver", "The learning receiver of the free kick.")


if __name__ == "__main__":
    main_for(Receiver, "services.receiver", "The learning receiver of the free kick.")
