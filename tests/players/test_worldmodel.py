"""World model: noisy relative sightings -> global beliefs; ages; extrapolation; fullstate; hearing."""

import math

import pytest

from common.geometry import PITCH
from common.protocol import (
    BallState,
    FullState,
    Heard,
    InitReply,
    PlayerState,
    SeenBall,
    SeenPlayer,
    SelfState,
    Sense,
    decode,
    encode,
)
from services.players.world_model import Tracked, WorldModel, merged_params, norm_deg
from sim_server.params import ServerParams


def me(x=0.0, y=0.0, body=0.0, neck=0.0, speed=0.0, speed_dir=0.0):
    return SelfState(x=x, y=y, body=body, neck=neck, speed=speed, speed_dir=speed_dir)


def test_norm_deg():
    assert norm_deg(190) == -170
    assert norm_deg(-190) == 170
    assert norm_deg(180) == 180
    assert norm_deg(-180) == 180


def test_ball_and_players_to_global_with_body_and_neck():
    wm = WorldModel("l", 1)
    # body 90 (facing +y), neck -90: the head looks along +x
    s = Sense(cycle=5, mode="play_on", me=me(10.0, 2.0, body=90.0, neck=-90.0),
              ball=SeenBall(dist=5.0, dir=0.0),
              players=[SeenPlayer(goalie=True, dist=10.0, dir=90.0, side="r", unum=1),
                       SeenPlayer(goalie=False, dist=4.0, dir=-90.0, side="l", unum=2)])
    wm.update(s)
    assert math.isclose(wm.ball.x, 15.0, abs_tol=1e-9) and math.isclose(wm.ball.y, 2.0, abs_tol=1e-9)
    g = wm.player("r1")
    assert math.isclose(g.x, 10.0, abs_tol=1e-9) and math.isclose(g.y, 12.0, abs_tol=1e-9) and g.goalie
    assert set(wm.opponents()) == {"r1"} and set(wm.teammates()) == {"l2"}
    assert wm.ball_age() == 0


def test_unseen_ball_is_extrapolated_and_ages():
    wm = WorldModel("l", 2)
    wm.update(Sense(cycle=1, mode="play_on", me=me(), ball=SeenBall(dist=10.0, dir=0.0)))
    wm.update(Sense(cycle=2, mode="play_on", me=me(), ball=SeenBall(dist=12.0, dir=0.0)))
    # velocity from the two sightings (reported after decay): 2 * 0.94
    assert math.isclose(wm.ball.vx, 2.0 * 0.94, rel_tol=1e-9)
    wm.update(Sense(cycle=3, mode="play_on", me=me(), ball=None))
    assert wm.ball_age() == 1
    assert math.isclose(wm.ball.x, 12.0 + 1.88, rel_tol=1e-9)
    assert math.isclose(wm.ball.vx, 1.88 * 0.94, rel_tol=1e-9)


def test_ball_velocity_from_dist_and_dir_change():
    wm = WorldModel("l", 2)
    # ball straight ahead at 10 m moving away at 1 m/cycle, and sideways (+y) at 0.5 m/cycle
    dir_chg = math.degrees(0.5 / 10.0)
    wm.update(Sense(cycle=1, mode="play_on", me=me(),
                    ball=SeenBall(dist=10.0, dir=0.0, dist_chg=1.0, dir_chg=dir_chg)))
    assert math.isclose(wm.ball.vx, 1.0, abs_tol=1e-9) and math.isclose(wm.ball.vy, 0.5, abs_tol=1e-9)


def test_unidentified_player_matched_to_nearest_known_track():
    wm = WorldModel("l", 1)
    wm.update(Sense(cycle=1, mode="play_on", me=me(), players=[SeenPlayer(False, 10.0, 0.0, side="r", unum=2)]))
    wm.update(Sense(cycle=2, mode="play_on", me=me(), players=[SeenPlayer(False, 10.5, 1.0)]))
    assert set(wm.players) == {"r2"}
    assert wm.age("r2") == 0 and math.isclose(wm.player("r2").x, 10.5 * math.cos(math.radians(1)), rel_tol=1e-9)
    # far away from every track: kept as an anonymous player
    wm.update(Sense(cycle=3, mode="play_on", me=me(), players=[SeenPlayer(False, 30.0, 90.0)]))
    assert any(k.startswith("?") for k in wm.players)


def test_fullstate_replaces_estimates_and_own_pose():
    wm = WorldModel("l", 1)
    full = FullState(ball=BallState(30.0, 1.0, 0.5, 0.0),
                     players=[PlayerState("l1", "l", 1, "kicker", False, 28.0, 1.0, body=10.0),
                              PlayerState("r1", "r", 1, "goalie", True, 50.0, 0.0)])
    wm.update(Sense(cycle=1, mode="free_kick_l", me=me(27.0, 0.0), full=full))
    assert (wm.x, wm.y, wm.body) == (28.0, 1.0, 10.0)
    assert (wm.ball.x, wm.ball.vx) == (30.0, 0.5)
    assert wm.player("r1").goalie and "l1" not in wm.players


