"""Bodies and the per-cycle physics, after rcssserver 19 (no rules here: see referee.py).

State is plain Python floats in small slotted dataclasses: with 1-23 objects a cycle this is faster
than numpy (see docs/sim_server.md, "physics in floats").  Angles are degrees, measured from +x
towards +y, normalised to (-180, 180]; global coordinates, metres, metres per cycle.

What a cycle does, in rcssserver's order (``Stadium::step``):

* commands act when they are parsed: :func:`kick` pushes an acceleration onto the ball, :func:`turn`
  and :func:`turn_neck` rotate at once, :func:`dash` is stored, :func:`catch` tests the catch area;
* :func:`step`: the stored dashes become accelerations (stamina is spent), every object moves
  (accel cap, velocity, speed cap, noise, goal posts, position, decay), then collisions are resolved;
* the referee analyses (referee.py), then :func:`update_stamina` recovers stamina.

Every random number comes from the world's ``rng`` (a seeded ``random.Random``).
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field

from common import geometry
from common.geometry import norm_deg
from sim_server.params import ServerParams

_DEG = math.pi / 180.0
_RAD = 180.0 / math.pi
_EPS = 1e-6


norm_angle = norm_deg  # degrees to (-180, 180]


def clamp(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v


@dataclass(slots=True)
class Ball:
    x: float = 0.0
    y: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    ax: float = 0.0
    ay: float = 0.0
    holder: str | None = None  # id of the goalie holding the ball
    hold_dx: float = 0.0  # where the ball sits relative to its holder
    hold_dy: float = 0.0


@dataclass(slots=True)
class Player:
    id: str
    side: str
    unum: int
    role: str = ""
    goalie: bool = False
    x: float = 0.0
    y: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    ax: float = 0.0
    ay: float = 0.0
    body: float = 0.0
    neck: float = 0.0
    stamina: float = 8000.0
    effort: float = 1.0
    recovery: float = 1.0
    capacity: float = 130600.0
    dash_power: float = 0.0  # the stored dash, applied in step()
    dash_dir: float = 0.0
    dashing: bool = False
    catch_ban: int = 0
    goalie_moves: int = 0  # moves made while holding the ball in its free kick
    view: str = "normal"
    view_since: int = 0  # cycle the view width was set (the see schedule counts from it)


@dataclass(slots=True)
class World:
    """Everything the physics changes, plus what happened in the current step."""

    params: ServerParams
    rng: random.Random
    ball: Ball = field(default_factory=Ball)
    players: dict[str, Player] = field(default_factory=dict)
    #: ids that touched the ball in this step, in order (kick, catch, collision)
    touches: list[str] = field(default_factory=list)
    #: ids that kicked in this step
    kickers: list[str] = field(default_factory=list)
    #: ids whose stored dash was applied in this step
    dashers: list[str] = field(default_factory=list)
    #: (type, by) pairs of what happened in this step (kick, catch, collision)
    events: list[tuple[str, str | None]] = field(default_factory=list)

    def begin_step(self) -> None:
        self.touches.clear()
        self.kickers.clear()
        self.dashers.clear()
        self.events.clear()

    def add_player(self, pid: str, side: str, unum: int, role: str = "", goalie: bool = False,
                   x: float = 0.0, y: float = 0.0, cycle: int = 0) -> Player:
        p = self.params
        pl = Player(pid, side, unum, role, goalie, x=x, y=y, body=0.0 if side == "l" else 180.0,
                    stamina=p.stamina_max, effort=p.effort_init, recovery=p.recover_init,
                    capacity=p.stamina_capacity, view_since=cycle)
        self.players[pid] = pl
        return pl

    def recover(self, pl: Player) -> None:
        """rcssserver's trainer ``recover``: stamina, recovery, effort and capacity back to their start."""
        p = self.params
        pl.stamina = p.stamina_max
        pl.recovery = p.recover_init
        pl.effort = p.effort_init
        pl.capacity = p.stamina_capacity


def _prand_factor(p: ServerParams, pl: Player) -> float:
    """prand_factor_l/r, which rcssserver applies only with team_actuator_noise."""
    if not p.team_actuator_noise:
        return 1.0
    return p.prand_factor_l if pl.side == "l" else p.prand_factor_r


