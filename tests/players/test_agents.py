"""Agent logic without the bus: episode events, weight says, teammate model, state file, opponents."""

import json
import math

import pytest

from common.protocol import Heard, InitReply, SeenBall, SeenPlayer, SelfState, Sense, say_problem
from services.learning import N_CELLS, encode_weights
from services.players.defender import Defender
from services.players.goalie import Goalie
from services.players.kicker import Kicker
from services.players.learning_player import parse_weights
from services.players.receiver import Receiver

NEAR_BALL = SeenBall(0.5, 0.0)


def sense(cycle, x=28.0, y=0.0, body=0.0, mode="free_kick_l", ball=NEAR_BALL, players=(), hear=()):
    return Sense(cycle=cycle, mode=mode, me=SelfState(x=x, y=y, body=body, neck=0.0), ball=ball,
                 players=list(players), hear=list(hear))


def trainer(msg, cycle=0):
    return Heard("trainer", cycle, msg)


FIELD = [SeenPlayer(False, 10.0, 10.0, side="l", unum=2), SeenPlayer(True, 22.0, 0.0, side="r", unum=1),
         SeenPlayer(False, 12.0, -5.0, side="r", unum=2)]


def test_kicker_episode_flow_say_choice_kick_report_and_state(tmp_path):
    state = tmp_path / "state_kicker.jsonl"
    k = Kicker("l", 1, experiment=2, seed=3, state=str(state))
    reports = []
    k.report_fn = reports.append
    c = k.act(sense(1, players=FIELD, hear=[trainer({"ev": "setup", "ep": 0, "exp": 2, "trial": 0})]))
    assert c.say is not None and say_problem(c.say) is None and len(c.say) <= 10   # weights said at episode 0
    assert c.body is None   # no kick before go
    c = k.act(sense(2, players=FIELD, hear=[trainer({"ev": "go", "ep": 0})]))
    assert k.cell is not None and 0 <= k.cell < N_CELLS
    assert c.body is not None and c.body[0] == "kick"
    w_before = list(k.learner.weights)
    k.act(sense(3, mode="play_on", hear=[trainer({"ev": "end", "ep": 0, "outcome": "GOAL", "pass": 1, "shot": 1,
                                                  "reward": 100.0})]))
    assert reports and reports[-1]["ep"] == 0 and reports[-1]["cell"] == k.cell
    assert reports[-1]["weights"] != w_before and reports[-1]["weights"] == k.learner.weights
    st = json.loads(state.read_text().splitlines()[-1])
    assert st["episode"] == 0 and st["weights"] == k.learner.weights
    # a new process with the same state file continues with these weights
    k2 = Kicker("l", 1, experiment=2, seed=3, state=str(state))
    assert k2.learner.weights == k.learner.weights and k2.last_episode == 0
    assert k2.learner.teammate.weights == k.learner.teammate.weights
    k.close()
    k2.close()
    # the state of another experiment is refused (one-line ValueError for the CLI)
    with pytest.raises(ValueError, match="experiment 2"):
        Kicker("l", 1, experiment=1, seed=3, state=str(state))


def test_no_weight_say_between_the_ten_episode_marks():
    r = Receiver("l", 2, experiment=1, seed=1)
    c = r.act(sense(1, x=40.0, players=FIELD, hear=[trainer({"ev": "setup", "ep": 3, "exp": 1, "trial": 0})]))
    assert c.say is None
    c = r.act(sense(2, x=40.0, players=FIELD, hear=[trainer({"ev": "setup", "ep": 10, "exp": 1, "trial": 0})]))
    assert c.say is not None and c.say[0] == "R"


def test_teammate_model_takes_only_the_teammates_valid_message():
    r = Receiver("l", 2, experiment=2, seed=1)
    before = r.learner.teammate.weights
    msg = encode_weights([11.0, 12.0, 13.0, 14.0], "kicker")[0]
    r.act(sense(1, x=40.0, hear=[Heard("r2", 0, msg)]))                 # an opponent repeating it
    assert r.learner.teammate.weights == before
    garbled = msg[:3] + ("a" if msg[3] != "a" else "b") + msg[4:]
    r.act(sense(2, x=40.0, hear=[Heard("l1", 1, garbled)]))            # garbled
    assert r.learner.teammate.weights == before
    r.act(sense(3, x=40.0, hear=[Heard("l1", 2, msg)]))                 # the kicker itself
    got = r.learner.teammate.weights
    assert all(math.isclose(a, b, rel_tol=0.01) for a, b in zip(got, (11.0, 12.0, 13.0, 14.0), strict=True))


def test_same_seed_same_choice_for_a_resumed_episode():
    a = Kicker("l", 1, experiment=1, seed=5)
    b = Kicker("l", 1, experiment=1, seed=5)
    for ag in (a, b):
        ag.act(sense(1, players=FIELD, hear=[trainer({"ev": "setup", "ep": 7, "exp": 1, "trial": 0})]))
        ag.act(sense(2, players=FIELD, hear=[trainer({"ev": "go", "ep": 7})]))
    assert a.cell == b.cell


def test_stop_makes_the_agent_done():
    g = Goalie("r", 1)
    g.act(sense(1, x=51.0, hear=[trainer({"ev": "stop"})]))
    assert g.done


