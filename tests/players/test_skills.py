"""Skills against a tiny noise-free model of rcssserver's kick, dash and turn (the formulas of
REFERENCE-rcssserver.md), so a wrong power, direction or decay computation fails."""

import math

import pytest

from services.players import skills
from services.players.world_model import TABLE_DEFAULTS, Tracked, WorldModel

P = TABLE_DEFAULTS


def model(x=0.0, y=0.0, body=0.0, ball=(0.5, 0.0), bv=(0.0, 0.0)):
    wm = WorldModel("l", 1)
    wm.x, wm.y, wm.body = x, y, body
    wm.ball = Tracked(ball[0], ball[1], bv[0], bv[1], seen=0)
    wm.cycle = 0
    return wm


def apply_kick(wm, cmd):
    """rcssserver kick: returns the ball velocity right after the kick (before the move)."""
    name, power, direction = cmd
    assert name == "kick" and 0 <= power <= 100 and -180 <= direction <= 180
    bx, by = wm.ball.x, wm.ball.y
    dist_ball = math.hypot(bx - wm.x, by - wm.y) - P.player_size - P.ball_size
    dir_diff = abs(math.radians(wm.rel_dir_to(bx, by)))
    eff = power * P.kick_power_rate * (1 - 0.25 * dir_diff / math.pi - 0.25 * dist_ball / P.kickable_margin)
    a = math.radians(wm.body + direction)
    ax, ay = eff * math.cos(a), eff * math.sin(a)
    acc = math.hypot(ax, ay)
    if acc > P.ball_accel_max:
        ax, ay = ax * P.ball_accel_max / acc, ay * P.ball_accel_max / acc
    vx, vy = wm.ball.vx + ax, wm.ball.vy + ay
    sp = math.hypot(vx, vy)
    if sp > P.ball_speed_max:
        vx, vy = vx * P.ball_speed_max / sp, vy * P.ball_speed_max / sp
    return vx, vy


def roll_until(x, y, vx, vy, speed):
    while math.hypot(vx, vy) > speed:
        x, y = x + vx, y + vy
        vx, vy = vx * P.ball_decay, vy * P.ball_decay
    return x, y


@pytest.mark.parametrize("target", [(20.0, 0.0), (10.0, 10.0), (-5.0, 12.0), (25.0, -15.0)])
def test_pass_arrives_at_target_with_end_speed(target):
    wm = model(ball=(0.45, 0.05))
    cmd, final = skills.plan_kick(wm, *target, end_speed=0.8)
    vx, vy = apply_kick(wm, cmd)
    if not final:   # collect kick: the ball moved in front of the body; kick again next cycle
        wm.ball = Tracked(wm.ball.x + vx, wm.ball.y + vy, vx * P.ball_decay, vy * P.ball_decay, 1)
        assert wm.kickable()
        cmd, final = skills.plan_kick(wm, *target, end_speed=0.8, two_step=False)
        vx, vy = apply_kick(wm, cmd)
    assert final
    x, y = roll_until(wm.ball.x, wm.ball.y, vx, vy, 0.8)
    assert math.hypot(x - target[0], y - target[1]) < 1.2, (x, y)


def test_kick_with_velocity_cancels_current_ball_velocity():
    wm = model(ball=(0.5, 0.0), bv=(0.0, 0.5))
    vx, vy = apply_kick(wm, skills.kick_with_velocity(wm, 1.5, 0.0))
    assert math.isclose(vx, 1.5, abs_tol=1e-2) and math.isclose(vy, 0.0, abs_tol=1e-2)


def test_shot_is_as_hard_as_the_ball_position_allows():
    wm = model(ball=(0.45, 0.0))
    vx, vy = apply_kick(wm, skills.shoot(wm, 30.0, 0.0))
    assert math.hypot(vx, vy) > 2.4 and abs(vy) < 1e-6
    assert skills.shoot(wm, 30.0, 0.0)[1] == 100


def test_collect_kick_when_the_ball_is_behind():
    wm = model(ball=(-0.9, 0.3))   # behind the body and far: one kick would be weak
    cmd, final = skills.plan_kick(wm, 30.0, 0.0, end_speed=None)
    assert not final and cmd[0] == "kick"


def simulate_run(wm, tx, ty, cycles):
    """Turn/dash model without noise; returns the cycle at which the player got within 1 m (or None)."""
    vx = vy = 0.0
    for n in range(1, cycles + 1):
        cmd = skills.run_to(wm, tx, ty, tolerance=0.5)
        if cmd is None:
            return n - 1
        if cmd[0] == "turn":
            wm.body += cmd[1] / (1 + P.inertia_moment * math.hypot(vx, vy))
        else:
            acc = cmd[1] * P.dash_power_rate
            vx += acc * math.cos(math.radians(wm.body))
            vy += acc * math.sin(math.radians(wm.body))
            sp = math.hypot(vx, vy)
            if sp > P.player_speed_max:
                vx, vy = vx * P.player_speed_max / sp, vy * P.player_speed_max / sp
        wm.x, wm.y = wm.x + vx, wm.y + vy
        vx, vy = vx * P.player_decay, vy * P.player_decay
        wm.vx, wm.vy = vx, vy
        if math.hypot(tx - wm.x, ty - wm.y) <= 0.5:
            return n
    return None


def test_run_to_turns_then_dashes_and_arrives_in_estimated_time():
    wm = model(body=180.0)
    est = skills.reach_cycles(wm, 10.0, 5.0, radius=0.5)
    n = simulate_run(wm, 10.0, 5.0, 40)
    assert n is not None and abs(n - est) <= 2


def test_intercept_point_is_earliest_reachable_on_the_path():
    wm = model(x=10.0, y=5.0, body=-90.0, ball=(0.0, 0.0), bv=(2.0, 0.0))
    n, ix, iy = skills.intercept_point(wm)
    path = wm.ball_path(n)
    assert (ix, iy) == path[-1]
    assert skills.reach_cycles(wm, ix, iy, P.player_size + P.ball_size + P.kickable_margin - 0.15) <= n
    # one cycle earlier is not reachable
    if n > 1:
        px, py = path[-2]
        assert skills.reach_cycles(wm, px, py, P.player_size + P.ball_size + P.kickable_margin - 0.15) > n - 1
    # a short look-ahead returns a point no farther along than the look-ahead
    n2, _, _ = skills.intercept_point(wm, lookahead=3)
    assert n2 <= 3


def test_intercept_point_takes_a_reachability_test_in_place_of_the_estimate():
    wm = model(x=10.0, y=5.0, body=-90.0, ball=(0.0, 0.0), bv=(2.0, 0.0))
    asked = []

    def from_cycle_4(wm_, x, y, radius, n):
        asked.append(n)
        return n >= 4

    n, ix, iy = skills.intercept_point(wm, reachable=from_cycle_4)
    assert n == 4 and asked == [1, 2, 3, 4] and (ix, iy) == wm.ball_path(4)[-1]
    n, ix, iy = skills.intercept_point(wm, horizon=7, reachable=lambda *a: False)   # nowhere: the last point
    assert n == 7 and (ix, iy) == wm.ball_path(7)[-1]
    assert skills.intercept_point(wm, reachable=None) == skills.intercept_point(wm)


def test_look_around_sets_neck_moment_within_limits():
    wm = model()
    wm.neck = 30.0
    moments = [skills.look_around(wm, k)[0] for k in range(3)]
    assert moments == [-120.0, -30.0, 60.0]
    assert skills.look_around(wm, 0)[1] == "normal"
    assert skills.look_at(wm, 0.0, -10.0) == -120.0   # -90 is the neck limit
