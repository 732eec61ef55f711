"""The trainer's pure episode logic: placement and the judge on scripted look sequences."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from services.learning.cells import CELL_CENTRES, cell_of, is_goal_cell, offside_line
from services.trainer import episode as E

try:  # the lead's message classes, when they are there
    from common.protocol import BallState, Event, Look, PlayerState

    def make_look(cycle, mode, ball, players, events=()):
        ps = [PlayerState(id=pid, side=pid[0], unum=int(pid[1:]), role="", goalie=pid == "r1", x=x, y=y)
              for pid, (x, y) in players.items()]
        return Look(cycle=cycle, mode=mode, score={"l": 0, "r": 0}, ball=BallState(*ball),
                    players=ps, events=[Event(type=t, cycle=cycle, by=b) for t, b in events])
except ImportError:  # pragma: no cover
    def make_look(cycle, mode, ball, players, events=()):
        ps = [SimpleNamespace(id=pid, side=pid[0], unum=int(pid[1:]), x=x, y=y) for pid, (x, y) in players.items()]
        return SimpleNamespace(cycle=cycle, mode=mode, ball=SimpleNamespace(x=ball[0], y=ball[1], vx=0, vy=0),
                               players=ps, events=[SimpleNamespace(type=t, by=b, cycle=cycle) for t, b in events])


START = {"l1": (28.0, 0.0), "l2": (40.0, 10.0), "r1": (51.0, 0.0), "r2": (44.0, 3.0)}


def run(frames):
    """frames: list of (mode, ball(x, y), {moved players}, events); cycle counts from 100."""
    judge = E.EpisodeJudge()
    pos = dict(START)
    for i, (mode, ball, moved, events) in enumerate(frames):
        pos.update(moved)
        res = judge.feed(make_look(100 + i, mode, (*ball, 0.0, 0.0), pos, events))
        if res is not None:
            return res, i
    return None, len(frames)


def ball_path(a, b, n):
    return [(a[0] + (b[0] - a[0]) * t / n, a[1] + (b[1] - a[1]) * t / n) for t in range(1, n + 1)]


def test_pass_intercepted_by_defender():
    frames = [("free_kick_l", (28.5, 0.0), {}, [])]
    frames.append(("play_on", (30.0, 0.3), {}, [("kick", "l1")]))
    for b in ball_path((30.0, 0.3), (43.5, 3.0), 5):
        frames.append(("play_on", b, {}, []))
    frames.append(("play_on", (43.6, 3.0), {}, []))  # second consecutive look at the defender
    res, i = run(frames)
    assert res.outcome == E.CAPTURED_BY_DEFENSE and res.by == "r2"
    assert (res.passed, res.shot, res.reward) == (0, 0, -30.0)
    assert res.cycles == i == 7


def test_single_look_near_opponent_is_not_a_capture_and_kick_by_opponent_is():
    frames = [("free_kick_l", (28.5, 0.0), {}, []), ("play_on", (43.5, 3.0), {}, []),
              ("play_on", (41.0, 8.0), {}, []), ("play_on", (40.5, 9.5), {}, []),
              ("play_on", (45.0, 6.0), {}, [("kick", "r2")])]
    res, i = run(frames)
    # passed near the defender once (deflection), then received; the defender's kick after the
    # reception is a save of the shot
    assert res.outcome == E.SHOT_SAVED and res.passed == 1 and res.reward == 5.0 and res.pass_cycle == 3
    res2, _ = run([("free_kick_l", (28.5, 0.0), {}, []), ("play_on", (35.0, 1.0), {}, [("kick", "r2")])])
    assert res2.outcome == E.CAPTURED_BY_DEFENSE and res2.passed == 0


def test_pass_received_then_goal():
    frames = [("free_kick_l", (28.5, 0.0), {}, []), ("play_on", (31.0, 2.0), {}, [("kick", "l1")]),
              ("play_on", (35.0, 5.0), {}, []), ("play_on", (39.0, 9.0), {}, [("kick", "l2")]),
              ("play_on", (45.0, 6.0), {}, []), ("play_on", (51.0, 2.0), {}, []),
              ("goal_l", (53.0, 1.0), {}, [("goal", "l2")])]
    res, i = run(frames)
    assert res.outcome == E.GOAL and (res.passed, res.shot, res.reward) == (1, 1, 100.0)
    assert not res.direct and res.pass_cycle == 3 and res.cycles == 6


def test_goal_from_mode_only_and_from_ball_position_and_direct_shot():
    res, _ = run([("free_kick_l", (28.5, 0.0), {}, []), ("play_on", (40.0, 0.0), {}, [("kick", "l1")]),
                  ("goal_l", (52.7, 0.0), {}, [])])
    assert res.outcome == E.GOAL and res.direct and res.reward == 100.0 and res.passed == 1
    res, _ = run([("free_kick_l", (28.5, 0.0), {}, []), ("play_on", (52.7, -3.0), {}, [])])
    assert res.outcome == E.GOAL


def test_ball_out_of_bounds():
    # over the goal line outside the posts -> goal_kick_r
    res, _ = run([("free_kick_l", (28.5, 0.0), {}, []), ("play_on", (45.0, 15.0), {}, [("kick", "l1")]),
                  ("play_on", (52.6, 20.0), {}, [])])
    assert res.outcome == E.OUT_OF_BOUNDS and res.reward == -30.0
    res, _ = run([("free_kick_l", (28.5, 0.0), {}, []), ("kick_in_r", (40.0, 34.1), {}, [("out", None)])])
    assert res.outcome == E.OUT_OF_BOUNDS
    res, _ = run([("free_kick_l", (28.5, 0.0), {}, []), ("goal_kick_r", (50.0, 20.0), {}, [])])
    assert res.outcome == E.OUT_OF_BOUNDS
    # received, then the shot goes wide -> SHOT_MISSED
    res, _ = run([("free_kick_l", (28.5, 0.0), {}, []), ("play_on", (40.0, 9.5), {}, []),
                  ("play_on", (53.0, 12.0), {}, [])])
    assert res.outcome == E.SHOT_MISSED and res.end == E.OUT_OF_BOUNDS and res.reward == 5.0


def test_timeout_before_and_after_the_pass():
    frames = [("free_kick_l", (28.5, 0.0), {}, [])] * 60
    res, i = run(frames)
    assert res.outcome == E.OUT_OF_TIME and res.cycles == 50 and i == 50 and res.reward == -30.0
    frames = [("free_kick_l", (28.5, 0.0), {}, []), ("play_on", (40.0, 9.5), {}, [])]
    frames += [("play_on", (41.0, 9.0), {"l2": (60.0, 0.0)}, [])] * 60  # receiver stalls far away
    res, _ = run(frames)
    assert res.outcome == E.SHOT_MISSED and res.end == E.OUT_OF_TIME and res.passed == 1


def test_save_by_goalie_catch():
    frames = [("free_kick_l", (28.5, 0.0), {}, []), ("play_on", (39.5, 9.8), {}, [("kick", "l2")]),
              ("play_on", (46.0, 5.0), {}, []), ("free_kick_r", (50.5, 0.5), {}, [("catch", "r1")])]
    res, _ = run(frames)
    assert res.outcome == E.SHOT_SAVED and res.by == "r1" and (res.passed, res.shot, res.reward) == (1, 0, 5.0)
    # a direct shot caught by the goalie: the ball is lost, pass failed
    res, _ = run([("free_kick_l", (28.5, 0.0), {}, []), ("play_on", (50.5, 0.5), {}, [("catch", "r1")])])
    assert res.outcome == E.CAPTURED_BY_DEFENSE and res.reward == -30.0


def test_offside_and_defence_restart_modes():
    res, _ = run([("free_kick_l", (28.5, 0.0), {}, []), ("offside_l", (45.0, 5.0), {}, [("offside", "l2")])])
    assert res.outcome == E.OFFSIDE and res.passed == 0
    res, _ = run([("free_kick_l", (28.5, 0.0), {}, []), ("free_kick_fault_l", (29.0, 0.0), {}, [])])
    assert res.outcome == E.CAPTURED_BY_DEFENSE


def test_judge_keeps_its_verdict_and_end_message():
    j = E.EpisodeJudge()
    first = j.feed(make_look(0, "goal_l", (53.0, 0.0, 0, 0), START))
    assert j.done and j.feed(make_look(1, "play_on", (10.0, 0.0, 0, 0), START)) is first
    msg = first.end_message(7)
    assert msg == {"ev": "end", "ep": 7, "outcome": "GOAL", "pass": 1, "shot": 1, "reward": 100.0}


def test_judge_accepts_plain_dicts():
    j = E.EpisodeJudge()
    look = {"cycle": 3, "mode": "play_on", "ball": {"x": 40.0, "y": 9.8},
            "players": [{"id": "l2", "x": 40.0, "y": 10.0}], "events": []}
    assert j.feed(look) is None and j.passed


@pytest.mark.parametrize("seed", range(40))
def test_sample_placement_rules(seed):
    rng = np.random.default_rng(seed)
    p = E.sample_placement(rng)
    assert p.ball[0] == 28.5 and -20 <= p.ball[1] <= 20
    assert math.dist(p.l1, p.ball) < E.KICKABLE and p.l1[0] < p.ball[0]
    gx, gy = p.r1
    assert 47.0 <= gx <= 52.5 and abs(gy) <= 9.16
    dx, dy = p.r2
    assert 36.0 <= dx <= 52.5 and abs(dy) <= 20.16 and math.dist(p.r2, p.ball) >= 9.5
    line = offside_line([gx, dx], p.ball[0])
    assert p.offside_line == line
    k = p.receiver_cell
    assert not is_goal_cell(k) and cell_of(*p.l2) == k
    assert CELL_CENTRES[k, 0] <= line and p.l2[0] <= line  # not offside
    pts = [p.l1, p.l2, p.r1, p.r2]
    assert all(math.dist(a, b) >= 1.0 for i, a in enumerate(pts) for b in pts[i + 1:])
    moves = p.moves()
    assert moves[0][:4] == ["move", "ball", *p.ball] and {m[1] for m in moves} == {"ball", "l1", "l2", "r1", "r2"}


def test_sample_placement_is_reproducible_and_varied():
    a = [E.sample_placement(np.random.default_rng(5)) for _ in range(2)]
    assert a[0] == a[1]
    cells = {E.sample_placement(np.random.default_rng(s)).receiver_cell for s in range(200)}
    assert len(cells) > 10


MODES = ["play_on", "free_kick_l", "free_kick_r", "goal_l", "goal_kick_r", "kick_in_l", "offside_l", "drop_ball",
         "corner_kick_l", "foul_charge_l", ""]


def test_judge_fuzz_consistent_verdicts():
    """Random look streams: the judge never raises, decides within 50 cycles, and its flags and
    reward always agree with the paper's reward table."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    coord = st.floats(-60, 60, allow_nan=False)
    event = st.tuples(st.sampled_from(["kick", "catch", "goal", "out", "offside", "collision"]),
                      st.sampled_from(["l1", "l2", "r1", "r2", None]))
    frame = st.tuples(st.sampled_from(MODES), st.tuples(coord, coord),
                      st.dictionaries(st.sampled_from(["l1", "l2", "r1", "r2"]), st.tuples(coord, coord)),
                      st.lists(event, max_size=3))

    @settings(max_examples=200, deadline=None)
    @given(st.lists(frame, min_size=1, max_size=60))
    def check(frames):
        frames = frames + [("play_on", (40.0, 30.0), {}, [])] * 60
        res, i = run(frames)
        assert res is not None and res.cycles <= 50 and i <= 50
        assert res.outcome in E.OUTCOMES and res.end in E.OUTCOMES
        assert res.reward == {(0, 0): -30.0, (1, 0): 5.0, (1, 1): 100.0}[(res.passed, res.shot)]
        assert (res.outcome in (E.SHOT_SAVED, E.SHOT_MISSED)) == (res.passed == 1 and res.shot == 0)
        assert (res.outcome == E.GOAL) == (res.shot == 1)

    check()
