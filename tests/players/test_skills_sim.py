"""Skills and the world model against the real simulation code (sim_server.simulation, with its
noise), without the bus: the agent sees only its own sense messages, exactly as in a run."""

from __future__ import annotations

import math

import pytest

from common.geometry import PITCH
from common.protocol import InitReply, PlayerCmd, Sense, decode, encode
from services.players import skills
from services.players.world_model import WorldModel, merged_params
from sim_server.params import ServerParams
from sim_server.simulation import Simulation


def world(seed: int, ball=(0.0, 0.0), me=(-0.5, 0.0), body=0.0, mode="play_on"):
    params = ServerParams({"half_time": -1})
    sim = Simulation(params, seed=seed)
    sim.join("l", 1, "kicker")
    sim.begin_step()
    sim.trainer_cmds([["move", "ball", ball[0], ball[1], 0.0, 0.0, 0.0], ["move", "l1", me[0], me[1], body],
                      ["change_mode", mode]])
    sim.end_step()
    wm = WorldModel("l", 1)
    wm.params = merged_params(InitReply(True, "l1", 0, params.as_dict()).server_params)
    return sim, wm


def step(sim, wm, cmd_fn):
    sense = decode(encode(sim.sense("l1")), Sense)
    wm.update(sense)
    body = cmd_fn(wm) if cmd_fn else None
    # the head follows the ball as the agents' head control does (normal view: every other cycle)
    neck = skills.look_at(wm, wm.ball.x, wm.ball.y) if wm.ball.known() else skills.look_around(wm, wm.cycle)[0]
    cmd = PlayerCmd(wm.cycle, body=body, neck=neck)
    sim.begin_step()
    sim.player_cmd("l1", cmd)
    sim.end_step()
    return cmd


@pytest.mark.parametrize("seed,target", [(1, (15.0, 0.0)), (2, (12.0, 8.0)), (3, (20.0, -6.0)), (4, (8.0, -8.0))])
def test_a_pass_stops_near_its_target_in_the_real_physics(seed, target):
    sim, wm = world(seed)
    state = {"final": False}

    def kick(wm):
        if state["final"] or not wm.kickable():
            return None
        cmd, state["final"] = skills.plan_kick(wm, *target, end_speed=0.0)
        return cmd

    for _ in range(4):
        step(sim, wm, kick)
    assert state["final"]
    for _ in range(80):
        step(sim, wm, None)
    b = sim.world.ball
    # kick noise (kick_rand 0.1) and ball noise (ball_rand 0.05) spread the end point
    assert math.hypot(b.x - target[0], b.y - target[1]) < 0.15 * math.hypot(*target) + 1.0


def test_run_to_gets_there_and_intercept_reaches_a_rolling_ball():
    sim, wm = world(5, ball=(20.0, 20.0), me=(0.0, 0.0), body=180.0)
    arrived = None
    for n in range(40):
        step(sim, wm, lambda wm: skills.run_to(wm, 10.0, 5.0, tolerance=0.5))
        pl = sim.world.players["l1"]
        if math.hypot(pl.x - 10.0, pl.y - 5.0) <= 1.0:
            arrived = n
            break
    assert arrived is not None and arrived < 20   # 11 m with a turn round first
    sim, wm = world(6, ball=(0.0, 10.0), me=(10.0, 0.0), body=135.0)
    sim.world.ball.vx, sim.world.ball.vy = 2.0, -0.3
    while not (wm.ball.known() and wm.ball_age() == 0):   # a first sighting (every other cycle)
        step(sim, wm, None)
    got = None
    for n in range(40):
        step(sim, wm, lambda wm: skills.intercept(wm))
        pl, b = sim.world.players["l1"], sim.world.ball
        if math.hypot(pl.x - b.x, pl.y - b.y) <= PITCH.kickable:
            got = n
            break
    # the ball starts twice as fast as a player can run: it is caught once it has slowed down
    assert got is not None and got <= 18, got


def test_shot_from_the_penalty_spot_goes_in_with_nobody_there():
    sim, wm = world(7, ball=(41.5, 0.0), me=(41.0, 0.0), body=0.0)
    step(sim, wm, lambda wm: skills.shoot(wm, 55.0, 4.5))
    for _ in range(20):
        step(sim, wm, None)
    assert sim.referee.score["l"] == 1 or sim.referee.mode.startswith("goal_l")