def _noise(rng: random.Random, amount: float) -> tuple[float, float]:
    """rcssserver's polar noise: length U(0, amount), direction U(-pi, pi)."""
    rand = rng.random  # (random.uniform is a Python-level call; this is the same draw, cheaper)
    r = amount * rand()
    t = (2.0 * rand() - 1.0) * math.pi
    return r * math.cos(t), r * math.sin(t)


# --------------------------------------------------------------------------------------
# Commands that act when parsed
# --------------------------------------------------------------------------------------
def kickable(w: World, pl: Player) -> bool:
    b = w.ball
    return math.hypot(b.x - pl.x, b.y - pl.y) <= w.params.kickable_area


def kick(w: World, pl: Player, power: float, direction: float) -> str | None:
    """Push the kick's acceleration onto the ball; return why it was refused, or None."""
    p, b = w.params, w.ball
    if b.holder is not None and b.holder != pl.id:
        return "the ball is held by the goalie"
    dx, dy = b.x - pl.x, b.y - pl.y
    dist = math.hypot(dx, dy)
    if dist > p.kickable_area:
        return f"ball not kickable (distance {dist:.2f} > kickable area {p.kickable_area:.3f})"
    power = clamp(power, p.minpower, p.maxpower)
    direction = clamp(direction, p.minmoment, p.maxmoment)
    dir_diff = abs(norm_angle(math.atan2(dy, dx) * _RAD - pl.body)) * _DEG if dist > _EPS else 0.0
    dist_ball = max(0.0, dist - p.player_size - p.ball_size)
    eff = power * p.kick_power_rate * (1.0 - 0.25 * dir_diff / math.pi - 0.25 * dist_ball / p.kickable_margin)
    ang = (pl.body + direction) * _DEG
    ax, ay = eff * math.cos(ang), eff * math.sin(ang)
    if p.kick_rand > 0.0 and power != 0.0:
        pos_rate = 0.5 + 0.25 * (dir_diff / math.pi + dist_ball / p.kickable_margin)
        speed_rate = 0.5 + 0.5 * math.hypot(b.vx, b.vy) / (p.ball_speed_max * p.ball_decay)
        factor = 1.0
        if p.team_actuator_noise:  # rcssserver's per-team factors, used only with this switch
            factor = p.kick_rand_factor_l if pl.side == "l" else p.kick_rand_factor_r
        nx, ny = _noise(w.rng, p.kick_rand * factor * abs(power) / p.maxpower * (pos_rate + speed_rate))
        ax += nx
        ay += ny
    if b.holder is not None:  # the goalie releases the ball it holds
        b.holder = None
    b.ax += ax
    b.ay += ay
    w.touches.append(pl.id)
    w.kickers.append(pl.id)
    w.events.append(("kick", pl.id))
    return None


def turn(w: World, pl: Player, moment: float) -> None:
    """``Δθ = (1 + U(-player_rand, player_rand)) · moment / (1 + inertia_moment·|v|)``."""
    p = w.params
    moment = clamp(moment, p.minmoment, p.maxmoment)
    if p.player_rand > 0.0:
        rand = p.player_rand * _prand_factor(p, pl)
        moment *= 1.0 + w.rng.uniform(-rand, rand)
    pl.body = norm_angle(pl.body + moment / (1.0 + p.inertia_moment * math.hypot(pl.vx, pl.vy)))


def turn_neck(w: World, pl: Player, moment: float) -> None:
    p = w.params
    lo, hi = p.minneckmoment, p.maxneckmoment   # clamp() written out (most players turn the neck every cycle)
    moment = lo if moment < lo else hi if moment > hi else moment
    neck, lo, hi = pl.neck + moment, p.minneckang, p.maxneckang
    pl.neck = lo if neck < lo else hi if neck > hi else neck


def dash(w: World, pl: Player, power: float, direction: float = 0.0) -> None:
    """Store the dash; :func:`step` turns it into an acceleration (and spends stamina)."""
    p = w.params
    lo, hi = p.min_dash_angle, p.max_dash_angle  # clamp() written out (one dash per player and cycle)
    direction = lo if direction < lo else hi if direction > hi else direction
    step = p.dash_angle_step
    if step > 0.0:
        direction = round(direction / step) * step
    lo, hi = p.min_dash_power, p.max_dash_power
    pl.dash_power = lo if power < lo else hi if power > hi else power
    pl.dash_dir = direction
    pl.dashing = True


