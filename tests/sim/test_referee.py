"""Rules without the bus, driven through Simulation (commands -> step -> referee)."""

from __future__ import annotations

import math

import pytest

from common.protocol import PlayerCmd
from sim_server.params import ServerParams
from sim_server.simulation import JoinRefused, Simulation


def game(**overrides) -> Simulation:
    sim = Simulation(ServerParams({"deterministic": True, **overrides}), seed=5)
    sim.join("l", 1, "kicker")
    sim.join("l", 2, "receiver")
    sim.join("r", 1, "goalie", goalie=True)
    sim.join("r", 2, "defender")
    return sim


def place(sim: Simulation, mode: str | None = None, ball=(0.0, 0.0, 0.0, 0.0), **where) -> None:
    cmds = [["move", pid, *xy] for pid, xy in where.items()]
    cmds.append(["move", "ball", ball[0], ball[1], None, ball[2], ball[3]])
    if mode:
        cmds.append(["change_mode", mode])
    step(sim, trainer=cmds)


def step(sim: Simulation, trainer=None, **cmds) -> list[dict]:
    sim.begin_step()
    if trainer:
        assert sim.trainer_cmds(trainer) == []
    errors = []
    for pid, c in cmds.items():
        errors += sim.player_cmd(pid, PlayerCmd(cycle=sim.cycle, **c))
    sim.end_step()
    return errors


def far_away(**extra):
    where = {"l1": (-40.0, 30.0, 0.0), "l2": (-40.0, -30.0, 0.0), "r1": (50.0, 0.0, 180.0), "r2": (40.0, 30.0, 180.0)}
    where.update(extra)
    return where


def test_free_kick_goes_to_play_on_in_the_cycle_of_the_kick() -> None:
    sim = game()
    place(sim, "free_kick_l", ball=(20.5, 0.0, 0, 0), **far_away(l1=(20.0, 0.0, 0.0)))
    assert sim.referee.mode == "free_kick_l"
    step(sim)
    assert sim.referee.mode == "free_kick_l"
    t = sim.cycle
    step(sim, l1={"body": ["kick", 50, 0]})
    assert sim.referee.mode == "play_on"
    assert {"from": "referee", "cycle": t, "msg": "play_on"} in sim.sense("l2")["hear"]


def test_opponents_are_cleared_to_9_15_plus_player_size_every_cycle() -> None:
    sim = game()
    place(sim, "free_kick_l", ball=(20.5, 0.0, 0, 0), **far_away(l1=(20.0, 0.0, 0.0), r2=(21.9, 0.0, 180.0),
                                                              l2=(22.0, 1.0, 0.0)))
    r2, l2 = sim.world.players["r2"], sim.world.players["l2"]
    assert math.hypot(r2.x - 20.5, r2.y) == pytest.approx(9.45)
    assert (l2.x, l2.y) == (22.0, 1.0)  # teammates may stay
    step(sim, r2={"body": ["dash", 100]})  # walking back in (r2 faces the ball) is undone at once
    assert math.hypot(r2.x - 20.5, r2.y) == pytest.approx(9.45)


def test_goal_kick_clears_attackers_from_the_penalty_area() -> None:
    sim = game()
    place(sim, "goal_kick_r", ball=(47.0, 9.16, 0, 0), **far_away(l2=(40.0, -15.0, 0.0)))
    l2 = sim.world.players["l2"]
    assert l2.x <= 52.5 - 16.5 - 0.3 + 1e-9
    assert math.hypot(l2.x - 47.0, l2.y - 9.16) >= 9.45 - 1e-9


def test_goal_counts_and_goal_mode_waits_then_kick_off() -> None:
    sim = game(after_goal_wait=5)
    place(sim, "play_on", ball=(47.0, 0.0, 2.8, 0.0), **far_away(r1=(40.0, 20.0, 180.0)))
    events = []
    for _ in range(3):
        step(sim)
        events += sim.look()["events"]
    assert sim.referee.mode == "goal_l" and sim.referee.score == {"l": 1, "r": 0}
    assert [e["type"] for e in events] == ["goal"]
    for _ in range(6):
        step(sim)
    assert sim.referee.mode == "kick_off_r" and (sim.world.ball.x, sim.world.ball.y) == (0.0, 0.0)


