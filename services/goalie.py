"""The goalie (side r, not learning): holds the line between ball and goal centre, intercepts and catches.

Play, one decision a cycle from its own world model (its goal is the one at x = +52.5):

* ball within the catchable area (``catchable_area_l``, less a margin) and inside its penalty
  area, in play_on, no catch ban: ``["catch", dir]`` towards the ball;
* ball kickable but not catchable (outside the penalty area): clear it;
* ball moving towards the goal and the earliest reachable point of its path lies inside the
  penalty area: meet it if it is a shot (its path crosses the goal line between the posts: where it
  crosses the goalie's own line, else the earliest reachable point); a pass only inside the goal
  area or where the goalie beats every attacker to it (it does not leave its goal open);
* otherwise: stand on the bisector of the angle the goal mouth makes at the ball, ``GUARD_DEPTH``
  metres out from the goal line, half sideways to the ball (``STANCE`` degrees) so that it can dash
  either way across the shot at once (a dash direction instead of a turn) and still catch.

``--strength`` in [0, 1] (default 1) scales:

* reaction delay ``round(3 * (1 - strength))`` cycles after the ball starts moving;
* dash power ``40 + 60 * strength``;
* interception look-ahead ``4 + 26 * strength`` cycles;
* catch reach: it tries to catch within ``catchable_area_l * (0.6 + 0.4 * strength)``.

    python -m services.goalie --run R --connect tcp/127.0.0.1:7447 --side r --unum 1 [--strength X]
"""

from __future__ import annotations

import math

from common.protocol import PlayerCmd
from services import skills
from services.agent import OpponentAgent, StrengthParams
from services.player_base import main_for
from services.worldmodel import (
    GOAL_HALF_WIDTH,
    PENALTY_DEPTH,
    PENALTY_HALF_WIDTH,
    PITCH_HALF_LENGTH,
    norm_deg,
)

GUARD_DEPTH = 2.0   # metres out from the goal line (2 m saved more shots than 3.5 or 5 in a sweep)
STANCE = 60.0   # degrees between the body and the direction to the ball while guarding
GOAL_AREA_DEPTH = 5.5
GOAL_AREA_HALF_WIDTH = 9.16
MOVING = 0.25
CATCH_BAN = 5


class GoalieParams(StrengthParams):
    def __init__(self, strength: float = 1.0):
        super().__init__(strength, max_lookahead=30)
        self.reach = 0.6 + 0.4 * strength
        self.guard = GUARD_DEPTH


def in_goal_area(x: float, y: float, goal_x: float = PITCH_HALF_LENGTH) -> bool:
    sign = 1.0 if goal_x > 0 else -1.0
    return sign * x >= abs(goal_x) - GOAL_AREA_DEPTH and abs(y) <= GOAL_AREA_HALF_WIDTH


def in_penalty_area(x: float, y: float, goal_x: float = PITCH_HALF_LENGTH) -> bool:
    sign = 1.0 if goal_x > 0 else -1.0
    return sign * x >= abs(goal_x) - PENALTY_DEPTH and sign * x <= abs(goal_x) and abs(y) <= PENALTY_HALF_WIDTH