def dash_dir_rate(p: ServerParams, direction: float) -> float:
    """0 deg -> 1.0, 90 -> side_dash_rate, 180 -> back_dash_rate, linear in between (at most 1)."""
    return clamp(geometry.dash_dir_rate(direction, p.side_dash_rate, p.back_dash_rate), 0.0, 1.0)


def _apply_dash(p: ServerParams, pl: Player) -> None:
    power = pl.dash_power
    need = power if power >= 0.0 else -2.0 * power
    available = pl.stamina + p.extra_stamina
    if need > available:
        power = available if power >= 0.0 else -available / 2.0
        need = available
    pl.stamina = max(0.0, pl.stamina - need)
    rate = 1.0 if pl.dash_dir == 0.0 else dash_dir_rate(p, pl.dash_dir)
    accel = pl.effort * power * rate * p.dash_power_rate
    if pl.y < 0.0:
        accel /= p.slowness_on_top_for_left_team if pl.side == "l" else p.slowness_on_top_for_right_team
    ang = (pl.body + pl.dash_dir) * _DEG
    pl.ax += accel * math.cos(ang)
    pl.ay += accel * math.sin(ang)
    pl.dashing = False


def in_catch_area(p: ServerParams, pl: Player, ball: Ball, direction: float) -> bool:
    """The ball inside the rectangle catchable_area_l (along body+dir) by catchable_area_w."""
    ang = -(pl.body + direction) * _DEG
    dx, dy = ball.x - pl.x, ball.y - pl.y
    u = dx * math.cos(ang) - dy * math.sin(ang)
    v = dx * math.sin(ang) + dy * math.cos(ang)
    return 0.0 <= u <= p.catchable_area_l * p.catchable_area_l_stretch and abs(v) <= p.catchable_area_w / 2.0


def catch(w: World, pl: Player, direction: float) -> str:
    """Try a goalie catch; returns "caught", "failed" (punched) or "missed" (out of the area), or a
    refusal starting with "refused:" (not a goalie, catch ban).  Mode checks are the referee's."""
    p, b = w.params, w.ball
    if not pl.goalie:
        return "refused: only a goalie can catch"
    if pl.catch_ban > 0:
        return f"refused: catch ban for {pl.catch_ban} more cycles"
    if b.holder is not None:
        return "refused: the ball is already held"
    pl.catch_ban = p.catch_ban_cycle
    direction = clamp(direction, p.min_catch_angle, p.max_catch_angle)
    if not in_catch_area(p, pl, b, direction):
        return "missed"
    if w.rng.random() >= p.catch_probability:
        b.vx, b.vy = -b.vx, -b.vy
        w.touches.append(pl.id)
        return "failed"
    b.holder = pl.id
    b.hold_dx, b.hold_dy = b.x - pl.x, b.y - pl.y
    b.vx = b.vy = b.ax = b.ay = 0.0
    pl.goalie_moves = 0
    w.touches.append(pl.id)
    w.events.append(("catch", pl.id))
    return "caught"


def place_player(w: World, pl: Player, x: float, y: float, body: float | None = None,
                 vx: float = 0.0, vy: float = 0.0) -> None:
    pl.x, pl.y, pl.vx, pl.vy, pl.ax, pl.ay = x, y, vx, vy, 0.0, 0.0
    if body is not None:
        pl.body = norm_angle(body)
    b = w.ball
    if b.holder == pl.id:
        b.x, b.y = x + b.hold_dx, y + b.hold_dy


def place_ball(w: World, x: float, y: float, vx: float = 0.0, vy: float = 0.0) -> None:
    b = w.ball
    b.x, b.y, b.vx, b.vy, b.ax, b.ay, b.holder = x, y, vx, vy, 0.0, 0.0, None