def test_goal_event_names_the_scorer() -> None:
    sim = game()
    place(sim, "play_on", ball=(45.5, 0.0, 0.0, 0.0), **far_away(l1=(45.0, 0.0, 0.0), r1=(40.0, 20.0, 180.0)))
    step(sim, l1={"body": ["kick", 100, 0]})
    events = []
    for _ in range(5):
        step(sim)
        events += sim.look()["events"]
    assert {"type": "goal", "cycle": events[0]["cycle"], "by": "l1"} in events


def test_wide_shot_is_a_goal_kick_and_a_defender_touch_is_a_corner() -> None:
    sim = game()
    place(sim, "play_on", ball=(50.0, 20.0, 2.8, 0.0), **far_away(r1=(40.0, -20.0, 180.0)))
    for _ in range(3):
        step(sim)
    assert sim.referee.mode == "goal_kick_r"
    assert (sim.world.ball.x, sim.world.ball.y) == (47.0, 9.16)
    sim = game()
    place(sim, "play_on", ball=(45.5, 20.0, 0.0, 0.0), **far_away(r2=(45.0, 20.0, 0.0), r1=(40.0, -20.0, 0.0)))
    step(sim, r2={"body": ["kick", 100, 0]})
    for _ in range(4):
        step(sim)
    assert sim.referee.mode == "corner_kick_l"
    assert (sim.world.ball.x, sim.world.ball.y) == (51.5, 33.0)


def test_touch_line_gives_a_kick_in_to_the_other_team() -> None:
    sim = game()
    place(sim, "play_on", ball=(0.5, 33.0, 0.0, 0.0), **far_away(l1=(0.5, 32.5, 90.0)))
    step(sim, l1={"body": ["kick", 30, 0]})
    events = []
    for _ in range(3):
        step(sim)
        events += sim.look()["events"]
    assert sim.referee.mode == "kick_in_r"
    assert sim.world.ball.y == 34.0
    assert {"type": "out", "cycle": events[-1]["cycle"], "by": "l1"} in events


def test_offside_candidate_touching_the_ball_is_offside_then_free_kick_for_the_other_side() -> None:
    sim = game(after_offside_wait=3)
    place(sim, "free_kick_l", ball=(10.0, 0.0, 0, 0),
          **far_away(l1=(9.5, 0.0, 0.0), l2=(16.0, 0.0, 180.0), r2=(14.0, 10.0, 180.0)))
    step(sim, l1={"body": ["kick", 50, 0]})
    assert sim.referee.offside_candidates.keys() == {"l2"}
    for _ in range(10):
        b, l2 = sim.world.ball, sim.world.players["l2"]
        cmds = {"l2": {"body": ["kick", 20, 0]}} if math.hypot(b.x - l2.x, b.y - l2.y) < 1.0 else {}
        step(sim, **cmds)
        if sim.referee.mode != "play_on":
            break
    assert sim.referee.mode == "offside_l"
    for _ in range(4):
        step(sim)
    assert sim.referee.mode == "free_kick_r"
    assert sim.world.ball.x == pytest.approx(16.0)


def test_offside_candidate_failing_a_kick_near_the_ball_is_offside() -> None:
    sim = game()
    place(sim, "free_kick_l", ball=(10.0, 0.0, 0, 0),
          **far_away(l1=(9.5, 0.0, 0.0), l2=(16.0, 0.0, 180.0), r2=(14.0, 10.0, 180.0)))
    step(sim, l1={"body": ["kick", 40, 0]})
    for _ in range(10):
        b, l2 = sim.world.ball, sim.world.players["l2"]
        if 1.2 < math.hypot(b.x - l2.x, b.y - l2.y) <= 2.5:
            errs = step(sim, l2={"body": ["kick", 20, 0]})
            assert [e["command"] for e in errs] == ["kick"]
            break
        step(sim)
    assert sim.referee.mode == "offside_l"


