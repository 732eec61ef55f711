"""Black-box game tests: a real router, a real sim_server process (noise on, seeded), the trainer and
four players joined from the test's session.  Each test places what it needs with trainer commands."""

from __future__ import annotations

import math
import queue
import threading
import time

import msgpack
import pytest

from common.protocol import ErrorMsg, Sense
from tests.sim.lockclient import Driver

PARK = {"l1": (-40.0, 30.0), "l2": (-40.0, -30.0), "r1": (50.0, 0.0), "r2": (40.0, 30.0)}


def setup(d: Driver, mode: str = "play_on", ball=(0.0, 30.0), **where) -> None:
    """Everybody parked or at ``where[id] = (x, y[, body])``, at rest, stamina recovered, ``mode`` set."""
    cmds = []
    for pid, xy in PARK.items():
        x, y, *body = where.get(pid, xy)
        cmds.append(["move", pid, x, y, body[0] if body else 0.0, 0.0, 0.0])
    cmds += [["move", "ball", ball[0], ball[1], None, 0.0, 0.0], ["recover"], ["change_mode", mode]]
    d.step(trainer=cmds)


def dist(a, b) -> float:
    return math.hypot(a.x - b.x, a.y - b.y)


def drain_errors(d: Driver, pid: str) -> list[ErrorMsg]:
    out, q = [], d.client.errors[pid]
    while True:
        try:
            out.append(q.get(timeout=0.3))
        except queue.Empty:
            return out


def test_kick_80_20_moves_the_ball_about_2_07_m_at_20_degrees(game: Driver) -> None:
    displacements, angles = [], []
    for _ in range(6):
        setup(game, l1=(0.0, 0.0, 0.0), ball=(0.5, 0.0))  # 0.115 m between body and ball
        before = game.look.ball
        assert (before.x, before.y) == (0.5, 0.0)
        after = game.step(cmds={"l1": {"body": ["kick", 80, 20]}}).ball
        disp = math.hypot(after.x - before.x, after.y - before.y)
        angle = math.degrees(math.atan2(after.y - before.y, after.x - before.x))
        # formula 2.071; kick noise <= 0.083 and ball noise <= 0.05 * |v|
        assert 2.071 - 0.20 < disp < 2.071 + 0.20
        assert 20 - 5.5 < angle < 20 + 5.5  # at most atan(0.19 / 2.07) off
        angles.append(angle)
        # the reported velocity is the post-decay one: |v| = 0.94 * displacement
        assert math.hypot(after.vx, after.vy) == pytest.approx(0.94 * disp, rel=1e-9)
        displacements.append(disp)
    assert sum(displacements) / len(displacements) == pytest.approx(2.071, abs=0.09)
    assert sum(angles) / len(angles) == pytest.approx(20.0, abs=2.5)


def test_dash_100_from_rest_moves_0_6_then_settles_near_1_m_per_cycle(game: Driver) -> None:
    setup(game, l1=(-20.0, 0.0, 0.0))
    prev = game.player("l1")
    steps = []
    for _ in range(15):
        game.step(cmds={"l1": {"body": ["dash", 100]}})
        now = game.player("l1")
        steps.append(dist(now, prev))
        prev = now
    assert steps[0] == pytest.approx(0.6, abs=0.07)  # rcssserver measured 0.586
    assert sum(steps[-5:]) / 5 == pytest.approx(1.0, abs=0.06)
    assert math.hypot(prev.vx, prev.vy) == pytest.approx(0.4, abs=0.06)
    # every dash spends 100 and every cycle recovers stamina_inc_max = 45
    assert prev.stamina == pytest.approx(8000 - 15 * 55)


def test_turn_90_at_rest_averages_90_degrees_within_10_percent(game: Driver) -> None:
    setup(game, l1=(-20.0, 0.0, 0.0))
    turns = []
    for _ in range(30):
        before = game.player("l1").body
        after = game.step(cmds={"l1": {"body": ["turn", 90]}})
        delta = (game.player("l1").body - before + 540.0) % 360.0 - 180.0
        turns.append(delta)
        assert after is not None
    assert all(81.0 <= t <= 99.0 for t in turns), turns
    assert sum(turns) / len(turns) == pytest.approx(90.0, abs=3.0)
    assert max(turns) - min(turns) > 2.0  # the noise is on


