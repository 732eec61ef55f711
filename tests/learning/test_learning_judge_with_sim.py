"""The judge on looks from the real simulation core (sim_server.simulation, no bus)."""

import math

import numpy as np

import sim_server.params as params_mod
import sim_server.simulation as sim_mod
from common.protocol import Look, PlayerCmd  # noqa: E402
from services.trainer.episode import GOAL, OUT_OF_BOUNDS, EpisodeJudge, sample_placement  # noqa: E402


def play(placement, target, extra_moves=()):
    sim = sim_mod.Simulation(params_mod.ServerParams(), seed=1)
    for side, unum, goalie in (("l", 1, False), ("l", 2, False), ("r", 1, True), ("r", 2, False)):
        sim.join(side, unum, goalie=goalie)
    sim.begin_step()
    sim.trainer_cmds([*placement.moves(), *extra_moves, ["change_mode", "free_kick_l"]])
    sim.end_step()
    judge = EpisodeJudge()
    res = judge.feed(Look.from_wire(sim.look()))
    bx, by = placement.ball
    t = 0
    while res is None:
        sim.begin_step()
        if t == 0:
            d = math.degrees(math.atan2(target[1] - by, target[0] - bx))
            assert sim.player_cmd("l1", PlayerCmd(cycle=sim.cycle, body=["kick", 100, d])) == []
        sim.end_step()
        t += 1
        res = judge.feed(Look.from_wire(sim.look()))
    return res


def test_placement_is_what_the_simulation_shows():
    p = sample_placement(np.random.default_rng(3))
    sim = sim_mod.Simulation(params_mod.ServerParams(), seed=1)
    for side, unum, goalie in (("l", 1, False), ("l", 2, False), ("r", 1, True), ("r", 2, False)):
        sim.join(side, unum, goalie=goalie)
    sim.begin_step()
    sim.trainer_cmds([*p.moves(), ["change_mode", "free_kick_l"]])
    sim.end_step()
    sim.step()  # a cycle in free_kick_l: nobody is teleported away from the ball
    pos = {d["id"]: (d["x"], d["y"]) for d in sim.look()["players"]}
    for pid in ("l1", "l2", "r1", "r2"):
        assert math.dist(pos[pid], getattr(p, pid)) < 1e-6


def test_direct_shot_into_empty_goal_and_kick_out():
    p = sample_placement(np.random.default_rng(0))
    away = [["move", "r1", 50.0, 30.0, 0.0], ["move", "r2", 40.0, -30.0, 0.0], ["move", "l2", 33.0, -30.0, 0.0]]
    res = play(p, (55.0, 0.0), away)
    assert res.outcome == GOAL and res.direct and res.reward == 100.0
    res = play(p, (p.ball[0] + 3.0, 40.0), away)  # over the touch line
    assert res.outcome == OUT_OF_BOUNDS and res.reward == -30.0