def test_parse_weights():
    assert parse_weights("1,2,-,4,5") == [1.0, 2.0, None, 4.0, 5.0]
    for bad in ("1,2", "1,2,x,4,5", "1,2,nan,4,5"):
        try:
            parse_weights(bad)
        except ValueError as exc:
            assert "--init-weights" in str(exc)
        else:
            raise AssertionError(bad)


def test_defender_goes_for_a_moving_ball_and_marks_otherwise():
    d = Defender("r", 2, strength=1.0)
    d.on_joined(InitReply(True, "r2", 0, {}))
    d.act(sense(1, x=40.0, y=0.0, body=180.0, hear=[trainer({"ev": "go", "ep": 0})], ball=SeenBall(12.0, 0.0),
                players=[SeenPlayer(False, 5.0, 90.0, side="l", unum=2)]))
    # marking: the receiver is at (40, -5) relative dir 90 from body 180 -> global -90; ball at (28, 0)
    c = d.act(sense(2, x=40.0, y=0.0, body=180.0, ball=SeenBall(12.0, 0.0),
                    players=[SeenPlayer(False, 5.0, 90.0, side="l", unum=2)]))
    assert c.body is not None
    # the ball comes towards it fast in play_on: it moves to cut it off (a dash or a turn), never idles
    c = d.act(sense(3, x=40.0, y=0.0, body=180.0, mode="play_on", ball=SeenBall(10.0, 0.0, dist_chg=-2.0, dir_chg=0.0)))
    c = d.act(sense(4, x=40.0, y=0.0, body=180.0, mode="play_on", ball=SeenBall(8.0, 0.0, dist_chg=-1.9, dir_chg=0.0)))
    assert c.body is not None and c.body[0] in ("dash", "turn")


def test_goalie_catches_a_close_ball_in_its_penalty_area_in_play_on():
    g = Goalie("r", 1, strength=1.0)
    c = g.act(sense(1, x=51.0, y=0.0, body=180.0, mode="play_on", hear=[trainer({"ev": "go", "ep": 0})],
                    ball=SeenBall(0.9, 10.0)))
    assert c.body is not None and c.body[0] == "catch" and abs(c.body[1] - 10.0) < 1.0
    # within the catch ban (5 cycles) it does not try again
    c = g.act(sense(2, x=51.0, y=0.0, body=180.0, mode="play_on", ball=SeenBall(0.9, 10.0)))
    assert c.body is None or c.body[0] != "catch"
    # not in play_on (the free kick is not taken yet): no catch
    g2 = Goalie("r", 1, strength=1.0)
    g2.act(sense(1, x=51.0, mode="free_kick_l", hear=[trainer({"ev": "go", "ep": 0})], ball=SeenBall(0.9, 10.0)))
    c = g2.act(sense(2, x=51.0, mode="free_kick_l", ball=SeenBall(0.9, 10.0)))
    assert c.body is None or c.body[0] != "catch"


def test_frozen_learner_reports_but_never_updates():
    k = Kicker("l", 1, experiment=1, seed=4, frozen=True)
    reports = []
    k.report_fn = reports.append
    w0 = list(k.learner.weights)
    k.act(sense(1, players=FIELD, hear=[trainer({"ev": "setup", "ep": 0, "exp": 1, "trial": 0})]))
    k.act(sense(2, players=FIELD, hear=[trainer({"ev": "go", "ep": 0})]))
    k.act(sense(3, mode="play_on", hear=[trainer({"ev": "end", "ep": 0, "outcome": "GOAL", "pass": 1, "shot": 1,
                                                  "reward": 100.0})]))
    assert k.learner.weights == w0 and reports[-1]["weights"] == w0 and reports[-1]["cell"] is not None


def test_state_journal_skips_a_torn_line_and_reads_the_old_single_object_format(tmp_path):
    state = tmp_path / "state_kicker.jsonl"
    good = {"role": "kicker", "experiment": 1, "seed": 3, "trial": 0, "episode": 7,
            "weights": [11.0, 12.0, 13.0, 14.0, None], "teammate": [None] * 4, "teammate_known": False}
    newer = dict(good, episode=8, weights=[21.0, 22.0, 23.0, 24.0, None])
    state.write_text(json.dumps(good) + "\n" + json.dumps(newer) + "\n" + json.dumps(newer)[:40])  # crash mid-line
    k = Kicker("l", 1, experiment=1, seed=3, state=str(state))
    assert k.last_episode == 8 and k.learner.weights[:4] == [21.0, 22.0, 23.0, 24.0]
    assert len(state.read_text().splitlines()) == 1        # compacted to the last state at start
    k.save_state()
    assert [json.loads(x)["episode"] for x in state.read_text().splitlines()] == [8, 8]
    k.close()
    old = tmp_path / "old.json"
    old.write_text(json.dumps(good))                       # the earlier one-object format
    k3 = Kicker("l", 1, experiment=1, seed=3, state=str(old))
    assert k3.last_episode == 7
    k3.close()
    empty = tmp_path / "empty.jsonl"
    empty.write_text('{"role": "kicker", "exp')            # nothing complete: a one-line error
    with pytest.raises(ValueError, match="no complete state"):
        Kicker("l", 1, experiment=1, seed=3, state=str(empty))