def test_no_offside_when_the_receiver_is_level_or_when_use_offside_is_off() -> None:
    for overrides, l2_x in (({}, 13.0), ({"use_offside": False}, 16.0)):
        sim = game(**overrides)
        place(sim, "free_kick_l", ball=(10.0, 0.0, 0, 0),
              **far_away(l1=(9.5, 0.0, 0.0), l2=(l2_x, 0.0, 180.0), r2=(14.0, 10.0, 180.0)))
        step(sim, l1={"body": ["kick", 50, 0]})
        assert not sim.referee.offside_candidates


def test_goalie_catch_gives_a_free_kick_and_outside_the_area_a_catch_fault() -> None:
    sim = game()
    place(sim, "play_on", ball=(45.0, 0.0, 0, 0), **far_away(r1=(46.0, 0.0, 180.0)))
    assert step(sim, r1={"body": ["catch", 0]}) == []
    assert sim.referee.mode == "free_kick_r" and sim.world.ball.holder == "r1"
    assert any(e["type"] == "catch" and e["by"] == "r1" for e in sim.look()["events"])
    sim = game()
    place(sim, "play_on", ball=(20.0, 0.0, 0, 0), **far_away(r1=(21.0, 0.0, 180.0)))
    step(sim, r1={"body": ["catch", 0]})
    assert sim.referee.mode == "catch_fault_r"


def test_a_shot_and_a_catch_in_the_same_cycle_leave_the_goalie_its_free_kick() -> None:
    sim = game()
    place(sim, "play_on", ball=(45.0, 0.0, 0, 0), **far_away(l1=(44.5, 0.0, 0.0), r1=(46.0, 0.0, 180.0)))
    step(sim, l1={"body": ["kick", 100, 0]}, r1={"body": ["catch", 0]})
    assert sim.referee.mode == "free_kick_r" and sim.world.ball.holder == "r1"
    assert math.hypot(sim.world.ball.vx, sim.world.ball.vy) == 0.0


def test_goalie_may_move_twice_with_the_ball_in_its_free_kick() -> None:
    sim = game()
    place(sim, "play_on", ball=(45.0, 0.0, 0, 0), **far_away(r1=(46.0, 0.0, 180.0)))
    step(sim, r1={"body": ["catch", 0]})
    assert step(sim, r1={"body": ["move", 44.0, 5.0]}) == []
    assert step(sim, r1={"body": ["move", 30.0, 5.0]}) == []  # clamped into the area
    assert sim.world.players["r1"].x == pytest.approx(36.0)
    errs = step(sim, r1={"body": ["move", 44.0, 5.0]})
    assert [e["reason"] for e in errs] == ["too_many_moves"]


def test_kick_not_taken_in_100_cycles_is_a_drop_ball_then_play_on() -> None:
    sim = game()
    place(sim, "free_kick_l", ball=(45.0, 0.0, 0, 0), **far_away())
    for _ in range(99):  # 100 cycles in free_kick_l, counting the one the trainer set it in
        step(sim)
    assert sim.referee.mode == "free_kick_l"
    step(sim)
    assert sim.referee.mode == "play_on"
    assert sim.world.ball.x == pytest.approx(52.5 - 16.5)  # moved out of the penalty area
    msgs = [h["msg"] for h in sim.sense("l1")["hear"]]
    assert msgs == ["drop_ball", "play_on"]


def test_indirect_free_kick_goal_does_not_count() -> None:
    sim = game()
    place(sim, "indirect_free_kick_l", ball=(45.5, 0.0, 0, 0), **far_away(l1=(45.0, 0.0, 0.0),
                                                                       r1=(40.0, 20.0, 180.0)))
    step(sim, l1={"body": ["kick", 100, 0]})
    for _ in range(5):
        step(sim)
    assert sim.referee.score == {"l": 0, "r": 0}
    assert sim.referee.mode == "goal_kick_r"