# --------------------------------------------------------------------------------------
# The step
# --------------------------------------------------------------------------------------
def step(w: World) -> None:
    """Dash effects, movement of every object, collisions (rcssserver's steps 1-3).

    The dash (:func:`_apply_dash`) and the movement noise (:func:`_noise`) are written out inline:
    this runs every cycle on the lockstep's critical path, and a Python call costs more than the
    arithmetic.  The operations (and the order of the random draws) are exactly those of the
    functions."""
    p, b = w.params, w.ball
    rand = w.rng.random
    accel_max, speed_max, prand, decay = p.player_accel_max, p.player_speed_max, p.player_rand, p.player_decay
    if prand > 0.0:
        noise_l, noise_r = prand * _prand_factor_side(p, "l"), prand * _prand_factor_side(p, "r")
    extra, dash_rate = p.extra_stamina, p.dash_power_rate
    slow_l, slow_r = p.slowness_on_top_for_left_team, p.slowness_on_top_for_right_team
    dashers = w.dashers
    hypot, cos, sin, pi = math.hypot, math.cos, math.sin, math.pi
    for pl in w.players.values():
        if pl.dashing:  # _apply_dash
            power = pl.dash_power
            need = power if power >= 0.0 else -2.0 * power
            available = pl.stamina + extra
            if need > available:
                power = available if power >= 0.0 else -available / 2.0
                need = available
            stamina = pl.stamina - need
            pl.stamina = stamina if stamina > 0.0 else 0.0  # max(0.0, ...)
            dash_dir = pl.dash_dir
            rate = 1.0 if dash_dir == 0.0 else dash_dir_rate(p, dash_dir)
            accel = pl.effort * power * rate * dash_rate
            if pl.y < 0.0:
                accel /= slow_l if pl.side == "l" else slow_r
            ang = (pl.body + dash_dir) * _DEG
            pl.ax += accel * cos(ang)
            pl.ay += accel * sin(ang)
            pl.dashing = False
            dashers.append(pl.id)
        if pl.catch_ban > 0:
            pl.catch_ban -= 1
        ax, ay = pl.ax, pl.ay
        if ax or ay:
            a = hypot(ax, ay)
            if a > accel_max:
                ax, ay = ax * accel_max / a, ay * accel_max / a
            pl.vx += ax
            pl.vy += ay
            pl.ax = pl.ay = 0.0
        vx, vy = pl.vx, pl.vy
        if vx or vy:
            v = hypot(vx, vy)
            if v > speed_max:
                vx, vy, v = vx * speed_max / v, vy * speed_max / v, speed_max
            if prand > 0.0:  # _noise(rng, prand * _prand_factor(p, pl) * v)
                r = (noise_l if pl.side == "l" else noise_r) * v * rand()
                t = (2.0 * rand() - 1.0) * pi
                vx += r * cos(t)
                vy += r * sin(t)
            pl.x += vx
            pl.y += vy
            pl.vx, pl.vy = vx * decay, vy * decay
    if b.holder is not None:
        holder = w.players.get(b.holder)
        if holder is None:
            b.holder = None
        else:
            b.x, b.y, b.vx, b.vy = holder.x + b.hold_dx, holder.y + b.hold_dy, 0.0, 0.0
    if b.holder is None:
        _move_ball(w)
    _collisions(w)


def _prand_factor_side(p: ServerParams, side: str) -> float:
    """:func:`_prand_factor` for a side."""
    if not p.team_actuator_noise:
        return 1.0
    return p.prand_factor_l if side == "l" else p.prand_factor_r


def _move_ball(w: World) -> None:
    p, b = w.params, w.ball
    ax, ay = b.ax, b.ay
    if ax or ay:
        a = math.hypot(ax, ay)
        if a > p.ball_accel_max:
            ax, ay = ax * p.ball_accel_max / a, ay * p.ball_accel_max / a
        b.vx += ax
        b.vy += ay
        b.ax = b.ay = 0.0
    vx, vy = b.vx, b.vy
    if not (vx or vy):
        return
    v = math.hypot(vx, vy)
    if v > p.ball_speed_max:
        vx, vy, v = vx * p.ball_speed_max / v, vy * p.ball_speed_max / v, p.ball_speed_max
    if p.ball_rand > 0.0:
        nx, ny = _noise(w.rng, p.ball_rand * v)
        vx += nx
        vy += ny
    nx_, ny_ = b.x + vx, b.y + vy
    if abs(nx_) > p.pitch_length / 2.0 - 1.0:
        nx_, ny_, vx, vy = _goal_posts(p, b.x, b.y, nx_, ny_, vx, vy)
    b.x, b.y = nx_, ny_
    b.vx, b.vy = vx * p.ball_decay, vy * p.ball_decay


