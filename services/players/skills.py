"""Low-level skills shared by every player: pure functions of a :class:`WorldModel`.

Each body skill returns one body command (a list as PROTOCOL.md: ``["kick", power, dir]``,
``["dash", power, dir]``, ``["turn", moment]``, ``["catch", dir]``) or ``None`` for "nothing";
:func:`look_around` returns the neck moment and view width.  Models used (rcssserver 19):

* kick: ``eff_power = power * kick_power_rate * (1 - 0.25*dir_diff/pi - 0.25*dist_ball/kickable_margin)``,
  the acceleration is added to the ball's current velocity, capped by ``ball_accel_max`` and the
  speed by ``ball_speed_max``; the ball then decays by ``ball_decay`` each cycle, so a ball leaving at
  ``v0`` has travelled ``(v0 - v)/(1 - decay)`` metres when its speed has fallen to ``v``.
* dash: ``accel = effort * power * dash_power_rate``; steady speed about 1 m/cycle at power 100, so a
  player needs about ``d + 0.7`` cycles for ``d`` metres.
* turn: the actual turn is ``moment / (1 + inertia_moment * speed)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from common.geometry import PITCH
from services.players.world_model import WorldModel, norm_deg

#: Trilearn's shot: +- this fraction of the goal width on the goal line
SHOT_WIDTH = 0.4

# ---------------------------------------------------------------------------- kicking


def kick_rate(wm: WorldModel, bx: float | None = None, by: float | None = None) -> float:
    """Effective acceleration per unit of kick power with the ball at (bx, by) (default: believed ball)."""
    p = wm.params
    bx = wm.ball.x if bx is None else bx
    by = wm.ball.y if by is None else by
    dist_ball = max(0.0, math.hypot(bx - wm.x, by - wm.y) - p.player_size - p.ball_size)
    dir_diff = abs(math.radians(wm.rel_dir_to(bx, by)))
    return p.kick_power_rate * max(0.0, 1.0 - 0.25 * dir_diff / math.pi - 0.25 * dist_ball / p.kickable_margin)


def start_speed(dist: float, end_speed: float, decay: float) -> float:
    """Initial ball speed so that the ball has covered ``dist`` when its speed is ``end_speed``."""
    return end_speed + dist * (1.0 - decay)


def kick_with_velocity(wm: WorldModel, vdx: float, vdy: float) -> list:
    """The kick command that gives the ball the global velocity (vdx, vdy), as close as power allows."""
    p = wm.params
    ax, ay = vdx - wm.ball.vx, vdy - wm.ball.vy
    acc = math.hypot(ax, ay)
    acc = min(acc, p.ball_accel_max)
    rate = kick_rate(wm)
    power = p.maxpower if rate <= 1e-9 else min(p.maxpower, acc / rate)
    direction = norm_deg(math.degrees(math.atan2(ay, ax)) - wm.body)
    return ["kick", round(power, 2), round(direction, 2)]


def _collect_kick(wm: WorldModel, vdx: float, vdy: float) -> list | None:
    """A small first kick that moves a slow ball in front of the body, moving along the wanted
    direction, when that makes the real kick next cycle markedly stronger; else None."""
    p = wm.params
    speed = math.hypot(wm.ball.vx, wm.ball.vy)
    if speed > 0.3:
        return None
    need = math.hypot(vdx - wm.ball.vx, vdy - wm.ball.vy)
    now = kick_rate(wm) * p.maxpower
    if now >= 0.87 * min(need, p.ball_accel_max):
        return None
    b = math.radians(wm.body)
    r = p.player_size + p.ball_size + 0.12
    tx, ty = wm.x + r * math.cos(b), wm.y + r * math.sin(b)
    later = kick_rate(wm, tx, ty) * p.maxpower
    decay = p.ball_decay
    rvx, rvy = (tx - wm.ball.x) * decay, (ty - wm.ball.y) * decay   # residual velocity after the move
    if later - math.hypot(vdx - rvx, vdy - rvy) <= now - need + 0.25:
        return None
    return kick_with_velocity(wm, tx - wm.ball.x, ty - wm.ball.y)


def plan_kick(wm: WorldModel, tx: float, ty: float, end_speed: float = 0.6,
              two_step: bool = True) -> tuple[list, bool]:
    """(kick command, final): the kick towards (tx, ty) arriving with about ``end_speed``.

    If the ball lies badly for a strong kick and is nearly still, the first command is a collect
    kick that puts it in front of the body (``final`` False: call again next cycle); ``end_speed``
    None or a target beyond reach means as fast as possible.
    """
    p = wm.params
    d = math.hypot(tx - wm.ball.x, ty - wm.ball.y)
    v0 = p.ball_speed_max if end_speed is None else min(p.ball_speed_max, start_speed(d, end_speed, p.ball_decay))
    a = math.atan2(ty - wm.ball.y, tx - wm.ball.x)
    vdx, vdy = v0 * math.cos(a), v0 * math.sin(a)
    if two_step:
        first = _collect_kick(wm, vdx, vdy)
        if first is not None:
            return first, False
    return kick_with_velocity(wm, vdx, vdy), True


def shoot_target(wm: WorldModel, goal_x: float, targets: list[tuple[float, float]]) -> tuple[float, float]:
    """Of the candidate points in the goal, the one whose direction is farthest from the goalie's."""
    goalies = [t for t in wm.opponents().values() if t.goalie] or list(wm.opponents().values())
    if not goalies:
        return min(targets, key=lambda t: abs(t[1]))
    g = min(goalies, key=lambda t: math.hypot(t.x - goal_x, t.y))
    gdir = wm.dir_to(g.x, g.y)
    return max(targets, key=lambda t: abs(norm_deg(wm.dir_to(*t) - gdir)))