def test_free_kick_fault_when_the_taker_dashes_and_kicks_again() -> None:
    sim = game()
    place(sim, "free_kick_l", ball=(0.5, 0.0, 0, 0), **far_away(l1=(0.0, 0.0, 0.0)))
    step(sim, l1={"body": ["kick", 10, 0]})
    assert sim.referee.mode == "play_on"
    step(sim, l1={"body": ["dash", 60]})
    for _ in range(3):
        if sim.referee.mode != "play_on":
            break
        b, l1 = sim.world.ball, sim.world.players["l1"]
        if math.hypot(b.x - l1.x, b.y - l1.y) <= 1.085:
            step(sim, l1={"body": ["kick", 10, 0]})
        else:
            step(sim, l1={"body": ["dash", 30]})
    assert sim.referee.mode == "free_kick_fault_l"


def test_time_runs_out_unless_half_time_is_negative() -> None:
    sim = game(half_time=1, nr_normal_halfs=2)  # 10 cycles a half
    place(sim, "play_on", **far_away())
    for _ in range(25):
        step(sim)
    assert sim.referee.mode == "time_over"
    sim = game(half_time=-1, drop_ball_time=0)
    place(sim, "play_on", **far_away())
    for _ in range(300):
        step(sim)
    assert sim.referee.mode == "play_on"


def test_moves_and_kicks_refused_by_mode() -> None:
    sim = game()
    assert step(sim, l1={"body": ["move", -10.0, 0.0]}) == []  # before_kick_off
    assert (sim.world.players["l1"].x, sim.world.players["l1"].y) == (-10.0, 0.0)
    place(sim, "play_on", **far_away())
    errs = step(sim, l1={"body": ["move", 0.0, 0.0]})
    assert [e["command"] for e in errs] == ["move"]
    place(sim, "goal_l", ball=(-40.0, 30.5, 0, 0), **far_away())
    errs = step(sim, l1={"body": ["kick", 10, 0]})
    assert "goal_l" in errs[0]["reason"]


def test_join_rules() -> None:
    sim = game()
    with pytest.raises(JoinRefused, match="goalie"):
        sim.join("r", 3, goalie=True)
    with pytest.raises(JoinRefused):
        sim.join("l", 12)
    before = sim.world.players["l1"]
    assert sim.join("l", 1, "kicker") is before  # a rejoin continues


def test_back_pass_caught_by_the_goalie_is_called_and_gives_an_indirect_free_kick() -> None:
    sim = game(after_fault_wait=2)
    place(sim, "play_on", ball=(44.5, 0.0, 0, 0), **far_away(r2=(44.0, 0.0, 0.0), r1=(47.0, 0.0, 180.0)))
    step(sim, r2={"body": ["kick", 40, 0]})
    for _ in range(3):
        b, g = sim.world.ball, sim.world.players["r1"]
        if math.hypot(b.x - g.x, b.y - g.y) < 1.2:
            break
        step(sim)
    step(sim, r1={"body": ["catch", 0]})
    assert sim.referee.mode == "back_pass_r"
    for _ in range(3):
        step(sim)
    assert sim.referee.mode == "indirect_free_kick_l"
    assert sim.world.ball.x <= 52.5 - 5.5  # out of the goal area


def test_catch_ban_and_mode_refusals_are_errors() -> None:
    sim = game()
    place(sim, "play_on", ball=(30.0, 0.0, 0, 0), **far_away(r1=(46.0, 0.0, 180.0)))
    assert step(sim, r1={"body": ["catch", 0]}) == []  # a miss is no error, but starts the ban
    errs = step(sim, r1={"body": ["catch", 0]})
    assert "catch ban" in errs[0]["reason"]
    place(sim, "free_kick_l", **far_away())
    errs = step(sim, r1={"body": ["catch", 0]})
    assert "free_kick_l" in errs[0]["reason"]


def test_trainer_recover_restores_stamina() -> None:
    sim = game()
    place(sim, "play_on", **far_away())
    for _ in range(5):
        step(sim, l1={"body": ["dash", 100]})
    assert sim.world.players["l1"].stamina < 8000
    step(sim, trainer=[["recover"]])
    assert sim.world.players["l1"].stamina == 8000
