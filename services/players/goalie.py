"""The goalie (side r, not learning): guards the ball-goal bisector, intercepts and catches.

Everything comes from its own world model (noisy sightings; the ball's path is predicted with
``pos += v; v *= ball_decay``).  One decision a cycle, its goal being the one at x = +52.5:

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
  divided by 1 + inertia_moment * speed) and then dash straight.  It takes the earliest cycle that
  either plan reaches, inside its penalty area and before the goal line.  A **shot** (the path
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
from functools import lru_cache

from common.protocol import PlayerCmd
from services.players import skills
from services.players.agent import OpponentAgent, StrengthParams
from services.players.process import main_for
from services.players.world_model import WorldModel, norm_deg

GUARD_DEPTH = 2.0   # metres out from the goal line
STANCE = 90.0   # degrees between the body and the direction to the ball while guarding
MOVING = 0.25
CATCH_BAN = 5
#: margins for the noisy ball position: the catch is tried this much inside the rectangle
CATCH_MARGIN_L = 0.1
CATCH_MARGIN_W = 0.05
#: a turn may leave the ball at most this far off the body (neck 90 + half the narrow view 30, less
#: a margin): further round the goalie would lose sight of it
VIEW_KEEP = 105.0
#: an interception plan must reach within this fraction of the catch reach (prediction noise)
PLAN_REACH = 0.85


class GoalieParams(StrengthParams):
    def __init__(self, strength: float = 1.0):
        super().__init__(strength, max_lookahead=30)
        self.reach = 0.6 + 0.4 * strength
        self.guard = GUARD_DEPTH


def dash_dir_rate(direction: float, side: float, back: float) -> float:
    """The dash's effect at ``direction`` degrees off the body (rcssserver 19: 1 ahead, ``side_dash_rate``
    0.4 at 90, ``back_dash_rate`` 0.7 back; the server's values come with the init reply)."""
    a = abs(direction)
    if a <= 90.0:
        return side + (1.0 - side) * (1.0 - a / 90.0)
    return back - (back - side) * (1.0 - (a - 90.0) / 90.0)


@lru_cache(maxsize=4096)
def run_distance(dashes: int, accel: float, v0: float, decay: float, vmax: float) -> float:
    """Metres covered along a straight line by ``dashes`` dashes of ``accel`` each, starting at ``v0``
    along that line (the speed capped at ``vmax``, times ``decay`` after each move)."""
    s, v = 0.0, v0
    for _ in range(max(0, dashes)):
        v = min(v + accel, vmax)
        s += v
        v *= decay
    return s


def reaches(dashes: int, accel: float, v0: float, decay: float, vmax: float, gap: float,
            coast: list[float] = ()) -> bool:
    """``run_distance(dashes, accel, v0, decay, vmax) >= gap``, without running the whole loop when
    the answer is sure (``coast``: :func:`coast_table` of ``decay``):

    * with accel, decay >= 0 and vmax > 0 a positive gap is passed only after a speed > 0, and from
      then on every speed is >= 0, so the distance never falls back below it: the loop (the same
      partial sums, in the same order, as run_distance) stops there;
    * once the cap can no longer bind (the coming uncapped speeds go monotonically from v + accel
      towards accel / (1 - decay), both below vmax), the m remaining dashes add exactly the closed
      form ``accel/(1-decay) * (m - decay*c) + v*c`` (c = coast[m]); a total more than 1e-6 off the gap
      (orders of magnitude above the rounding of either sum) decides, a near tie is stepped through."""
    if not (gap > 0.0 and accel >= 0.0 and 0.0 <= decay < 1.0 and vmax > 0.0):
        return run_distance(dashes, accel, v0, decay, vmax) >= gap
    s, v, m = 0.0, v0, dashes
    top = vmax - 1e-9
    vstar = accel / (1.0 - decay)
    closed = vstar <= top and dashes < len(coast)
    while m > 0:
        if closed and v + accel <= top:
            c = coast[m]
            total = s + (vstar * (m - decay * c) + v * c)
            if total < gap - 1e-6:
                return False
            if total > gap + 1e-6:
                return True
            closed = False   # a near tie: step by step
        v += accel
        if v > vmax:   # min(v + accel, vmax)
            v = vmax
        s += v
        if s >= gap:
            return True
        v *= decay
        m -= 1
    return False


def turn_cycles(angle: float, speed: float, inertia: float, decay: float) -> int:
    """Cycles of turning needed to turn the body by ``angle`` degrees from ``speed`` (no dashing)."""
    left, k = abs(angle), 0
    while left > 8.0 and k < 4:
        left -= 180.0 / (1.0 + inertia * speed)
        speed *= decay
        k += 1
    return k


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