def _goal_posts(p: ServerParams, x0: float, y0: float, x1: float, y1: float,
                vx: float, vy: float) -> tuple[float, float, float, float]:
    """Reflect the ball off a goal post it would end inside (a simplification of rcssserver's
    swept test: only the end point of the move is checked)."""
    reach = p.goal_post_radius + p.ball_size
    px = p.pitch_length / 2.0 if x1 > 0 else -p.pitch_length / 2.0
    for py in (p.goal_width / 2.0, -p.goal_width / 2.0):
        dx, dy = x1 - px, y1 - py
        d = math.hypot(dx, dy)
        if d < reach:
            if d < _EPS:  # dead centre: push back the way it came
                dx, dy, d = x0 - px, y0 - py, math.hypot(x0 - px, y0 - py) or 1.0
            nx, ny = dx / d, dy / d
            dot = vx * nx + vy * ny
            if dot < 0.0:
                vx, vy = vx - 2.0 * dot * nx, vy - 2.0 * dot * ny
            return px + nx * (reach + _EPS), py + ny * (reach + _EPS), vx, vy
    return x1, y1, vx, vy


def _collisions(w: World) -> None:
    """Separate overlapping ball/player and player/player pairs; velocities *= -0.1."""
    p, b = w.params, w.ball
    players = list(w.players.values())
    size = p.player_size
    reach_b = size + p.ball_size
    reach = 2.0 * size
    free_ball = b.holder is None
    for i, pl in enumerate(players):
        if free_ball:
            dx, dy = b.x - pl.x, b.y - pl.y
            if -reach_b < dx < reach_b and -reach_b < dy < reach_b:
                d = math.hypot(dx, dy)
                if d < reach_b:
                    if d < _EPS:
                        dx, dy, d = math.cos(pl.body * _DEG), math.sin(pl.body * _DEG), 1.0
                    b.x = pl.x + dx / d * (reach_b + _EPS)
                    b.y = pl.y + dy / d * (reach_b + _EPS)
                    b.vx, b.vy = -0.1 * b.vx, -0.1 * b.vy
                    pl.vx, pl.vy = -0.1 * pl.vx, -0.1 * pl.vy
                    w.touches.append(pl.id)
                    w.events.append(("collision", pl.id))
        for other in players[i + 1:]:
            dx, dy = other.x - pl.x, other.y - pl.y
            if -reach < dx < reach and -reach < dy < reach:
                d = math.hypot(dx, dy)
                if d < reach:
                    if d < _EPS:
                        dx, dy, d = 1.0, 0.0, 1.0
                    push = (reach + _EPS - d) / 2.0
                    ux, uy = dx / d, dy / d
                    pl.x -= ux * push
                    pl.y -= uy * push
                    other.x += ux * push
                    other.y += uy * push
                    pl.vx, pl.vy = -0.1 * pl.vx, -0.1 * pl.vy
                    other.vx, other.vy = -0.1 * other.vx, -0.1 * other.vy
                    w.events.append(("collision", pl.id))
                    w.events.append(("collision", other.id))


def update_stamina(w: World) -> None:
    """rcssserver's ``Player::updateStamina`` for every player (after the referee)."""
    p = w.params
    smax = p.stamina_max
    rec_thr, eff_dec_thr, eff_inc_thr = p.recover_dec_thr * smax, p.effort_dec_thr * smax, p.effort_inc_thr * smax
    rec_min, rec_dec, inc_max = p.recover_min, p.recover_dec, p.stamina_inc_max
    eff_min, eff_max, eff_dec, eff_inc = p.effort_min, p.effort_max, p.effort_dec, p.effort_inc
    # min(a, b) and max(a, b) written out as ``b if b < a else a`` and ``b if b > a else a`` (what
    # the builtins return, without their calls: this runs for every player every cycle)
    for pl in w.players.values():
        stamina = pl.stamina
        if stamina <= rec_thr and pl.recovery > rec_min:
            v = pl.recovery - rec_dec
            pl.recovery = v if v > rec_min else rec_min
        if stamina <= eff_dec_thr and pl.effort > eff_min:
            v = pl.effort - eff_dec
            pl.effort = v if v > eff_min else eff_min
        if stamina >= eff_inc_thr and pl.effort < eff_max:
            v = pl.effort + eff_inc
            pl.effort = v if v < eff_max else eff_max
        inc, room = pl.recovery * inc_max, smax - stamina
        if room < inc:
            inc = room
        capacity = pl.capacity
        if capacity >= 0.0:
            if capacity < inc:
                inc = capacity
            pl.capacity = capacity - inc
        if inc > 0.0:
            pl.stamina = stamina + inc
