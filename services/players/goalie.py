"""The goalie (side r, not learning): guards the ball-goal bisector, intercepts and catches.

Everything comes from its own world model (noisy sightings; the ball's path is predicted with
``pos += v; v *= ball_decay``), the pitch and the parameters from its init reply.  One decision a
cycle, its goal being the one at x = +pitch_length / 2 (52.5):

* **catch** when the ball lies in the catch rectangle (``catchable_area_l`` along body + dir, dir
  in [-90, 90], ``catchable_area_w`` wide, less a noise margin), in play_on, inside its penalty
  area, and the catch ban of its last try is over;
* **clear** the ball when it is kickable but cannot be caught (ban, outside the area);
* **intercept**: for every future cycle n of the ball's predicted path (the ball's position at the
  start of cycle t + n, when a catch could be tried) it checks whether n commands bring it within
  catch reach, by either of two plans, each simulated with the dash model (accel = power *
  dash_power_rate * dir_rate, speed <= player_speed_max, velocity * player_decay): dash at once in
  the target's direction relative to the body (a side or back dash, rcssserver 19's
  ``side_dash_rate`` 0.4 / ``back_dash_rate`` 0.7), or turn first (one or more cycles: the turn is
  divided by 1 + inertia_moment * speed) and then dash straight (the planning:
  :mod:`services.players.goalie_planning`).  It takes the earliest cycle that either plan reaches,
  inside its penalty area and before the goal line.  A **shot** (the path
  crosses the goal line between the posts) is always met that way, or when no cycle is reachable
  the goalie still throws itself at the nearest point of the path.  A **pass** is taken only when
  the goalie gets there before every attacker (1 m/cycle estimate); otherwise it stays in goal and
  guards against the shot that will come from where the attacker will meet the ball;
* **guard**: stand on the bisector of the angle the goal mouth makes at the ball (or at where an
  attacker will receive it), ``GUARD_DEPTH`` metres out from the goal line (less when the ball is
  near), body square to the ball's direction (``STANCE`` 90 degrees): a shot to either side is then
  a straight forward or back dash (1.0 / 0.7 of the effect) without a turn, and the ball at 90
  degrees is still inside the catch rectangle.

``--strength`` in [0, 1] (default 1, the strongest) scales:

* reaction delay ``round(3 * (1 - strength))`` cycles after the ball starts moving;
* dash power ``40 + 60 * strength``;
* interception look-ahead ``4 + 26 * strength`` cycles of the ball's path;
* catch reach: it plans to be within, and tries to catch within, ``catchable_area_l * (0.6 +
  0.4 * strength)``.

    python -m services.players.goalie --run R --connect tcp/127.0.0.1:7447 --side r --unum 1 [--strength X]
"""

from __future__ import annotations

import math

from common.protocol import InitReply, PlayerCmd
from services.players import skills
from services.players.agent import OpponentAgent, StrengthParams
from services.players.goalie_planning import Dashing, Plan, approach, dashing, intercept
from services.players.process import main_for
from services.players.world_model import WorldModel, norm_deg

GUARD_DEPTH = 2.0   # metres out from the goal line
STANCE = 90.0   # degrees between the body and the direction to the ball while guarding
MOVING = 0.25
#: margins for the noisy ball position: the catch is tried this much inside the rectangle
CATCH_MARGIN_L = 0.1
CATCH_MARGIN_W = 0.05
#: an interception plan must reach within this fraction of the catch reach (prediction noise)
PLAN_REACH = 0.85


class GoalieParams(StrengthParams):
    def __init__(self, strength: float = 1.0):
        super().__init__(strength, max_lookahead=30)
        self.reach = 0.6 + 0.4 * strength
        self.guard = GUARD_DEPTH


def catchable_now(wm: WorldModel, reach: float) -> tuple[bool, float]:
    """(ball inside the catch rectangle with the noise margins, catch direction)."""
    p = wm.params
    d = wm.ball_dist()
    rel = wm.rel_dir_to(wm.ball.x, wm.ball.y)
    direction = max(-90.0, min(90.0, rel))
    off = math.radians(rel - direction)
    u, v = d * math.cos(off), d * math.sin(off)
    length = p.catchable_area_l * reach - CATCH_MARGIN_L
    ok = 0.0 <= u <= length and abs(v) <= p.catchable_area_w / 2.0 - CATCH_MARGIN_W
    return ok, direction


