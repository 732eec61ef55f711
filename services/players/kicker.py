"""The kicker (l1, learning): at "go" chooses a target cell with the Boltzmann policy and kicks the
ball to its centre - a pass arriving with about ``PASS_END_SPEED``, or, for a goal cell, a shot as
hard as possible (a collect kick first when the ball lies badly for a strong kick).

    python -m services.players.kicker --run R --connect tcp/127.0.0.1:7447 --side l --unum 1 --experiment N --seed S
           [--trial K] [--state FILE] [--init-weights W1,..,W5]
"""

from __future__ import annotations

from common.protocol import PlayerCmd
from services.players import skills
from services.players.learning_player import LearnerAgent
from services.players.process import main_for, run_player

PASS_END_SPEED = 0.8
MAX_KICKS = 3


class Kicker(LearnerAgent):
    role = "kicker"
    default_side = "l"
    default_unum = 1
    teammate_unum = 2

    def on_target(self) -> None:
        self.kicks = 0
        self.passed = False

    def play(self, cmd: PlayerCmd) -> None:
        wm = self.wm
        if self.passed:
            # nothing more to do this episode: the wide view is seen only every third cycle, which
            # spares the server's perception work (and ours)
            if wm.view != "wide":
                cmd.view = "wide"
            return
        self.look(cmd)
        if self.target is None or not wm.ball.known():
            return
        if wm.kickable():
            end = None if self.target_is_goal() else PASS_END_SPEED
            cmd.body, final = skills.plan_kick(wm, *self.target, end_speed=end, two_step=self.kicks == 0)
            self.kicks += 1
            self.passed = final or self.kicks >= MAX_KICKS
        elif self.kicks:
            self.passed = True   # the ball left us after a collect kick: nothing more to do
        else:
            cmd.body = skills.intercept(wm)


def main(argv: list[str] | None = None) -> int:
    return run_player(Kicker, argv, "services.players.kicker", "The learning kicker of the free kick.")


if __name__ == "__main__":
    main_for(Kicker, "services.players.kicker", "The learning kicker of the free kick.")
