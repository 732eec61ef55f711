"""The receiver (l2, learning): at "go" chooses a target cell with the Boltzmann policy and runs to
its centre; once the free kick is taken (play mode play_on) it intercepts the ball (earliest
reachable point of its path) when that point lies within ``RECEIVE_RADIUS`` of its own cell
centre or within ``CLOSE_RADIUS`` of itself - a pass to another cell is not chased, so the
agreement of the two learners' targets decides the pass - and shoots at once when it gets the ball.
It never dribbles.  The shot (``--shot``):

* ``trilearn`` (default, with the default Trilearn-like opponents): UvA Trilearn Base's shot, the one
  the paper's receiver is read to take (../shared/REFERENCE-trilearn.md): full speed to the goal line at
  y = +-0.4 x goal width, the sign alternating with the cycle's parity
  (:func:`services.players.skills.trilearn_shot_target`); it does not look at the goalie;
* ``farthest`` (``freekick train --opponents planner`` passes it, so that the planner comparison reruns
  exactly): full speed into the centre of the goal cell whose direction is farthest from the goalie's
  (:func:`services.players.skills.shoot_target`).

    python -m services.players.receiver --run R --connect tcp/127.0.0.1:7447 --side l --unum 2 --experiment N --seed S
           [--trial K] [--state FILE] [--init-weights W1,..,W5] [--shot trilearn|farthest]
"""

from __future__ import annotations

import math

from common.protocol import PlayerCmd
from services.learning import CELL_CENTRES, GOAL_CELLS
from services.players import skills
from services.players.learning_player import LearnerAgent
from services.players.process import main_for, run_player
from services.players.world_model import norm_deg

RECEIVE_RADIUS = 5.0   # metres: a pass whose interception point is this close to our cell is ours
CLOSE_RADIUS = 3.0     # metres: a ball this close to us is ours wherever it was meant to go
PENALTY_CENTRE = (44.0, 0.0)
GOAL_TARGETS = [(float(CELL_CENTRES[k, 0]), float(CELL_CENTRES[k, 1])) for k in GOAL_CELLS]
SHOTS = ("trilearn", "farthest")


class Receiver(LearnerAgent):
    role = "receiver"
    default_side = "l"
    default_unum = 2
    teammate_unum = 1
    #: a pass whose interception point is this close to our cell is ours (a what-if check may change it)
    receive_radius: float = RECEIVE_RADIUS

    def __init__(self, *args, shot: str = "trilearn", **kwargs):
        super().__init__(*args, **kwargs)
        if shot not in SHOTS:
            raise ValueError(f"--shot must be one of {', '.join(SHOTS)}, got {shot!r}")
        self.shot = shot

    @classmethod
    def add_arguments(cls, parser) -> None:
        super().add_arguments(parser)
        parser.add_argument("--shot", choices=SHOTS, default="trilearn",
                            help="trilearn (default): full speed to +-0.4 x goal width, by the cycle's parity; "
                                 "farthest: into the goal cell farthest from the goalie (the planner opponents')")

    @classmethod
    def from_args(cls, ns):
        agent = super().from_args(ns)
        agent.shot = ns.shot
        return agent

    def shot_target(self) -> tuple[float, float]:
        if self.shot == "farthest":
            return skills.shoot_target(self.wm, self.wm.pitch.half_length, GOAL_TARGETS)
        return skills.trilearn_shot_target(self.wm.pitch.half_length, self.wm.cycle, self.wm.pitch.goal_half_width)

    def on_target(self) -> None:
        self.shots = 0

    def setup_scan(self, cmd: PlayerCmd, k: int) -> None:
        """Wide look at the ball side first, then turn round and look back (normal view)."""
        wm = self.wm
        cmd.view = self.setup_view(k)
        ball_dir = wm.dir_to(wm.ball.x, wm.ball.y) if wm.ball.known() else wm.body
        if k % 2 == 0:
            self.first_look = ball_dir
            cmd.neck = skills.neck_to(wm, norm_deg(ball_dir - wm.body))
            return
        # second look: towards the penalty area (where the opponents stand) unless the first, wide
        # look covered it; otherwise straight back.  The body turns (a residual speed shortens the
        # turn: moment / (1 + inertia * speed)) and the neck makes up the rest.
        first = getattr(self, "first_look", ball_dir)
        box = wm.dir_to(*PENALTY_CENTRE)
        want = box if abs(norm_deg(box - first)) > 60.0 else norm_deg(first + 180.0)
        turn = norm_deg(want - wm.body)
        speed = math.hypot(wm.vx, wm.vy)
        turned = max(-180.0, min(180.0, turn)) / (1.0 + wm.params.inertia_moment * speed)
        cmd.body = ["turn", round(max(-180.0, min(180.0, turn)), 1)]
        cmd.neck = skills.neck_to(wm, norm_deg(turn - turned))

    def play(self, cmd: PlayerCmd) -> None:
        wm = self.wm
        self.look(cmd)
        if self.target is None:
            return
        if wm.kickable() and wm.mode == "play_on":
            cmd.body = skills.shoot(wm, *self.shot_target())
            self.shots += 1
            return
        if wm.mode == "play_on" and wm.ball.known() and wm.ball_age() <= 3:
            # the pass is under way: go for it only where it comes to us (near our cell or near us);
            # a pass to a far cell is not chased - the agreement of the two targets is what is learned
            _, ix, iy = skills.intercept_point(wm)
            tx, ty = self.target
            if (math.hypot(ix - tx, iy - ty) <= self.receive_radius or math.hypot(ix - wm.x, iy - wm.y) <= CLOSE_RADIUS
                    or wm.ball_dist() <= CLOSE_RADIUS):
                cmd.body = skills.chase(wm, ix, iy)
                return
        cmd.body = skills.run_to(wm, *self.target, tolerance=0.8)


def main(argv: list[str] | None = None) -> int:
    return run_player(Receiver, argv, "services.players.receiver", "The learning receiver of the free kick.")


if __name__ == "__main__":
    main_for(Receiver, "services.players.receiver", "The learning receiver of the free kick.")