class Plan:
    """How to reach the ball's path: at cycle ``n`` at (x, y), first command ``cmd`` (None: wait)."""

    __slots__ = ("n", "x", "y", "cmd")

    def __init__(self, n: int, x: float, y: float, cmd: list | None):
        self.n, self.x, self.y, self.cmd = n, x, y, cmd


def reach_plan(wm: WorldModel, tx: float, ty: float, n: int, radius: float, power: float,
               keep: tuple[float, float] | None = None) -> list | None | bool:
    """The first command that brings me within ``radius`` of (tx, ty) in ``n`` cycles, None when I am
    there already without moving, False when neither plan (dash now / turn then dash) makes it.
    ``keep``: a point (the ball) that must stay within ``VIEW_KEEP`` degrees of the body after a
    turn, so that the head can still follow it."""
    p = wm.params
    decay, vmax = p.player_decay, p.player_speed_max
    # where my current velocity carries me without a command
    coast = (1.0 - decay ** n) / (1.0 - decay)
    cx, cy = wm.x + wm.vx * coast, wm.y + wm.vy * coast
    need = math.hypot(tx - cx, ty - cy) - radius
    if need <= 0.0:
        return None
    d = math.hypot(tx - wm.x, ty - wm.y)
    ux, uy = (tx - wm.x) / max(d, 1e-6), (ty - wm.y) / max(d, 1e-6)
    v_along = wm.vx * ux + wm.vy * uy
    rel = wm.rel_dir_to(tx, ty)
    accel = power * p.dash_power_rate
    # plan A: dash now in the target's direction relative to the body
    gap = math.hypot(tx - wm.x, ty - wm.y) - radius
    if run_distance(n, round(accel * dash_dir_rate(rel, p.side_dash_rate, p.back_dash_rate), 4), round(v_along, 2), decay, vmax) >= gap:
        return ["dash", round(power, 1), round(rel, 1)]
    # plan B: turn to face it, then dash straight
    speed = math.hypot(wm.vx, wm.vy)
    k = turn_cycles(rel, speed, p.inertia_moment, decay)
    if keep is not None and abs(norm_deg(wm.dir_to(*keep) - wm.dir_to(tx, ty))) > VIEW_KEEP:
        return False
    if k and run_distance(n - k, round(accel, 4), round(v_along * decay ** k, 2), decay, vmax) >= gap:
        return ["turn", round(skills.turn_moment(wm, rel), 1)]
    return False


_COAST: dict[float, list[float]] = {}


def coast_table(decay: float, size: int = 64) -> list[float]:
    """``(1 - decay**n) / (1 - decay)`` for n < ``size``: the metres (per unit of speed) a player's
    own velocity carries it in n cycles without a command (``reach_plan``'s coast, the same values)."""
    t = _COAST.get(decay)
    if t is None or len(t) < size:
        t = _COAST[decay] = [(1.0 - decay ** n) / (1.0 - decay) for n in range(size)]
    return t


class Dashing:
    """What :func:`reach_plan` reads of the server parameters and the dash power (they change only
    with a new init reply), worked out once; :func:`dashing` keeps it while they stay the same."""

    __slots__ = ("key", "decay", "vmax", "accel", "accel_r", "side", "back", "inertia", "power_r", "coast",
                 "ub_a")

    def __init__(self, key: tuple):
        decay, vmax, dash_power_rate, side, back, inertia, power = key
        self.key = key
        self.decay, self.vmax, self.side, self.back, self.inertia = decay, vmax, side, back, inertia
        self.accel = power * dash_power_rate
        self.accel_r = round(self.accel, 4)
        self.power_r = round(power, 1)
        self.coast = coast_table(decay)
        # for beyond(): the uncapped run's acceleration factor with the largest dash acceleration
        # (the dash rate is at most 1, side or back); None when the bound does not hold
        if self.accel >= 0.0 and 0.0 <= decay < 1.0 and vmax > 0.0:
            top_rate = max(1.0, side, back) * (1.0 + 1e-9) + 1e-9
            self.ub_a = round(self.accel * top_rate, 4) / (1.0 - decay)
        else:
            self.ub_a = None


def dashing(wm: WorldModel, power: float, last: Dashing | None = None) -> Dashing:
    """``last`` if it was made from the same parameters and power, else a new :class:`Dashing`."""
    p = wm.params
    key = (p.player_decay, p.player_speed_max, p.dash_power_rate, p.side_dash_rate,
           p.back_dash_rate, p.inertia_moment, power)
    return last if last is not None and last.key == key else Dashing(key)