class Goalie(OpponentAgent):
    role = "goalie"
    goalie = True
    narrow_within = 30.0   # the ball is always in front of it: keep it in the narrow, every-cycle view
    default_side = "r"
    default_unum = 1

    def __init__(self, side: str, unum: int, strength: float = 1.0):
        super().__init__(side, unum)
        self.p = GoalieParams(strength)
        self.sign = 1.0 if side == "r" else -1.0   # the side of the goal it keeps: r's is at x > 0
        self.goal_x = self.sign * self.wm.pitch.half_length   # x of that goal line (the table's pitch)
        self.moving_for = 0
        self.ban_until = -1
        self._dashing: Dashing | None = None

    def on_joined(self, reply: InitReply) -> None:
        super().on_joined(reply)
        self.goal_x = self.sign * self.wm.pitch.half_length   # the pitch of the init reply

    # ---------------------------------------------------------------- geometry
    def guard_point(self, bx: float | None = None, by: float | None = None) -> tuple[float, float]:
        """On the bisector of the angle the goal mouth makes at (bx, by) (default: the ball),
        ``GUARD_DEPTH`` metres out from the goal line (less when the ball is closer), inside the posts."""
        wm = self.wm
        gx, sign, post = self.goal_x, self.sign, wm.pitch.goal_half_width
        bx = wm.ball.x if bx is None else bx
        by = wm.ball.y if by is None else by
        a1 = math.atan2(-post - by, gx - bx)
        a2 = math.atan2(post - by, gx - bx)
        mid = math.atan2(math.sin(a1) + math.sin(a2), math.cos(a1) + math.cos(a2))
        depth = min(self.p.guard, max(0.5, abs(gx - bx) / 2.0))
        x = gx - sign * depth
        c = math.cos(mid)
        y = by + (x - bx) * math.tan(mid) if abs(c) > 1e-6 else 0.0
        return x, max(-post + 1.0, min(post - 1.0, y))

    def is_shot(self) -> bool:
        """The ball's predicted path crosses our goal line between the posts (plus a margin)."""
        wm = self.wm
        ball = wm.ball
        x, y, vx, vy = ball.x, ball.y, ball.vx, ball.vy
        sign, line = self.sign, abs(self.goal_x)
        if sign * x < line and sign * vx <= 0.0:
            return False   # moving away from (or along) the goal line: x never gets nearer to it
        decay = wm.params.ball_decay
        mouth = wm.pitch.goal_half_width + 1.0
        for _ in range(60):
            if sign * x >= line:
                return abs(y) <= mouth
            if vx * vx + vy * vy < 0.01:
                return False
            x, y, vx, vy = x + vx, y + vy, vx * decay, vy * decay
        return False

    def track(self, want_shot: bool = True) -> tuple[list[tuple[float, float]], bool]:
        """(path, :meth:`is_shot` if ``want_shot`` else False) in one pass along the ball's predicted
        path.  The path is the ball's positions after 1..lookahead cycles (the world model's
        ``ball_path``, the same arithmetic) up to 0.1 m before the goal line.  The states the path
        computes are the ones is_shot would step through (the same arithmetic), is_shot's checks of
        them are made on the way and it carries on from where the path stops only if still undecided."""
        wm = self.wm
        ball = wm.ball
        x, y, vx, vy = ball.x, ball.y, ball.vx, ball.vy
        d = wm.params.ball_decay
        sign, line = self.sign, abs(self.goal_x)
        near = line - 0.1
        mouth = wm.pitch.goal_half_width + 1.0
        shot = None   # is_shot's verdict once known; it checks the states 0..59 in turn
        if not want_shot:
            shot = False
        elif sign * x >= line:
            shot = abs(y) <= mouth
        elif vx * vx + vy * vy < 0.01:
            shot = False
        elif sign * vx <= 0.0:
            shot = False   # moving away from (or along) the goal line: x never gets nearer to it
        elif d < 1.0 and 0.0 <= d and sign * x + abs(vx) / (1.0 - d) + 1e-6 < line:
            shot = False   # stops short of the line: it moves at most |vx| / (1 - decay) along x
        out: list[tuple[float, float]] = []
        append = out.append
        look = self.p.lookahead
        i, stopped = 0, False
        for i in range(1, look + 1):  # noqa: B007  (i is read after the loop)
            x += vx
            y += vy
            vx *= d
            vy *= d
            if sign * x >= near:
                stopped = True   # state i is not in the path
                break
            append((x, y))
        if shot is None:
            # the states 1.. of the path lie before the line, so of is_shot's tests only the speed
            # one could have decided there, and the speed only decays: it did iff it does at the
            # last of them
            if look >= 60 or (0.0 <= d <= 1.0) is False:
                return out, self.is_shot()
            if not stopped:   # the path's states are 1..i
                if i and vx * vx + vy * vy < 0.01:
                    return out, False
                x, y, vx, vy = x + vx, y + vy, vx * d, vy * d
                i += 1
            elif vx * vx + vy * vy < 0.01:
                # state i (past the path) is slow, maybe state i - 1 was too: not known here
                return out, self.is_shot()
            while i < 60:
                if sign * x >= line:
                    shot = abs(y) <= mouth
                    break
                if vx * vx + vy * vy < 0.01:
                    shot = False
                    break
                x, y, vx, vy = x + vx, y + vy, vx * d, vy * d
                i += 1
            else:
                shot = False
        return out, shot

    def attacker_reach(self, path: list[tuple[float, float]], limit: int | None = None) -> int | None:
        """The first cycle an attacker (a fresh-enough sighting) reaches the ball's path (1 m/cycle);
        ``limit``: only cycles up to it (None when the first is later)."""
        wm = self.wm
        prm = wm.params
        reach = wm.pitch.kickable
        best = None
        side, cycle, hypot = wm.side, wm.cycle, math.hypot
        # a point missed by e metres: the next ones are missed too for (e - 1e-6) / inc cycles (the
        # ball comes at most its present speed nearer a cycle, the attacker 1 m more)
        ball = wm.ball
        inc = 1.0 + math.hypot(ball.vx, ball.vy) * (1.0 + 1e-9) + 1e-9
        if not prm.ball_decay <= 1.0:
            inc = math.inf
        size = len(path) if limit is None or limit > len(path) else limit
        for t in wm.players.values():   # wm.opponents(), without building the dict
            if t.side is None or t.side == side or cycle - t.seen > 10:
                continue
            tx, ty = t.x, t.y
            end = size if best is None else min(size, best - 1)   # only an earlier cycle can matter
            i = 0
            while i < end:
                bx, by = path[i]
                i += 1
                miss = hypot(bx - tx, by - ty) - reach - i
                if miss <= 0.0:
                    best = i
                    break
                miss -= 1e-6
                if miss > 0.0:
                    i += int(miss / inc)
        return best

    def dashing(self) -> Dashing:
        self._dashing = dz = dashing(self.wm, self.p.power, self._dashing)
        return dz

    def intercept_plan(self, path: list[tuple[float, float]]) -> Plan | None:
        """The earliest cycle of ``path`` (inside the penalty area) I can reach within catch reach."""
        wm = self.wm
        radius = wm.params.catchable_area_l * self.p.reach * PLAN_REACH
        return intercept(self.dashing(), wm, path, radius, wm.pitch.penalty_area, self.sign)

    # ---------------------------------------------------------------- moving
    def go_to(self, tx: float, ty: float, tolerance: float) -> list | None:
        """The quicker of a dash in the target's direction and turn-then-dash (None once there)."""
        return approach(self.dashing(), self.wm, tx, ty, tolerance)

    def face_ball(self, cmd: PlayerCmd, stance: float) -> None:
        """Turn so that the ball is ``stance`` degrees off the body (the nearer side) if far off."""
        wm = self.wm
        ball_dir = wm.dir_to(wm.ball.x, wm.ball.y)
        a, b = norm_deg(ball_dir + stance), norm_deg(ball_dir - stance)
        side = a if abs(norm_deg(a - wm.body)) <= abs(norm_deg(b - wm.body)) else b
        turn = norm_deg(side - wm.body)
        if abs(turn) > 20.0:
            cmd.body = ["turn", round(skills.turn_moment(wm, turn), 1)]

    # ---------------------------------------------------------------- one cycle
    def find_ball(self, cmd: PlayerCmd) -> None:
        """The ball is lost: face the field (the play comes from there) while the head scans."""
        turn = norm_deg((180.0 if self.sign > 0 else 0.0) - self.wm.body)
        if abs(turn) > 60.0:
            cmd.body = ["turn", round(skills.turn_moment(self.wm, turn), 1)]

    def play(self, cmd: PlayerCmd) -> None:
        wm, p = self.wm, self.p
        self.look(cmd)
        if not wm.ball.known() or wm.ball_age() > 3:
            self.find_ball(cmd)
            return
        age = wm.ball_age()
        ball = wm.ball
        prm = wm.params
        # the catch rectangle lies within length + half width of me: farther, catchable_now says no
        # (its u, v have u*u + v*v = d*d; the margins are far above the rounding)
        near = prm.catchable_area_l * p.reach - CATCH_MARGIN_L + max(0.0, prm.catchable_area_w / 2.0)
        if math.hypot(ball.x - wm.x, ball.y - wm.y) > near * (1.0 + 1e-9) + 1e-9:
            ok = False
        else:
            ok, direction = catchable_now(wm, p.reach)
        if (ok and age <= 1 and wm.mode == "play_on" and wm.cycle >= self.ban_until
                and wm.pitch.penalty_area.contains(wm.ball.x, wm.ball.y, self.sign)):
            self.ban_until = wm.cycle + wm.params.catch_ban_cycle
            cmd.body = ["catch", round(direction, 1)]
            return
        if age <= 1 and wm.mode == "play_on" and wm.kickable():
            side = 1.0 if wm.ball.y >= 0 else -1.0
            cmd.body = skills.shoot(wm, self.goal_x - 30.0 * self.sign, 30.0 * side)
            return
        speed = math.hypot(wm.ball.vx, wm.ball.vy)
        self.moving_for = self.moving_for + 1 if (speed > MOVING and wm.mode == "play_on") else 0
        guard_from = None
        if wm.mode == "play_on" and (self.moving_for > p.delay or speed <= MOVING):
            path, shot = self.track(speed > MOVING)
            plan = self.intercept_plan(path)
            if shot and plan is not None:
                self.follow(cmd, plan)
                return
            if shot:   # not reachable in time by the estimate: still throw itself at the path
                cx, cy = min(path or [(wm.ball.x, wm.ball.y)], key=lambda b: math.hypot(b[0] - wm.x, b[1] - wm.y))
                cmd.body = self.go_to(cx, cy, tolerance=0.2)
                return
            # with a plan for cycle n only an attacker there by n matters (else it is taken)
            first = self.attacker_reach(path, None if plan is None else plan.n)
            if plan is not None and (first is None or plan.n < first):
                self.follow(cmd, plan)   # a pass (or a loose ball) it wins: come out and take it
                return
            if first is not None and speed > MOVING and first <= len(path):
                guard_from = path[first - 1]   # guard against the shot from where it will be received
        gx, gy = self.guard_point(*(guard_from or (None, None)))
        cmd.body = self.go_to(gx, gy, tolerance=0.5)
        if cmd.body is None:
            self.face_ball(cmd, STANCE)

    def follow(self, cmd: PlayerCmd, plan: Plan) -> None:
        if plan.cmd is not None:
            cmd.body = plan.cmd
            return
        # already on the path: keep the ball within the +-90 degrees a catch can reach
        if abs(self.wm.rel_dir_to(self.wm.ball.x, self.wm.ball.y)) > 80.0:
            self.face_ball(cmd, 0.0)

    def on_setup(self, ev, cmd) -> None:
        self.moving_for = 0
        self.ban_until = -1


def main(argv: list[str] | None = None) -> int:
    from services.players.process import run_player
    return run_player(Goalie, argv, "services.players.goalie", "The goalie: guards the goal, intercepts and catches.")


if __name__ == "__main__":
    main_for(Goalie, "services.players.goalie", "The goalie: guards the goal, intercepts and catches.")