def trilearn_shot_target(goal_x: float, cycle: int,
                         goal_half_width: float = PITCH.goal_half_width) -> tuple[float, float]:
    """UvA Trilearn Base's shot target: the point of the goal line at ``goal_x`` at y = +-``SHOT_WIDTH``
    x goal width, + on even cycles, - on odd ones (kick it with :func:`shoot`)."""
    y = SHOT_WIDTH * 2.0 * goal_half_width
    return goal_x, (y if cycle % 2 == 0 else -y)


def shot_velocity(wm: WorldModel, tx: float, ty: float) -> tuple[float, float]:
    """The ball's global velocity of a shot at full speed (ball_speed_max) towards (tx, ty)."""
    a = math.atan2(ty - wm.ball.y, tx - wm.ball.x)
    v = wm.params.ball_speed_max
    return v * math.cos(a), v * math.sin(a)


def shoot(wm: WorldModel, tx: float, ty: float) -> list:
    """Kick as hard as possible towards (tx, ty)."""
    return kick_with_velocity(wm, *shot_velocity(wm, tx, ty))


# ---------------------------------------------------------------------------- moving


def turn_moment(wm: WorldModel, angle: float) -> float:
    """Turn moment that turns the body by ``angle`` degrees at the current speed (clipped to +-180)."""
    speed = math.hypot(wm.vx, wm.vy)
    return max(-180.0, min(180.0, angle * (1.0 + wm.params.inertia_moment * speed)))


def run_to(wm: WorldModel, tx: float, ty: float, tolerance: float = 0.6, power: float = 100.0,
           angle_tol: float | None = None) -> list | None:
    """Turn towards (tx, ty) if the body points too far off, else dash; None once within ``tolerance``."""
    d = math.hypot(tx - wm.x, ty - wm.y)
    if d <= tolerance:
        return None
    rel = wm.rel_dir_to(tx, ty)
    if angle_tol is None:   # turn only if a straight dash would miss the target by more than the tolerance
        angle_tol = max(8.0, math.degrees(math.atan2(max(tolerance, 0.8), d)))
    if abs(rel) > angle_tol:
        return ["turn", round(turn_moment(wm, rel), 2)]
    return ["dash", round(power, 1), 0.0]


def move_to(wm: WorldModel, tx: float, ty: float, tolerance: float = 0.5, power: float = 100.0,
            back_cone: float = 40.0, side_within: float = 4.0) -> list | None:
    """Like :func:`run_to`, but without turning where a dash direction does: a target behind the
    body is reached by a backward dash (direction 180, 0.7 of the effect), a near target off to
    the side by a side dash (direction = its bearing; 0.4 of the effect at 90 degrees).  A goalie
    standing sideways to the shot can so move either way at once."""
    d = math.hypot(tx - wm.x, ty - wm.y)
    if d <= tolerance:
        return None
    rel = wm.rel_dir_to(tx, ty)
    if d < side_within:
        return ["dash", round(power, 1), round(rel, 1)]   # any direction: slower to the side, but no turn
    if abs(rel) >= 180.0 - back_cone:
        return ["dash", round(power, 1), 180.0]
    return run_to(wm, tx, ty, tolerance=tolerance, power=power, angle_tol=max(15.0, math.degrees(math.atan2(1.0, d))))