def start_bound(speed: float) -> float:
    """At least every ``round(v_along, 2)`` and ``round(v_along * decay**k, 2)`` a plan can start
    from (|v_along| <= speed, round is monotone), and >= 0."""
    return round(speed * (1.0 + 1e-9) + 1e-12, 2)


def beyond(dz: Dashing, n: int, gap: float, speed: float, v_top: float) -> bool:
    """No plan of ``n`` cycles covers ``gap`` (``plan`` would say False).  Both of its runs are at
    most the uncapped ``ub_a * (n - decay*c) + v_top * c`` (c = coast[n]; run_distance is monotone in
    the acceleration and the start speed, the cap only lowers speeds, and more dashes from a speed
    >= 0 only add) and at most n * vmax; coasting within the radius needs gap <= speed * c.  The 1e-6
    margin is far above the rounding of these sums."""
    coast = dz.coast
    if dz.ub_a is None or n >= len(coast):
        return False
    c = coast[n]
    bound = dz.ub_a * (n - dz.decay * c) + v_top * c
    top = n * dz.vmax
    if top < bound:
        bound = top
    drift = speed * c
    if drift > bound:
        bound = drift
    return gap > bound + 1e-6


def turn_cmd(dz: Dashing, rel: float, speed: float) -> list:
    """["turn", round(skills.turn_moment(wm, rel), 1)], ``speed`` being mine."""
    t = rel * (1.0 + dz.inertia * speed)
    t = 180.0 if 180.0 < t else t      # min(180.0, t)
    t = -180.0 if -180.0 > t else t    # max(-180.0, t)
    return ["turn", round(t, 1)]


