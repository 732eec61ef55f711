"""The goalie's reach planning: how soon it can be within a radius of a point, and the first
command of the way there (no bus, no decisions: :mod:`services.players.goalie` decides what to reach).

The model is rcssserver 19's, with the parameters of the goalie's init reply:

* a dash of ``power`` at ``direction`` degrees off the body accelerates by ``power *
  dash_power_rate * dash_dir_rate(direction)`` (1 ahead, ``side_dash_rate`` at 90 degrees,
  ``back_dash_rate`` behind), the speed capped at ``player_speed_max``, the velocity times
  ``player_decay`` after each move;
* a turn turns the body by ``moment / (1 + inertia_moment * speed)``.

:func:`plan` is the one planner.  For a target (:class:`Aim`) and a number of cycles n it answers
None (my velocity alone carries me within the radius), the first command of one of two plans -
dash at once in the target's direction relative to the body, or turn to face it (one or more
cycles) and then dash straight - or False when neither gets there in n cycles, or when the turn
would take the ball out of sight (:data:`VIEW_KEEP`).  :func:`intercept` asks it for the points of
the ball's predicted path, :func:`approach` for one point and n = the first cycles that could do.

The planner is the goalie's hot path: what depends only on the parameters and the power is worked
out once (:class:`Dashing`), and so is what depends only on the target (:class:`Aim`);
:func:`reaches` decides a run without stepping it through where the answer is sure, and
:func:`beyond` skips targets no plan can reach.  Each shortcut gives exactly
the result of the plain arithmetic; tests/players/goalie_reference.py keeps the plain versions and
tests/players/test_goalie.py checks the two agree over random states.
"""

from __future__ import annotations

import math
from functools import lru_cache

from common.geometry import Area, dash_dir_rate, norm_deg
from services.players.world_model import WorldModel

#: a turn may leave the ball at most this far off the body (neck 90 + half the narrow view 30, less
#: a margin): further round the goalie would lose sight of it
VIEW_KEEP = 105.0
#: the largest n :func:`approach` plans for
APPROACH_HORIZON = 39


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


class Plan:
    """How to reach the ball's path: at cycle ``n`` at (x, y), first command ``cmd`` (None: wait)."""

    __slots__ = ("n", "x", "y", "cmd")

    def __init__(self, n: int, x: float, y: float, cmd: list | None):
        self.n, self.x, self.y, self.cmd = n, x, y, cmd


_COAST: dict[float, list[float]] = {}


def coast_table(decay: float, size: int = 64) -> list[float]:
    """``(1 - decay**n) / (1 - decay)`` for n < ``size``: the metres (per unit of speed) a player's
    own velocity carries it in n cycles without a command (what :func:`plan` reads)."""
    t = _COAST.get(decay)
    if t is None or len(t) < size:
        t = _COAST[decay] = [(1.0 - decay ** n) / (1.0 - decay) for n in range(size)]
    return t


class Dashing:
    """What :func:`plan` reads of the server parameters and the dash power (they change only with a
    new init reply), worked out once; :func:`dashing` keeps it while they stay the same."""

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


class Aim:
    """One target as :func:`plan` sees it: what does not depend on the number of cycles, worked
    out once (the turn plan's part only when a dash does not do)."""

    __slots__ = ("tx", "ty", "direction", "rel", "v_along", "accel", "v0", "k", "v0_turn")

    def __init__(self, dz: Dashing, wm: WorldModel, tx: float, ty: float, dx: float, dy: float, d: float):
        """(dx, dy) = (tx, ty) - me, d = hypot(dx, dy)."""
        self.tx, self.ty = tx, ty
        m = 1e-6 if 1e-6 > d else d   # max(d, 1e-6)
        self.v_along = v_along = wm.vx * (dx / m) + wm.vy * (dy / m)
        self.direction = direction = math.degrees(math.atan2(dy, dx))
        rel = direction - wm.body
        if not -180.0 < rel <= 180.0:
            rel = norm_deg(rel)
        self.rel = rel
        # plan A: dash now in the target's direction relative to the body
        self.accel = round(dz.accel * dash_dir_rate(rel, dz.side, dz.back), 4)
        self.v0 = round(v_along, 2)
        self.k: int | None = None   # plan B's turn cycles (0: no plan B), once needed
        self.v0_turn = 0.0