def reach_cycles(wm: WorldModel, tx: float, ty: float, radius: float, speed: float = 1.0) -> float:
    """Estimated cycles for me to get within ``radius`` of (tx, ty) by turning then dashing."""
    d = max(0.0, math.hypot(tx - wm.x, ty - wm.y) - radius)
    if d <= 0.0:
        return 0.0
    rel = abs(wm.rel_dir_to(tx, ty))
    turns = 0 if rel < max(8.0, math.degrees(math.atan2(radius, d + radius))) else 1
    return turns + d / max(speed, 1e-3) + 0.7


def intercept_point(wm: WorldModel, horizon: int = 50, speed: float = 1.0, lookahead: int | None = None,
                    radius: float | None = None,
                    reachable: Callable[[WorldModel, float, float, float, int], bool] | None = None
                    ) -> tuple[int, float, float]:
    """Earliest (n, x, y) on the ball's predicted decaying path that I can reach in n cycles.

    ``lookahead`` caps how far ahead along the path I search (a weaker interceptor); ``radius`` is the
    reach that counts as having the ball (default: the kickable distance).  If no point is reachable
    in time, the last point of the searched path is returned.  ``reachable(wm, x, y, radius, n)``, when
    given, decides whether a point is reached in n cycles instead of the estimate (a turn, then the
    distance at ``speed``: :func:`reach_cycles`).
    """
    p = wm.params
    if radius is None:
        radius = wm.pitch.kickable - 0.15
    n_max = horizon if lookahead is None else max(1, min(horizon, lookahead))
    x, y, inv = wm.x, wm.y, 1.0 / max(speed, 1e-3)
    decay = p.ball_decay
    bx, by, vx, vy = wm.ball.x, wm.ball.y, wm.ball.vx, wm.ball.vy
    for n in range(1, n_max + 1):   # the ball's path, one cycle at a time (pos += v; v *= decay)
        bx += vx
        by += vy
        vx *= decay
        vy *= decay
        d = math.hypot(bx - x, by - y) - radius
        if reachable is not None:
            if reachable(wm, bx, by, radius, n):
                return n, bx, by
        # cheap necessary condition first (a turn only adds); the full estimate only when it holds
        elif d <= 0.0 or (d * inv + 0.7 <= n and reach_cycles(wm, bx, by, radius, speed) <= n):
            return n, bx, by
    return n_max, bx, by


def intercept(wm: WorldModel, power: float = 100.0, **kw) -> list | None:
    """Move to the earliest reachable point of the ball's path (see :func:`intercept_point`).

    The point moves a little every cycle with the noisy velocity estimate, so the body is turned
    only when it points more than 15 degrees off (a re-turn costs a cycle and the speed)."""
    _, ix, iy = intercept_point(wm, **kw)
    return chase(wm, ix, iy, power)


def chase(wm: WorldModel, ix: float, iy: float, power: float = 100.0) -> list | None:
    """Run to an interception point, re-turning only when more than 15 degrees off."""
    d = math.hypot(ix - wm.x, iy - wm.y)
    return run_to(wm, ix, iy, tolerance=0.3, power=power, angle_tol=max(15.0, math.degrees(math.atan2(1.0, d + 1e-9))))


# ---------------------------------------------------------------------------- looking

#: neck angles (relative to the body) visited one a cycle by :func:`look_around`; an odd count,
#: so that sightings every other cycle (normal view) still visit every angle
SCAN = (-90.0, 0.0, 90.0)


def neck_to(wm: WorldModel, angle: float) -> float:
    """The turn_neck moment that sets the neck to ``angle`` degrees relative to the body."""
    p = wm.params
    lo, hi = p.minneckang, p.maxneckang
    a = hi if angle > hi else angle   # max(lo, min(hi, angle)) without the builtins' call cost
    return round((lo if a < lo else a) - wm.neck, 2)


def look_around(wm: WorldModel, step: int) -> tuple[float, str]:
    """Scan: the neck moment for scan position ``step`` and the view width (normal: 120 degrees
    every other cycle; "wide" is kept for the setup scan, whose switch to it forces a sighting)."""
    return neck_to(wm, SCAN[step % len(SCAN)]), "normal"


def look_at(wm: WorldModel, tx: float, ty: float) -> float:
    """The neck moment that points the head at (tx, ty) as far as the neck allows."""
    return neck_to(wm, wm.rel_dir_to(tx, ty))


def setup_neck(wm: WorldModel) -> float:
    """The neck moment for a player who keeps its body still between the trainer's setup and
    "go": head on the believed ball, else straight ahead.  (The trainer's second placement turns
    every player to the ball; a body turn sent in that cycle acts after it but was computed from
    the body before it, so it can leave the player facing away from the play.)"""
    if wm.ball.known():
        return look_at(wm, wm.ball.x, wm.ball.y)
    return neck_to(wm, 0.0)
