"""The goalie's planning written plainly: the references that tests/players/test_goalie.py holds the
fast planners of services/players/goalie_planning.py (and the goalie's ball track) to.

Each function here is the readable statement of what a shortcut-laden production function must
answer: :func:`reach_plan` for ``goalie_planning.plan``, :func:`intercept` and :func:`approach` for
their namesakes, :func:`path` for the path of ``Goalie.track`` (``goalie_planning.run_distance``,
the plain run, is the reference of ``reaches`` and stays in the module it falls back to).  No game
code imports this module.
"""

from __future__ import annotations

import math

from common.geometry import Area, norm_deg
from services.players import skills
from services.players.goalie import Goalie
from services.players.goalie_planning import VIEW_KEEP, Plan, dash_dir_rate, run_distance, turn_cycles
from services.players.world_model import WorldModel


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
    rate = dash_dir_rate(rel, p.side_dash_rate, p.back_dash_rate)
    if run_distance(n, round(accel * rate, 4), round(v_along, 2), decay, vmax) >= gap:
        return ["dash", round(power, 1), round(rel, 1)]
    # plan B: turn to face it, then dash straight
    speed = math.hypot(wm.vx, wm.vy)
    k = turn_cycles(rel, speed, p.inertia_moment, decay)
    if keep is not None and abs(norm_deg(wm.dir_to(*keep) - wm.dir_to(tx, ty))) > VIEW_KEEP:
        return False
    if k and run_distance(n - k, round(accel, 4), round(v_along * decay ** k, 2), decay, vmax) >= gap:
        return ["turn", round(skills.turn_moment(wm, rel), 1)]
    return False


def intercept(wm: WorldModel, path: list[tuple[float, float]], radius: float, power: float, area: Area,
              sign: float) -> Plan | None:
    """The first point of ``path`` (after n = 1, 2, ... cycles) in ``area`` that :func:`reach_plan`
    reaches in n cycles (the ball kept in sight)."""
    keep = (wm.ball.x, wm.ball.y)
    for n, (bx, by) in enumerate(path, start=1):
        if not area.contains(bx, by, sign):
            continue
        cmd = reach_plan(wm, bx, by, n, radius, power, keep=keep)
        if cmd is not False:
            return Plan(n, bx, by, cmd)
    return None


def approach(wm: WorldModel, tx: float, ty: float, tolerance: float, power: float,
             horizon: int = 39) -> list | None:
    """None within ``tolerance``; else the first command :func:`reach_plan` gives for the smallest
    n = 1 .. ``horizon`` it has one for; else a dash towards the point."""
    if math.hypot(tx - wm.x, ty - wm.y) <= tolerance:
        return None
    keep = (wm.ball.x, wm.ball.y)
    for n in range(1, horizon + 1):
        cmd = reach_plan(wm, tx, ty, n, tolerance, power, keep=keep)
        if cmd is not False:
            return cmd
    return ["dash", round(power, 1), round(wm.rel_dir_to(tx, ty), 1)]


def path(goalie: Goalie) -> list[tuple[float, float]]:
    """The ball's predicted positions after 1..lookahead cycles, stopped 0.1 m before the goal
    line (the world model's ``ball_path``, the same arithmetic)."""
    wm = goalie.wm
    ball = wm.ball
    x, y, vx, vy = ball.x, ball.y, ball.vx, ball.vy
    d = wm.params.ball_decay
    line = abs(goalie.goal_x) - 0.1
    out = []
    for _ in range(goalie.p.lookahead):
        x, y, vx, vy = x + vx, y + vy, vx * d, vy * d
        if goalie.sign * x >= line:
            break
        out.append((x, y))
    return out