def plan(dz: Dashing, wm: WorldModel, speed: float, aim: Aim, n: int, radius: float,
         gap: float) -> list | None | bool:
    """The first command that brings me within ``radius`` of the target ``aim`` in ``n`` cycles,
    None when my velocity alone carries me there, False when neither plan (dash now / turn then
    dash) makes it or the turn would leave the ball more than :data:`VIEW_KEEP` degrees off the
    body.  ``speed`` = hypot(wm.vx, wm.vy), ``gap`` = the target's distance - radius."""
    coast, decay = dz.coast, dz.decay
    c = coast[n] if n < len(coast) else (1.0 - decay ** n) / (1.0 - decay)
    if math.hypot(aim.tx - (wm.x + wm.vx * c), aim.ty - (wm.y + wm.vy * c)) - radius <= 0.0:
        return None
    vmax = dz.vmax
    if reaches(n, aim.accel, aim.v0, decay, vmax, gap, coast):
        return ["dash", dz.power_r, round(aim.rel, 1)]
    # plan B: turn to face it, then dash straight - if the ball stays in sight
    k = aim.k
    if k is None:
        ball = wm.ball
        a = wm.dir_to(ball.x, ball.y) - aim.direction
        if not -180.0 < a <= 180.0:
            a = norm_deg(a)
        k = aim.k = 0 if abs(a) > VIEW_KEEP else turn_cycles(aim.rel, speed, dz.inertia, decay)
        if k:
            aim.v0_turn = round(aim.v_along * decay ** k, 2)
    if k and reaches(n - k, dz.accel_r, aim.v0_turn, decay, vmax, gap, coast):
        return turn_cmd(dz, aim.rel, speed)
    return False


def intercept(dz: Dashing, wm: WorldModel, path: list[tuple[float, float]], radius: float, area: Area,
              sign: float) -> Plan | None:
    """The earliest point of ``path`` (the ball's predicted positions after 1, 2, ... cycles) that
    lies in ``area`` (of the goal on the side ``sign``) and that :func:`plan` reaches within
    ``radius`` in as many cycles, or None."""
    speed = math.hypot(wm.vx, wm.vy)
    # no plan covers more than the top speed a cycle (run_distance caps it; coasting decays), so
    # points farther than that are skipped without planning (same result, 3-4x fewer plans)
    vmax = dz.vmax
    step = (speed if speed > vmax else vmax) + 0.01   # max(vmax, speed) + 0.01
    # ... and from a point that far, the next ones are too as long as the excess lasts: the ball
    # comes at most its present speed nearer a cycle (its speed only decays) while n * step grows by
    # step, so they are jumped over (the 1e-6 margin is far above any rounding)
    ball = wm.ball
    inc = step + math.hypot(ball.vx, ball.vy) * (1.0 + 1e-9) + 1e-9
    if not wm.params.ball_decay <= 1.0:
        inc = math.inf   # a ball that speeds up: no jumps
    wx, wy, hypot = wm.x, wm.y, math.hypot
    front, line, half_width = area.x_min, area.x_max, area.half_width
    v_top = None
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
        if v_top is None:
            v_top = start_bound(speed)
        if beyond(dz, n, gap, speed, v_top):
            continue
        cmd = plan(dz, wm, speed, Aim(dz, wm, bx, by, dx, dy, d), n, radius, gap)
        if cmd is not False:
            return Plan(n, bx, by, cmd)
    return None


def approach(dz: Dashing, wm: WorldModel, tx: float, ty: float, tolerance: float) -> list | None:
    """The first command of the quickest way within ``tolerance`` of (tx, ty): :func:`plan` for
    n = the first cycle that could do .. :data:`APPROACH_HORIZON`, the first answer that is not
    False; a dash in its direction when none gets there; None once there."""
    dx, dy = tx - wm.x, ty - wm.y
    d = math.hypot(dx, dy)
    if d <= tolerance:
        return None
    speed = math.hypot(wm.vx, wm.vy)
    step = max(dz.vmax, speed) + 0.01
    first = max(1, math.ceil((d - tolerance) / step))   # no plan gets there sooner (as in intercept)
    gap = d - tolerance
    aim = Aim(dz, wm, tx, ty, dx, dy, d)
    for n in range(first, APPROACH_HORIZON + 1):
        cmd = plan(dz, wm, speed, aim, n, tolerance, gap)
        if cmd is not False:
            return cmd
    return ["dash", dz.power_r, round(aim.rel, 1)]