def test_free_kick_clears_a_close_opponent_and_returns_to_play_on_in_the_kick_cycle(game: Driver) -> None:
    setup(game, mode="free_kick_l", l1=(20.0, 0.0, 0.0), r2=(21.9, 0.0), ball=(20.5, 0.0))
    look = game.look
    assert look.mode == "free_kick_l"
    r2 = game.player("r2")
    assert math.hypot(r2.x - 20.5, r2.y) == pytest.approx(9.45, abs=0.02)  # 9.15 + player_size
    for pid in ("l1", "l2", "r1", "r2"):
        assert {"from": "referee", "msg": "free_kick_l"} in [
            {"from": h.sender, "msg": h.msg} for h in game.senses[pid].hear]
    game.step()  # nothing happens while nobody kicks
    assert game.look.mode == "free_kick_l"
    t = game.look.cycle
    look = game.step(cmds={"l1": {"body": ["kick", 50, 0]}})
    assert look.mode == "play_on" and look.cycle == t + 1
    assert any(e.type == "kick" and e.by == "l1" and e.cycle == t for e in look.events)
    heard = [(h.sender, h.msg, h.cycle) for h in game.senses["l2"].hear]
    assert ("referee", "play_on", t) in heard


def test_say_is_relayed_and_an_11_character_say_is_refused(game: Driver) -> None:
    setup(game, l1=(0.0, 0.0), l2=(10.0, 0.0), r2=(0.0, 20.0), r1=(51.0, 0.0))
    drain_errors(game, "l1")
    t = game.look.cycle
    game.step(cmds={"l1": {"say": "hello(1.5)"}})  # 10 characters of the say alphabet
    for pid in ("l1", "l2", "r2"):  # speaker echo, teammate, opponent within 50 m
        assert ("l1", t, "hello(1.5)") in [(h.sender, h.cycle, h.msg) for h in game.senses[pid].hear], pid
    assert "l1" not in [h.sender for h in game.senses["r1"].hear]  # 50 m away: cut off
    t = game.look.cycle
    game.step(cmds={"l1": {"say": "hello(1.5)x"}})  # 11 characters
    assert all(h.sender != "l1" for h in game.senses["l2"].hear)
    errs = drain_errors(game, "l1")
    assert len(errs) == 1 and errs[0].command == "say" and errs[0].cycle == t, errs
    game.step(cmds={"l1": {"say": "h\u00e9"}})  # not in the alphabet
    errs = drain_errors(game, "l1")
    assert [e.command for e in errs] == ["say"] and "alphabet" in errs[0].reason


def test_trainer_say_reaches_every_player_next_cycle(game: Driver) -> None:
    setup(game)
    t = game.look.cycle
    game.step(trainer=[["say", {"ev": "go", "ep": 3}]])
    for pid in ("l1", "l2", "r1", "r2"):
        assert ("trainer", t, {"ev": "go", "ep": 3}) in [(h.sender, h.cycle, h.msg) for h in game.senses[pid].hear]


def test_offside_after_a_free_kick_is_called(game: Driver) -> None:
    # ball at x=10; second-last defender r2 at x=14 -> l2 at x=16 is beyond the line at the kick
    setup(game, mode="free_kick_l", l1=(9.5, 0.0, 0.0), l2=(16.0, 0.0, 180.0), r2=(14.0, 10.0),
          r1=(50.0, 0.0), ball=(10.0, 0.0))
    assert game.look.mode == "free_kick_l"
    game.step(cmds={"l1": {"body": ["kick", 50, 0]}})
    assert game.look.mode == "play_on"
    for _ in range(12):
        ball, l2 = game.look.ball, game.player("l2")
        cmds = {"l2": {"body": ["kick", 30, 0]}} if math.hypot(ball.x - l2.x, ball.y - l2.y) < 1.0 else {}
        game.step(cmds=cmds)
        if game.look.mode != "play_on":
            break
    assert game.look.mode == "offside_l"
    assert any(e.type == "offside" and e.by == "l2" for e in game.look.events)


