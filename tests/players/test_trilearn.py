"""The Trilearn-like opponents' rules (services/players/trilearn*.py): each agent gets its senses from
the server's own Simulation (fullstate, so that the positions a rule sees are the ones placed) and
the rule that decided is read from its ``decision``."""

from __future__ import annotations

import math

import pytest

from common.protocol import InitReply, PlayerCmd, Sense, decode, encode
from services.players import skills
from services.players.agent import PLAY, SETUP
from services.players.trilearn import TrilearnKnobs, am_fastest, in_penalty_area
from services.players.trilearn_defender import TrilearnDefender, strategic_position
from services.players.trilearn_goalie import FRONT, SIDE, TrilearnGoalie, rectangle_position
from services.players.world_model import norm_deg
from services.study.offline_game import ROSTER
from sim_server.params import ServerParams
from sim_server.simulation import Simulation

FAR = {"l1": (-40.0, 30.0), "l2": (-40.0, -30.0)}   # attackers out of the play


def decide(agent, where: dict[str, tuple[float, float]], ball: tuple[float, float], vel=(0.0, 0.0),
           body: float | None = None, mode: str = "play_on", phase: str = PLAY, scan: int = 0) -> PlayerCmd:
    """Place everybody (``where``: player id -> position, the rest far away), the ball with velocity
    ``vel``, set ``mode``, and let ``agent`` decide one cycle from the sense it gets, in ``phase`` (the
    setup phase at its ``scan``-th cycle)."""
    params = ServerParams({"half_time": -1, "fullstate": True})
    sim = Simulation(params, seed=1)
    for _, side, unum, role, goalie_ in ROSTER:
        sim.join(side, unum, role, goalie_)
    pos = {**FAR, "r1": (52.0, 30.0), "r2": (40.0, 30.0), **where}
    me = agent.wm.my_id
    cmds = [["move", "ball", ball[0], ball[1], 0.0, vel[0], vel[1]]]
    for pid, (x, y) in pos.items():
        face = body if (pid == me and body is not None) else math.degrees(math.atan2(ball[1] - y, ball[0] - x))
        cmds.append(["move", pid, x, y, face])
    cmds.append(["change_mode", mode])
    sim.begin_step()
    sim.trainer_cmds(cmds)
    sim.end_step()
    agent.on_joined(InitReply(True, me, sim.cycle, params.as_dict()))
    agent.phase, agent.episode, agent.scan = phase, 0, scan
    return agent.act(decode(encode(sim.sense(me)), Sense))


def goalie(**knobs) -> TrilearnGoalie:
    return TrilearnGoalie("r", 1, TrilearnKnobs(**knobs) if knobs else None)


# ---------------------------------------------------------------------------- the goalie's rectangle


@pytest.mark.parametrize("ball,expected", [
    ((28.5, 0.0), (52.5 - FRONT, 0.0)),                       # straight in front: the front edge's centre
    ((28.5, 20.0), (52.5 - FRONT, 20.0 * FRONT / 24.0)),       # the line crosses the front edge
    ((45.0, 30.0), (52.5 - 7.5 * SIDE / 30.0, SIDE)),          # beyond the side: where it crosses the side
    ((52.0, -30.0), (51.5, -SIDE)),                            # never deeper than 1 m from the goal line
])
def test_the_goalie_stands_where_the_ball_goal_line_crosses_its_rectangle(ball, expected):
    x, y = rectangle_position(*ball)
    assert x == pytest.approx(expected[0]) and y == pytest.approx(expected[1])
    mx, my = rectangle_position(-ball[0], -ball[1], goal_x=-52.5)   # the left goal: mirrored
    assert mx == pytest.approx(-expected[0]) and my == pytest.approx(-expected[1])


def test_the_rectangle_is_the_references():
    assert FRONT == pytest.approx(11.55) and SIDE == pytest.approx(10.08)


def test_the_goalie_positions_from_the_balls_current_position_and_faces_the_ball_when_there():
    g = goalie()
    decide(g, {"r1": (50.0, 0.0), "l1": (28.0, 10.0)}, ball=(28.5, 10.0))
    assert g.decision == "position" and g.target == pytest.approx(rectangle_position(28.5, 10.0))
    g = goalie()
    cmd = decide(g, {"r1": rectangle_position(28.5, 10.0), "l1": (28.0, 10.0)}, ball=(28.5, 10.0), body=0.0)
    assert g.decision == "face" and cmd.body[0] == "turn" and cmd.body[1] > 0   # the ball is to its left


def test_the_goalie_intercepts_a_loose_ball_it_wins_inside_its_area():
    g = goalie()
    decide(g, {"r1": (50.0, 0.0)}, ball=(44.0, 5.0), vel=(0.3, 0.0))
    assert g.decision == "intercept" and in_penalty_area(*g.target, 52.5)


def test_the_goalie_does_not_intercept_when_an_attacker_is_faster():
    g = goalie()
    decide(g, {"r1": (50.0, 0.0), "l2": (44.5, 5.5)}, ball=(44.0, 5.0), vel=(0.3, 0.0))
    assert g.decision == "position"


def test_the_goalie_does_not_intercept_outside_its_area_even_when_fastest():
    g = goalie()
    decide(g, {"r1": (40.0, 0.0), "r2": (10.0, 30.0)}, ball=(32.0, 0.0), vel=(0.2, 0.0))
    assert am_fastest(g.wm, 100.0, "all")          # nobody is nearer ...
    assert g.decision == "position"                 # ... but the ball is won outside the area


