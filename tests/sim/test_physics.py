"""Physics without the bus: rcssserver's kick, dash, turn, movement, collisions, catch and stamina."""

from __future__ import annotations

import math
import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_server import physics
from sim_server.params import ServerParams
from sim_server.physics import World


def world(seed: int = 1, **overrides) -> World:
    return World(ServerParams(overrides), random.Random(seed))


def quiet_world(**overrides) -> World:
    return world(deterministic=True, **overrides)


def test_kick_formula_without_noise_gives_2_071_at_20_degrees() -> None:
    w = quiet_world()
    pl = w.add_player("l1", "l", 1)
    physics.place_ball(w, 0.5, 0.0)
    assert physics.kick(w, pl, 80, 20) is None
    physics.step(w)
    b = w.ball
    moved = math.hypot(b.x - 0.5, b.y)
    assert moved == pytest.approx(80 * 0.027 * (1 - 0.25 * 0.115 / 0.7), rel=1e-12)
    assert moved == pytest.approx(2.0713, abs=1e-4)
    assert math.degrees(math.atan2(b.y, b.x - 0.5)) == pytest.approx(20.0)
    assert math.hypot(b.vx, b.vy) == pytest.approx(0.94 * moved)
    assert w.events == [("kick", "l1")]


def test_kick_power_falls_with_angle_and_distance() -> None:
    def first_move(bx: float, by: float) -> float:
        w = quiet_world()
        pl = w.add_player("l1", "l", 1)
        physics.place_ball(w, bx, by)
        physics.kick(w, pl, 100, 0)
        x0, y0 = w.ball.x, w.ball.y
        physics.step(w)
        return math.hypot(w.ball.x - x0, w.ball.y - y0)

    front_near, front_far, behind = first_move(0.4, 0.0), first_move(1.0, 0.0), first_move(-0.4, 0.0)
    assert front_near > front_far > 0
    assert behind == pytest.approx(100 * 0.027 * (1 - 0.25 - 0.25 * 0.015 / 0.7), rel=1e-9)


def test_kick_outside_the_kickable_area_is_refused_and_does_nothing() -> None:
    w = quiet_world()
    pl = w.add_player("l1", "l", 1)
    physics.place_ball(w, 1.2, 0.0)  # kickable area is 1.085
    reason = physics.kick(w, pl, 100, 0)
    assert reason and "kickable" in reason
    physics.step(w)
    assert (w.ball.x, w.ball.y, w.ball.vx) == (1.2, 0.0, 0.0)


def test_ball_acceleration_and_speed_are_capped() -> None:
    w = quiet_world(kick_power_rate=0.1)  # 100 * 0.1 = 10 > ball_accel_max 2.7
    pl = w.add_player("l1", "l", 1)
    physics.place_ball(w, 0.385, 0.0)
    physics.kick(w, pl, 100, 0)
    physics.step(w)
    assert w.ball.x - 0.385 == pytest.approx(2.7)


def test_kick_noise_is_bounded_by_the_rcssserver_rates() -> None:
    moves = []
    for seed in range(200):
        w = world(seed, ball_rand=0.0)
        pl = w.add_player("l1", "l", 1)
        physics.place_ball(w, 0.5, 0.0)
        physics.kick(w, pl, 80, 20)
        physics.step(w)
        moves.append(math.hypot(w.ball.x - 0.5, w.ball.y))
    max_rand = 0.1 * 0.8 * (0.5 + 0.25 * (0.115 / 0.7) + 0.5)
    assert all(abs(m - 2.0713) <= max_rand + 1e-9 for m in moves)
    assert max(moves) - min(moves) > max_rand  # the noise is really there
    assert sum(moves) / len(moves) == pytest.approx(2.0713, abs=0.01)


def test_dash_100_moves_0_6_first_and_converges_to_1_0() -> None:
    w = quiet_world()
    pl = w.add_player("l1", "l", 1)
    xs = [pl.x]
    for _ in range(20):
        physics.dash(w, pl, 100, 0)
        physics.step(w)
        physics.update_stamina(w)
        xs.append(pl.x)
    steps = [b - a for a, b in zip(xs, xs[1:], strict=False)]
    assert steps[0] == pytest.approx(0.6)
    assert pl.vx == pytest.approx(0.4, abs=1e-3)  # the reported (post-decay) speed
    assert steps[-1] == pytest.approx(1.0, abs=1e-3)
    assert pl.stamina == pytest.approx(8000 - 20 * 55)


def test_dash_direction_rates() -> None:
    p = ServerParams()
    assert physics.dash_dir_rate(p, 0) == 1.0
    assert physics.dash_dir_rate(p, 90) == pytest.approx(0.4)
    assert physics.dash_dir_rate(p, -90) == pytest.approx(0.4)
    assert physics.dash_dir_rate(p, 180) == pytest.approx(0.7)
    assert physics.dash_dir_rate(p, 45) == pytest.approx(0.7)