def plan(dz: Dashing, wm: WorldModel, speed: float, tx: float, ty: float, n: int, radius: float,
         dx: float, dy: float, d: float, gap: float) -> list | None | bool:
    """reach_plan(wm, tx, ty, n, radius, power, keep=ball), the same arithmetic, given ``speed`` =
    hypot(wm.vx, wm.vy), (dx, dy) = target - me, d = hypot(dx, dy) and gap = d - radius."""
    coast, decay = dz.coast, dz.decay
    c = coast[n] if n < len(coast) else (1.0 - decay ** n) / (1.0 - decay)
    vx, vy = wm.vx, wm.vy
    if math.hypot(tx - (wm.x + vx * c), ty - (wm.y + vy * c)) - radius <= 0.0:
        return None
    m = 1e-6 if 1e-6 > d else d   # max(d, 1e-6)
    v_along = vx * (dx / m) + vy * (dy / m)
    direction = math.degrees(math.atan2(dy, dx))
    rel = direction - wm.body
    if not -180.0 < rel <= 180.0:
        rel = norm_deg(rel)
    a, side = abs(rel), dz.side
    if a <= 90.0:   # dash_dir_rate
        rate = side + (1.0 - side) * (1.0 - a / 90.0)
    else:
        back = dz.back
        rate = back - (back - side) * (1.0 - (a - 90.0) / 90.0)
    vmax = dz.vmax
    if reaches(n, round(dz.accel * rate, 4), round(v_along, 2), decay, vmax, gap, coast):
        return ["dash", dz.power_r, round(rel, 1)]
    ball = wm.ball
    a = wm.dir_to(ball.x, ball.y) - direction
    if not -180.0 < a <= 180.0:
        a = norm_deg(a)
    if abs(a) > VIEW_KEEP:
        return False
    k = turn_cycles(rel, speed, dz.inertia, decay)
    if k and reaches(n - k, dz.accel_r, round(v_along * decay ** k, 2), decay, vmax, gap, coast):
        return turn_cmd(dz, rel, speed)
    return False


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
        self.moving_for = 0
        self.ban_until = -1
        self._dashing: Dashing | None = None

    # ---------------------------------------------------------------- geometry
    @property
    def goal_x(self) -> float:
        """x of the goal line it keeps (the pitch of its init reply)."""
        return self.sign * self.wm.pitch.half_length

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

    def path(self) -> list[tuple[float, float]]:
        """The ball's predicted positions after 1..lookahead cycles, up to the goal line (the
        world model's ``ball_path``, the same arithmetic, stopped at the line)."""
        ball = self.wm.ball
        x, y, vx, vy = ball.x, ball.y, ball.vx, ball.vy
        d = self.wm.params.ball_decay
        sign, line = self.sign, abs(self.goal_x) - 0.1
        out = []
        append = out.append
        for _ in range(self.p.lookahead):
            x += vx
            y += vy
            vx *= d
            vy *= d
            if sign * x >= line:
                break
            append((x, y))
        return out

    def track(self, want_shot: bool = True) -> tuple[list[tuple[float, float]], bool]:
        """(:meth:`path`, :meth:`is_shot` if ``want_shot`` else False) in one pass along the ball's
        predicted path: the states the path computes are the ones is_shot would step through (the
        same arithmetic), is_shot's checks of them are made on the way and it carries on from where
        the path stops only if still undecided."""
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
        wm, p = self.wm, self.p
        prm = wm.params
        radius = prm.catchable_area_l * p.reach * PLAN_REACH
        speed = math.hypot(wm.vx, wm.vy)
        # no plan covers more than the top speed a cycle (run_distance caps it; coasting decays), so
        # points farther than that are skipped without planning (same result, 3-4x fewer plans)
        vmax = prm.player_speed_max
        step = (speed if speed > vmax else vmax) + 0.01   # max(vmax, speed) + 0.01
        # ... and from a point that far, the next ones are too as long as the excess lasts: the ball
        # comes at most its present speed nearer a cycle (its speed only decays) while n * step grows by
        # step, so they are jumped over (the 1e-6 margin is far above any rounding)
        ball = wm.ball
        inc = step + math.hypot(ball.vx, ball.vy) * (1.0 + 1e-9) + 1e-9
        if not prm.ball_decay <= 1.0:
            inc = math.inf   # a ball that speeds up: no jumps
        wx, wy, sign, hypot = wm.x, wm.y, self.sign, math.hypot
        area = wm.pitch.penalty_area
        front, line, half_width = area.x_min, area.x_max, area.half_width
        dz = v_top = None
        i, size = 0, len(path)
        while i < size:
            bx, by = path[i]
            i += 1
            n = i
            dx, dy = bx - wx, by - wy
            d = hypot(dx, dy)
            gap = d - radius
            reach = n * step
            if gap > reach:
                excess = gap - reach - 1e-6
                if excess > 0.0:
                    i += int(excess / inc)
                continue
            sx = sign * bx
            if not (sx >= front and sx <= line and abs(by) <= half_width):   # area.contains(bx, by, sign)
                continue
            if dz is None:
                dz, v_top = self.dashing(), start_bound(speed)
            if beyond(dz, n, gap, speed, v_top):
                continue
            cmd = plan(dz, wm, speed, bx, by, n, radius, dx, dy, d, gap)
            if cmd is not False:
                return Plan(n, bx, by, cmd)
        return None

    # ---------------------------------------------------------------- moving
    def go_to(self, tx: float, ty: float, tolerance: float) -> list | None:
        """The quicker of a dash in the target's direction and turn-then-dash (None once there)."""
        wm = self.wm
        dx, dy = tx - wm.x, ty - wm.y
        d = math.hypot(dx, dy)
        if d <= tolerance:
            return None
        dz = self.dashing()
        speed = math.hypot(wm.vx, wm.vy)
        step = max(wm.params.player_speed_max, speed) + 0.01
        first = max(1, math.ceil((d - tolerance) / step))   # no plan gets there sooner (intercept_plan)
        # reach_plan(wm, tx, ty, n, tolerance, power, keep=ball) for n = first.. 39, the same
        # arithmetic: what does not depend on n is worked out once
        gap = d - tolerance
        m = 1e-6 if 1e-6 > d else d   # max(d, 1e-6)
        vx, vy = wm.vx, wm.vy
        v_along = vx * (dx / m) + vy * (dy / m)
        direction = math.degrees(math.atan2(dy, dx))
        rel = norm_deg(direction - wm.body)
        decay, vmax = dz.decay, dz.vmax
        accel_a = round(dz.accel * dash_dir_rate(rel, dz.side, dz.back), 4)
        v0_a = round(v_along, 2)
        ball = wm.ball
        keeps = abs(norm_deg(wm.dir_to(ball.x, ball.y) - direction)) <= VIEW_KEEP
        k = turn_cycles(rel, speed, dz.inertia, decay) if keeps else 0
        v0_b = round(v_along * decay ** k, 2) if k else 0.0
        accel_b = dz.accel_r
        coast = dz.coast
        x, y, hypot = wm.x, wm.y, math.hypot
        for n in range(first, 40):
            c = coast[n] if n < len(coast) else (1.0 - decay ** n) / (1.0 - decay)
            if hypot(tx - (x + vx * c), ty - (y + vy * c)) - tolerance <= 0.0:
                return None   # my velocity alone carries me there
            if reaches(n, accel_a, v0_a, decay, vmax, gap, coast):
                return ["dash", dz.power_r, round(rel, 1)]
            if k and reaches(n - k, accel_b, v0_b, decay, vmax, gap, coast):
                return turn_cmd(dz, rel, speed)
        return ["dash", dz.power_r, round(rel, 1)]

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
            self.ban_until = wm.cycle + CATCH_BAN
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
