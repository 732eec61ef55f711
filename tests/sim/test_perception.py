"""Perception without the bus: quantisation, view cones, schedule, identity fading, hearing."""

from __future__ import annotations

import random

import pytest

from common.protocol import Look, Sense, decode, encode
from sim_server import physics
from sim_server.params import ServerParams
from sim_server.perception import Perception, fade_probability, quantize_dist
from sim_server.physics import World
from sim_server.simulation import Simulation


def setup(**overrides):
    p = ServerParams({"deterministic": True, **overrides})
    w = World(p, random.Random(1))
    return p, w, Perception(p, w.rng)


@pytest.mark.parametrize("d, q", [(15, 14.9), (20, 20.1), (25, 24.5), (40, 40.4), (50, 49.4), (1.0, 1.0)])
def test_log_distance_quantisation(d: float, q: float) -> None:
    assert quantize_dist(d, 0.1) == pytest.approx(q)


def test_quantisation_error_is_about_5_percent() -> None:
    for i in range(100, 6000):
        d = i / 100
        assert abs(quantize_dist(d, 0.1) - d) <= 0.055 * d + 0.05


def test_view_cone_by_width_and_close_objects_without_identity() -> None:
    p, w, perc = setup()
    me = w.add_player("l1", "l", 1)
    w.add_player("l2", "l", 2, x=10.0 * 0.643, y=10.0 * 0.766)  # 50 deg to the left, 10 m
    w.add_player("r1", "r", 1, x=-2.0)  # behind, 2 m (within visible_distance 3)
    w.add_player("r2", "r", 2, x=-10.0)  # behind, 10 m
    physics.place_ball(w, 5.0, 0.0)
    me.view = "normal"  # 120 deg: +-60
    ball, seen = perc.see_wire(me, w)
    assert ball["dist"] == 5.0 and ball["dir"] == 0
    by_dist = {s["dist"]: s for s in seen}
    assert set(by_dist) == {10.0, 2.0}
    assert by_dist[10.0]["dir"] == 50 and by_dist[10.0]["side"] == "l" and by_dist[10.0]["unum"] == 2
    assert "side" not in by_dist[2.0] and "unum" not in by_dist[2.0]  # close, outside the cone
    me.view = "narrow"  # +-30: l2 is out
    _, seen = perc.see_wire(me, w)
    assert [s["dist"] for s in seen] == [2.0]
    me.neck = 50.0  # now the head looks at l2
    _, seen = perc.see_wire(me, w)
    assert {s["dist"]: s["dir"] for s in seen}[10.0] == 0


def test_see_schedule_counts_from_the_view_change() -> None:
    p, w, perc = setup()
    me = w.add_player("l1", "l", 1)
    for view, interval in (("narrow", 1), ("normal", 2), ("wide", 3)):
        me.view, me.view_since = view, 7
        seen = [perc.sees(me, c) for c in range(7, 13)]
        assert seen == [(c - 7) % interval == 0 for c in range(7, 13)]


def test_unum_fades_between_20_and_40_m_and_the_side_never_does() -> None:
    assert fade_probability(15, 20, 40) == 0 and fade_probability(30, 20, 40) == 0.5
    assert fade_probability(45, 20, 40) == 1
    p, w, perc = setup()
    me = w.add_player("l1", "l", 1)
    w.add_player("r2", "r", 2, x=45.0)
    _, seen = perc.see_wire(me, w)
    assert seen[0]["side"] == "r" and "unum" not in seen[0] and "body" not in seen[0]
    w.players["r2"].x = 30.0
    counts = sum("unum" in perc.see_wire(me, w)[1][0] for _ in range(400))
    assert 140 < counts < 260  # about half


def test_ball_velocity_terms() -> None:
    p, w, perc = setup()
    me = w.add_player("l1", "l", 1)
    physics.place_ball(w, 10.0, 0.0, vx=1.0, vy=0.0)
    ball, _ = perc.see_wire(me, w)
    assert ball["dist_chg"] == pytest.approx(10.0 * 0.1)
    assert ball["dir_chg"] == 0
    physics.place_ball(w, 10.0, 0.0, vx=0.0, vy=1.0)
    ball, _ = perc.see_wire(me, w)
    assert ball["dir_chg"] == pytest.approx(5.7)  # 0.1 rad/cycle = 5.73 deg, quantised to 0.1


def test_hear_one_message_per_team_own_echo_and_the_50_m_cut() -> None:
    p, w, perc = setup()
    me = w.add_player("l1", "l", 1)
    w.add_player("l2", "l", 2, x=5.0)
    w.add_player("l3", "l", 3, x=-5.0)
    w.add_player("r1", "r", 1, y=5.0)
    w.add_player("r2", "r", 2, x=60.0)  # beyond audio_cut_dist
    says = [("l1", 3, "me"), ("l2", 3, "a"), ("l3", 3, "b"), ("r1", 3, "c"), ("r2", 3, "d")]
    common = [{"from": "referee", "cycle": 3, "msg": "play_on"}]
    heard = perc.hear_wire(me, w, says, common)
    senders = [h["from"] for h in heard]
    assert senders[0] == "referee" and "l1" in senders and "r1" in senders and "r2" not in senders
    assert sum(s in ("l2", "l3") for s in senders) == 1
    picks = {next(h["from"] for h in perc.hear_wire(me, w, says, []) if h["from"] in ("l2", "l3"))
             for _ in range(50)}
    assert picks == {"l2", "l3"}  # chosen at random


def test_sense_and_look_maps_are_valid_protocol_messages() -> None:
    sim = Simulation(ServerParams({"fullstate": True}), seed=3)
    for side, unum in (("l", 1), ("l", 2), ("r", 1)):
        sim.join(side, unum, goalie=(side == "r"))
    sim.step()
    for pid in ("l1", "l2", "r1"):
        s = decode(encode(sim.sense(pid)), Sense)
        assert s, s
        assert s.full is not None and len(s.full.players) == 3
        assert s.cycle == 1
    look = decode(encode(sim.look()), Look)
    assert look and look.cycle == 1 and look.mode == "before_kick_off"


def test_self_localisation_noise_and_deterministic_flag() -> None:
    sim = Simulation(ServerParams(), seed=3)
    sim.join("l", 1)
    xs = {round(sim.sense("l1")["self"]["x"], 6) for _ in range(20)}
    assert len(xs) > 1 and all(abs(x + 3.0) <= 0.1 for x in xs)
    sim = Simulation(ServerParams({"deterministic": True}), seed=3)
    sim.join("l", 1)
    assert {sim.sense("l1")["self"]["x"] for _ in range(5)} == {-3.0}