def test_the_goalie_catches_a_catchable_ball_and_fumbles_at_catch_probability_zero():
    g = goalie()
    cmd = decide(g, {"r1": (50.0, 0.0)}, ball=(49.3, 0.0), body=180.0)
    assert g.decision == "catch" and cmd.body[0] == "catch" and abs(cmd.body[1]) < 5.0
    g = goalie(catch_probability=0.0)
    cmd = decide(g, {"r1": (50.0, 0.0)}, ball=(49.3, 0.0), body=180.0)
    assert g.decision == "fumble" and cmd.body is None


def test_the_goalie_clears_a_kickable_ball_it_may_not_catch():
    g = goalie()
    cmd = decide(g, {"r1": (34.0, 0.0)}, ball=(33.3, 0.0), body=180.0)   # outside its area
    assert g.decision == "clear" and cmd.body[0] == "kick"


def test_the_goalie_searches_the_ball_when_its_confidence_is_low():
    g = goalie(confidence=0.95)
    g.phase = PLAY
    g.wm.cycle, g.wm.ball.seen = 20, 10            # seen 10 cycles ago: confidence 0.99**10 = 0.904
    cmd = PlayerCmd(20)
    g.play(cmd)
    assert g.decision == "search" and cmd.body[0] == "turn" and cmd.neck == pytest.approx(0.0)


def test_the_reaction_delay_holds_the_goalie_on_its_rectangle_after_a_kick():
    g = goalie(reaction_delay=2)
    decide(g, {"r1": (50.0, 0.0)}, ball=(44.0, 5.0), vel=(1.0, 0.0))
    assert g.since_kick == 0 and g.decision == "position"   # the ball has just started moving


def test_the_opponents_only_look_during_the_setup_unless_they_play_it():
    """By default a Trilearn-like player keeps its body still until "go" (Agent.setup_scan); with
    ``plays_setup`` (a what-if hook) it plays its free-kick rules from the setup's second cycle on."""
    where = {"r1": (50.0, 0.0), "r2": (45.0, 8.0), "l1": (28.0, 10.0)}
    for agent in (goalie(), TrilearnDefender("r", 2)):
        cmd = decide(agent, where, ball=(28.5, 10.0), mode="free_kick_l", phase=SETUP, scan=1)
        assert cmd.body is None and agent.decision == ""
        agent = type(agent)("r", agent.wm.unum)
        agent.plays_setup = True
        cmd = decide(agent, where, ball=(28.5, 10.0), mode="free_kick_l", phase=SETUP, scan=0)
        assert cmd.body is None, "the second placement's cycle: still only looking"
        cmd = decide(agent, where, ball=(28.5, 10.0), mode="free_kick_l", phase=SETUP, scan=1)
        assert cmd.body is not None and agent.decision == "position"
        assert agent.target == pytest.approx(rectangle_position(28.5, 10.0) if agent.goalie
                                             else strategic_position(28.5, 10.0))


# ---------------------------------------------------------------------------- the defender


def test_the_defenders_strategic_position_is_goal_side_of_the_ball_and_shifts_with_it():
    x0, y0 = strategic_position(28.5, 0.0)
    x1, y1 = strategic_position(28.5, 15.0)
    assert x0 == pytest.approx(38.4) and y0 == 0.0
    assert x1 == pytest.approx(x0) and y1 == pytest.approx(6.0)
    x, _ = strategic_position(45.0, 0.0)
    assert x == pytest.approx(47.0)                  # never nearer the ball than 2 m along x
    assert strategic_position(-28.5, -15.0, goal_x=-52.5) == pytest.approx((-38.4, -6.0))


def test_the_trilearn_shot_is_at_04_goal_widths_by_the_cycles_parity():
    assert skills.trilearn_shot_target(-52.5, 10) == pytest.approx((-52.5, 0.4 * 14.02))
    assert skills.trilearn_shot_target(52.5, 11) == pytest.approx((52.5, -0.4 * 14.02))


def test_the_defender_kicks_a_kickable_ball_at_full_speed_to_the_shot_target():
    d = TrilearnDefender("r", 2)
    cmd = decide(d, {"r2": (40.0, 0.0)}, ball=(39.5, 0.0), body=180.0)
    assert d.decision == "kick" and cmd.body[0] == "kick" and cmd.body[1] == pytest.approx(100.0)
    tx, ty = d.target
    assert tx == -52.5 and abs(ty) == pytest.approx(0.4 * 14.02)
    want = norm_deg(math.degrees(math.atan2(ty - 0.0, tx - 39.5)) - 180.0)
    assert cmd.body[2] == pytest.approx(want, abs=0.1)


def test_the_defender_intercepts_when_fastest_of_its_team_else_holds_its_position():
    d = TrilearnDefender("r", 2)
    decide(d, {"r2": (40.0, 0.0), "l2": (44.0, 0.0)}, ball=(42.0, 8.0), vel=(0.2, 0.0))
    assert d.decision == "intercept"              # an attacker nearer does not matter: its team only
    d = TrilearnDefender("r", 2)
    decide(d, {"r2": (30.0, 0.0), "r1": (44.0, 7.0)}, ball=(44.0, 8.0), vel=(0.2, 0.0))
    assert d.decision == "position" and d.target == pytest.approx(strategic_position(d.wm.ball.x, d.wm.ball.y))


def test_the_defender_turns_to_the_ball_near_its_strategic_position():
    d = TrilearnDefender("r", 2)
    sp = strategic_position(28.5, 0.0)
    decide(d, {"r2": (sp[0] + 1.0, sp[1]), "l1": (28.0, 0.0)}, ball=(28.5, 0.0), mode="free_kick_l", body=90.0)
    assert d.decision == "face"


def test_bad_knobs_are_one_line_errors():
    with pytest.raises(ValueError, match="--dash-power"):
        TrilearnKnobs(dash_power=0.0).validate()
    with pytest.raises(ValueError, match="--catch-probability"):
        TrilearnKnobs(catch_probability=1.5).validate()