def test_refused_commands_get_an_error_message(game: Driver) -> None:
    setup(game, l1=(0.0, 0.0), ball=(10.0, 0.0))
    drain_errors(game, "l1")
    t = game.look.cycle
    game.step(cmds={"l1": {"body": ["kick", 50, 0]}, "l2": {"body": ["catch", 0]},
                    "r2": {"body": ["move", 0, 0]}})
    assert [(e.command, e.cycle) for e in drain_errors(game, "l1")] == [("kick", t)]
    errs = drain_errors(game, "l2")
    assert [e.command for e in errs] == ["catch"] and "goalie" in errs[0].reason
    errs = drain_errors(game, "r2")
    assert [e.command for e in errs] == ["move"] and "play_on" in errs[0].reason


def test_join_refusals_second_goalie_and_taken_id(game: Driver) -> None:
    reply = game.client.join_player("r", 3, "goalie2", goalie=True)
    assert not reply.ok and "goalie" in reply.error
    reply = game.client.join_player("l", 1, "kicker")  # l1's token is alive
    assert not reply.ok and "taken" in reply.error


def test_bad_payloads_are_counted_and_the_lockstep_goes_on(game: Driver) -> None:
    setup(game)
    before = game.client.status()
    keys = game.client.keys
    game.client.send_raw(keys.cmd("l1"), b"\xc1not msgpack")
    game.client.send_raw(keys.trainer_cmd, b"\x81\xa5cycle\xa3one")  # {"cycle": "one"}
    game.client.send_raw(keys.cmd("l1"), b"\x82\xa5cycle\x00\xa4body\x91\xa4tack")  # unknown command
    game.client.send_raw(keys.cmd("l9"), b"\x81\xa5cycle\x00")  # nobody joined as l9
    # keys the server's one cmd subscriber (fk/{run}/**/cmd) hears but that are nobody's cmd key
    dash = msgpack.packb({"cycle": game.look.cycle, "body": ["dash", 100.0]})
    game.client.send_raw(f"{keys.cmd('l1')[:-4]}/extra/cmd", dash)
    game.client.send_raw(f"{keys.root}/elsewhere/cmd", dash)
    game.client.send("l1", {"cycle": game.look.cycle - 1})  # late
    t = game.look.cycle
    for _ in range(3):
        game.step()
    assert game.look.cycle == t + 3
    after = game.client.status()
    assert after.counters["malformed"] - before.counters["malformed"] == 3
    assert after.counters["unjoined"] - before.counters["unjoined"] == 3
    assert after.counters["late"] - before.counters["late"] == 1
    assert after.counters["timeouts"] == before.counters["timeouts"]
    assert set(after.participants) == {"trainer", "l1", "l2", "r1", "r2"}


def test_senses_follow_the_view_width_schedule(game: Driver) -> None:
    setup(game, l1=(0.0, 0.0, 0.0), l2=(10.0, 0.0), ball=(5.0, 0.0))
    game.step(cmds={"l1": {"view": "narrow"}})
    seen = []
    for _ in range(3):
        seen.append(game.senses["l1"].ball is not None)
        game.step()
    assert seen == [True, True, True]
    game.step(cmds={"l1": {"view": "wide"}})
    seen = []
    for _ in range(6):
        s: Sense = game.senses["l1"]
        seen.append(s.ball is not None)
        assert s.me.view == "wide"
        game.step()
    assert seen == [True, False, False, True, False, False]
    game.step(cmds={"l1": {"view": "normal"}})
    assert game.senses["l1"].me.view == "normal"


def test_a_flood_of_garbage_does_not_stall_the_lockstep(game: Driver) -> None:
    setup(game)
    before = game.client.status().counters["malformed"]
    key = game.client.keys.cmd("l2")
    flood = threading.Thread(target=lambda: [game.client.send_raw(key, b"\xc1" * (i % 50 + 1)) for i in range(300)])
    t0, c0 = time.monotonic(), game.look.cycle
    flood.start()
    for _ in range(20):
        game.step(cmds={"l1": {"body": ["dash", 50]}})
    flood.join(10)
    assert game.look.cycle == c0 + 20 and time.monotonic() - t0 < 10
    deadline = time.monotonic() + 5
    while (status := game.client.status()).counters["malformed"] - before < 300 and time.monotonic() < deadline:
        time.sleep(0.1)
    assert status.counters["malformed"] - before == 300
    assert status.counters["timeouts"] == 0
