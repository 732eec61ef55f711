"""A short real game written as a ``--record`` game log: the server's own Simulation and
GameRecorder, four joined players, a free kick that the kicker shoots (kick events, mode changes)."""

from __future__ import annotations

from pathlib import Path

from common.protocol import PlayerCmd
from sim_server.params import ServerParams
from sim_server.record import GameRecorder
from sim_server.simulation import Simulation
from sim_server.wire import LookEncoder, packer

ROSTER = (("l", 1, "kicker", False), ("l", 2, "receiver", False), ("r", 1, "goalie", True), ("r", 2, "defender", False))


def write_game_log(path: Path, cycles: int = 60, run: str = "small") -> Path:
    params = ServerParams({"half_time": -1})
    sim = Simulation(params, seed=3)
    for side, unum, role, goalie in ROSTER:
        sim.join(side, unum, role, goalie)
    rec = GameRecorder(path, run, params)
    encode_look = LookEncoder(packer()).encode
    for _ in range(cycles):
        rec.write(encode_look(sim))
        sim.begin_step()
        t = sim.cycle
        if t % 30 == 1:   # a free kick: ball and players placed, the kicker beside the ball
            sim.trainer_cmds([["move", "ball", 36.0, 4.0, 0.0, 0.0, 0.0], ["move", "l1", 35.4, 4.0, 0.0],
                              ["move", "l2", 42.0, -6.0, 0.0], ["move", "r1", 50.0, 0.0, 180.0],
                              ["move", "r2", 44.0, 2.0, 180.0], ["change_mode", "free_kick_l"]])
        elif t % 30 == 3:
            sim.player_cmd("l1", PlayerCmd(t, ["kick", 100.0, 0.0]))
        else:
            sim.player_cmd("l2", PlayerCmd(t, ["dash", 60.0, 0.0], neck=20.0))
        sim.end_step()
    rec.close()
    return path