def test_dash_power_is_clipped_and_backwards_needs_direction_180() -> None:
    w = quiet_world()
    pl = w.add_player("l1", "l", 1)
    physics.dash(w, pl, -100, 0)  # min_dash_power is 0 since v17
    physics.step(w)
    assert pl.x == 0.0
    physics.dash(w, pl, 300, 180)
    physics.step(w)
    assert pl.x == pytest.approx(-0.6 * 0.7)


def test_turn_is_slowed_by_speed_through_inertia() -> None:
    w = quiet_world()
    pl = w.add_player("l1", "l", 1)
    physics.turn(w, pl, 90)
    assert pl.body == pytest.approx(90)
    pl.vx = 0.4
    physics.turn(w, pl, 90)
    assert pl.body == pytest.approx(90 + 90 / (1 + 5 * 0.4))


def test_turn_noise_stays_within_player_rand() -> None:
    w = world(3)
    pl = w.add_player("l1", "l", 1)
    turns = []
    for _ in range(300):
        pl.body = 0.0
        physics.turn(w, pl, 90)
        turns.append(pl.body)
    assert min(turns) >= 81 and max(turns) <= 99
    assert sum(turns) / len(turns) == pytest.approx(90, abs=1.0)


def test_neck_is_bounded_relative_to_the_body() -> None:
    w = quiet_world()
    pl = w.add_player("l1", "l", 1)
    physics.turn_neck(w, pl, 60)
    physics.turn_neck(w, pl, 60)
    assert pl.neck == 90
    physics.turn_neck(w, pl, -500)
    assert pl.neck == -90


def test_collisions_separate_players_and_reverse_velocity() -> None:
    w = quiet_world()
    a = w.add_player("l1", "l", 1, x=0.0)
    b = w.add_player("r1", "r", 1, x=0.3)
    a.vx = 0.5
    physics.step(w)
    assert math.hypot(b.x - a.x, b.y - a.y) >= 0.6 - 1e-9
    assert a.vx < 0 < 0.5
    assert ("collision", "l1") in w.events


def test_ball_inside_a_player_is_pushed_out_and_counts_as_a_touch() -> None:
    w = quiet_world()
    w.add_player("l1", "l", 1)
    physics.place_ball(w, 0.1, 0.0)
    physics.step(w)
    assert math.hypot(w.ball.x, w.ball.y) == pytest.approx(0.385, abs=1e-5)
    assert w.touches == ["l1"]


def test_goal_post_reflects_the_ball() -> None:
    w = quiet_world()
    physics.place_ball(w, 50.0, 7.01, 2.5, 0.0)  # straight at the post at (52.5, 7.01)
    physics.step(w)
    assert w.ball.x < 52.5 - 0.06
    assert w.ball.vx < 0


def test_goalie_catch_area_probability_and_ban() -> None:
    w = quiet_world()
    g = w.add_player("r1", "r", 1, goalie=True, x=40.0)
    g.body = 0.0
    physics.place_ball(w, 41.0, 0.2)
    assert physics.catch(w, g, 0) == "caught"
    assert w.ball.holder == "r1"
    w.ball.holder = None
    assert physics.catch(w, g, 0).startswith("refused: catch ban")
    for _ in range(5):
        physics.step(w)
    physics.place_ball(w, 41.0, 0.8)  # outside the 1.0 m wide rectangle
    assert physics.catch(w, g, 0) == "missed"
    field = w.add_player("r2", "r", 2)
    assert physics.catch(w, field, 0).startswith("refused: only a goalie")


def test_held_ball_follows_the_goalie() -> None:
    w = quiet_world()
    g = w.add_player("r1", "r", 1, goalie=True, x=40.0)
    physics.place_ball(w, 39.0, 0.0)  # side r faces -x at the start
    assert physics.catch(w, g, 0) == "caught"
    physics.place_player(w, g, 45.0, 3.0)
    assert (w.ball.x, w.ball.y) == (44.0, 3.0)
    assert physics.kick(w, g, 50, 0) is None and w.ball.holder is None


def test_stamina_effort_and_recovery_fall_when_exhausted() -> None:
    w = quiet_world()
    pl = w.add_player("l1", "l", 1)
    pl.stamina = 2000.0  # below 0.3 * 8000
    physics.update_stamina(w)
    assert pl.recovery == pytest.approx(1.0 - 0.002)
    assert pl.effort == pytest.approx(1.0 - 0.005)
    assert pl.stamina == pytest.approx(2000 + 0.998 * 45)
    w.recover(pl)
    assert (pl.stamina, pl.effort, pl.recovery) == (8000.0, 1.0, 1.0)


def test_stamina_capacity_limits_recovery() -> None:
    w = quiet_world(stamina_capacity=10.0)
    pl = w.add_player("l1", "l", 1)
    pl.stamina = 7000.0
    physics.update_stamina(w)
    physics.update_stamina(w)
    assert pl.stamina == pytest.approx(7010.0) and pl.capacity == 0.0


@settings(max_examples=200, deadline=None)
@given(st.floats(-1e6, 1e6, allow_nan=False))
def test_norm_angle_range(a: float) -> None:
    n = physics.norm_angle(a)
    assert -180.0 < n <= 180.0
    assert math.isclose(math.cos(math.radians(n)), math.cos(math.radians(a)), abs_tol=1e-6)