class Goalie(OpponentAgent):
    role = "goalie"
    goalie = True
    narrow_within = 30.0   # the ball is always in front of it: keep it in the narrow, every-cycle view
    default_side = "r"
    default_unum = 1

    def __init__(self, side: str, unum: int, strength: float = 1.0):
        super().__init__(side, unum)
        self.p = GoalieParams(strength)
        self.goal_x = PITCH_HALF_LENGTH if side == "r" else -PITCH_HALF_LENGTH
        self.moving_for = 0
        self.ban_until = -1

    def guard_point(self) -> tuple[float, float]:
        """On the bisector of the angle the goal mouth makes at the ball, ``GUARD_DEPTH`` metres out
        from the goal line (less when the ball is closer), inside the posts."""
        wm = self.wm
        gx = self.goal_x
        sign = 1.0 if gx > 0 else -1.0
        bx, by = wm.ball.x, wm.ball.y
        a1 = math.atan2(-GOAL_HALF_WIDTH - by, gx - bx)
        a2 = math.atan2(GOAL_HALF_WIDTH - by, gx - bx)
        mid = math.atan2(math.sin(a1) + math.sin(a2), math.cos(a1) + math.cos(a2))
        depth = min(self.p.guard, max(0.5, abs(gx - bx) / 2.0))
        x = gx - sign * depth
        c = math.cos(mid)
        y = by + (x - bx) * math.tan(mid) if abs(c) > 1e-6 else 0.0
        return x, max(-GOAL_HALF_WIDTH + 1.0, min(GOAL_HALF_WIDTH - 1.0, y))

    def is_shot(self) -> bool:
        """The ball's predicted path crosses our goal line between the posts (plus a margin)."""
        wm = self.wm
        x, y, vx, vy = wm.ball.x, wm.ball.y, wm.ball.vx, wm.ball.vy
        decay = wm.params["ball_decay"]
        sign = 1.0 if self.goal_x > 0 else -1.0
        for _ in range(60):
            if sign * x >= abs(self.goal_x):
                return abs(y) <= GOAL_HALF_WIDTH + 1.0
            if vx * vx + vy * vy < 0.01:
                return False
            x, y, vx, vy = x + vx, y + vy, vx * decay, vy * decay
        return False

    def wins_race(self, n: int) -> bool:
        """No attacker reaches the ball's path within ``n + 1`` cycles (by a 1 m/cycle estimate)."""
        wm = self.wm
        path = wm.ball_path(n + 1)
        reach = wm.params["player_size"] + wm.params["ball_size"] + wm.params["kickable_margin"]
        for t in wm.opponents().values():
            if wm.cycle - t.seen > 10:
                continue
            for k, (bx, by) in enumerate(path, start=1):
                if math.hypot(bx - t.x, by - t.y) - reach <= k:
                    return False
        return True

    def crossing(self) -> tuple[float, float] | None:
        """Where the ball's predicted path crosses the line x = my x (None if it does not)."""
        wm = self.wm
        x, y, vx, vy = wm.ball.x, wm.ball.y, wm.ball.vx, wm.ball.vy
        decay = wm.params["ball_decay"]
        for _ in range(60):
            nx, ny = x + vx, y + vy
            if (nx - wm.x) * (x - wm.x) <= 0.0 and nx != x:
                k = (wm.x - x) / (nx - x)
                return wm.x, y + k * (ny - y)
            if vx * vx + vy * vy < 0.01:
                return None
            x, y, vx, vy = nx, ny, vx * decay, vy * decay
        return None

    def closest_on_path(self) -> tuple[float, float]:
        """The point of the ball's predicted path (up to the goal line) nearest to me."""
        wm = self.wm
        sign = 1.0 if self.goal_x > 0 else -1.0
        best, best_d = (wm.ball.x, wm.ball.y), 1e9
        for bx, by in wm.ball_path(self.p.lookahead):
            d = math.hypot(bx - wm.x, by - wm.y)
            if d < best_d:
                best, best_d = (bx, by), d
            if sign * bx >= abs(self.goal_x):
                break
        return best

    def play(self, cmd: PlayerCmd) -> None:
        wm, p = self.wm, self.p
        self.look(cmd)
        if not wm.ball.known():
            return
        dist = wm.ball_dist()
        catchable = wm.params["catchable_area_l"] * p.reach
        rel = wm.rel_dir_to(wm.ball.x, wm.ball.y)
        # the catch area is a 1.2 x 1.0 rectangle turned at most 90 degrees off the body: a ball
        # further round is still inside when its offset from the rectangle's axis is small
        in_reach = abs(rel) <= 90.0 or dist * math.sin(math.radians(abs(rel) - 90.0)) <= 0.45
        if (dist <= catchable and in_reach and wm.mode == "play_on" and wm.cycle >= self.ban_until
                and in_penalty_area(wm.ball.x, wm.ball.y, self.goal_x)):
            self.ban_until = wm.cycle + CATCH_BAN
            cmd.body = ["catch", round(max(-90.0, min(90.0, rel)), 1)]
            return
        if wm.kickable():
            side = 1.0 if wm.ball.y >= 0 else -1.0
            cmd.body = skills.shoot(wm, self.goal_x - 30.0 * (1 if self.goal_x > 0 else -1), 30.0 * side)
            return
        speed = math.hypot(wm.ball.vx, wm.ball.vy)
        towards = (wm.ball.vx > 0) == (self.goal_x > 0)
        self.moving_for = self.moving_for + 1 if (speed > MOVING and wm.mode == "play_on") else 0
        if self.moving_for > p.delay and towards:
            n, ix, iy = skills.intercept_point(wm, lookahead=p.lookahead, radius=catchable * 0.9)
            reachable = n < p.lookahead and in_penalty_area(ix, iy, self.goal_x)
            # a shot (its path crosses the goal line between the posts) is always met; a pass inside
            # the goal area, or in the penalty area when the goalie gets there before any attacker
            # (it does not leave its goal open to a receiver who would win the race)
            shot = self.is_shot()
            if reachable and not shot and (in_goal_area(ix, iy, self.goal_x) or self.wins_race(n)):
                cmd.body = skills.move_to(wm, ix, iy, tolerance=0.3, power=p.power)
                return
            if reachable and shot:
                # meet the shot where it crosses my line if I get there in time, else where reachable
                c = self.crossing()
                tx, ty = (ix, iy) if c is None or abs(c[1] - wm.y) > abs(n) * 1.0 + catchable else c
                cmd.body = skills.move_to(wm, tx, ty, tolerance=0.2, power=p.power, side_within=8.0)
                return
            if shot:   # not reachable in time by the estimate: still throw itself at the path
                cx, cy = self.crossing() or self.closest_on_path()
                cmd.body = skills.move_to(wm, cx, cy, tolerance=0.2, power=p.power, side_within=8.0)
                return
        gx, gy = self.guard_point()
        cmd.body = skills.move_to(wm, gx, gy, tolerance=0.6, power=p.power)
        if cmd.body is None:
            # stand half sideways (STANCE degrees off the ball): a shot to either side is a dash
            # 30 degrees off the body axis (0.8 of the effect forwards, 0.6 backwards), and the ball
            # stays inside the +-90 degrees a catch can reach
            ball_dir = wm.dir_to(wm.ball.x, wm.ball.y)
            side = norm_deg(ball_dir + STANCE)
            if abs(norm_deg(wm.body - side)) > 90.0:
                side = norm_deg(ball_dir - STANCE)
            turn = norm_deg(side - wm.body)
            if abs(turn) > 20.0:
                cmd.body = ["turn", round(skills.turn_moment(wm, turn), 1)]

    def on_setup(self, ev, cmd) -> None:
        self.moving_for = 0
        self.ban_until = -1


def main(argv: list[str] | None = None) -> int:
    from services.player_base import run_player
    return run_player(Goalie, argv, "services.goalie", "The goalie: guards the goal, intercepts and catches.")


if __name__ == "__main__":
    main_for(Goalie, "services.goalie", "The goalie: guards the goal, intercepts and catches.")