def test_hear_excludes_own_echo():
    wm = WorldModel("l", 1)
    wm.update(Sense(cycle=1, mode="play_on", me=me(), hear=[Heard("l1", 0, "Kabc"), Heard("trainer", 0, {"ev": "go"}),
                                                             Heard("l2", 0, "R123456789")]))
    assert [h.sender for h in wm.heard] == ["trainer", "l2"]


def test_kickable_and_ball_path():
    wm = WorldModel("l", 1)
    wm.update(Sense(cycle=1, mode="play_on", me=me(), ball=SeenBall(dist=1.0, dir=0.0)))
    assert wm.kickable()
    wm.ball.vx = 1.0
    path = wm.ball_path(3)
    assert math.isclose(path[-1][0], 1.0 + 1.0 + 0.94 + 0.94**2, rel_tol=1e-12)
    assert wm.ball_path(3) is path   # asked again in the same state: the kept path
    wm.ball.vx = 2.0                 # a new ball state (or length) is a new path
    assert math.isclose(wm.ball_path(3)[-1][0], 1.0 + 2 * (1.0 + 0.94 + 0.94**2), rel_tol=1e-12)
    assert len(wm.ball_path(2)) == 2


def test_own_velocity_from_global_speed_dir_and_forget():
    wm = WorldModel("l", 1)
    wm.update(Sense(cycle=1, mode="play_on", me=me(body=90.0, neck=30.0, speed=0.5, speed_dir=0.0),
                    ball=SeenBall(dist=1.0, dir=0.0)))
    assert math.isclose(wm.vx, 0.5) and abs(wm.vy) < 1e-12
    wm.forget()
    assert not wm.ball.known() and not wm.players


def test_far_teammate_seen_without_number_is_found_and_merged_when_identified():
    wm = WorldModel("l", 1)
    # far away: side only, no uniform number -> an anonymous track that find() still returns
    wm.update(Sense(cycle=1, mode="play_on", me=me(), players=[SeenPlayer(False, 30.0, 0.0, side="l")]))
    t = wm.find("l2")
    assert t is not None and math.isclose(t.x, 30.0, abs_tol=1e-9)
    assert wm.find("r2") is None
    # seen again closer with its number: the anonymous track is absorbed, one track remains
    wm.update(Sense(cycle=2, mode="play_on", me=me(), players=[SeenPlayer(False, 29.0, 0.0, side="l", unum=2)]))
    assert list(wm.players) == ["l2"]


def test_parameters_and_pitch_come_from_the_init_reply_else_from_the_table():
    """The world model plays with the server's parameters as its init reply carries them (the
    table's names), the table's default only for a name the reply lacks; its pitch follows them."""
    wm = WorldModel("l", 1)
    assert wm.params.ball_decay == 0.94 and wm.pitch == PITCH   # before the init reply: the table
    assert (PITCH.half_length, PITCH.goal_half_width, PITCH.kickable) == (52.5, 7.01, 1.085)
    assert (PITCH.penalty_area.x_min, PITCH.penalty_area.half_width) == (36.0, 20.16)
    assert (PITCH.goal_area.x_min, PITCH.goal_area.half_width) == (47.0, 9.16)
    reply = InitReply(True, "l1", 0, {"ball_decay": 0.9, "pitch_length": 100.0, "kickable_margin": 1.0,
                                      "some_newer_parameter": 3})
    wm.params = merged_params(decode(encode(reply), InitReply).server_params)
    assert wm.params.ball_decay == 0.9 and wm.params.player_decay == 0.4   # the reply's; the table's
    assert wm.pitch.half_length == 50.0 and wm.pitch.penalty_area.x_min == 50.0 - 16.5
    assert wm.pitch.kickable == 0.3 + 0.085 + 1.0
    wm.ball = Tracked(1.3, 0.0, 0.0, 0.0, seen=0)
    wm.cycle = 0
    assert wm.kickable()   # 1.3 m: inside the reply's kickable distance 1.385, outside the table's 1.085
    # the whole table as the server sends it comes back unchanged
    full = ServerParams({"ball_decay": 0.8, "deterministic": True}).as_dict()
    assert merged_params(full).as_dict() == full
    with pytest.raises(ValueError, match="ball_decay"):
        merged_params({"ball_decay": "fast"})


def test_penalty_area_of_either_goal():
    area = PITCH.penalty_area
    assert area.contains(36.0, 20.16) and area.contains(52.5, -20.16) and not area.contains(52.6, 0.0)
    assert not area.contains(-40.0, 0.0) and area.contains(-40.0, 0.0, sign=-1.0)
