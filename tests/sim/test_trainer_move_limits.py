"""A trainer move with any finite numbers (the wire allows them) keeps everything on the pitch and
within the speed limits, and the server's next messages are built without a crash."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from sim_server.params import ServerParams
from sim_server.simulation import Simulation
from sim_server.wire import LookEncoder, SenseEncoder, packer

finite = st.floats(allow_nan=False, allow_infinity=False)
P = ServerParams({"half_time": -1})
MX, MY = P.pitch_length / 2 + P.pitch_margin, P.pitch_width / 2 + P.pitch_margin


def _sim() -> Simulation:
    sim = Simulation(P, seed=1)
    for side, unum, goalie in (("l", 1, False), ("l", 2, False), ("r", 1, True), ("r", 2, False)):
        sim.join(side, unum, goalie=goalie)
    return sim


def _step_and_encode(sim: Simulation) -> None:
    pk = packer()
    sim.begin_step()
    sim.end_step()
    SenseEncoder(pk).encode(sim, ["l1", "l2", "r1", "r2"])
    LookEncoder(pk).encode(sim)


def test_the_reported_crash_move():
    sim = _sim()
    assert sim.trainer_cmds([["move", "ball", 1e308, 0, 0, 1e308, 0]]) == []
    b = sim.world.ball
    assert b.x == MX and math.hypot(b.vx, b.vy) <= P.ball_speed_max * (1 + 1e-9)
    for _ in range(3):   # 2 of 3 tries crashed in perception.see_wire
        _step_and_encode(sim)
    assert all(math.isfinite(v) for v in (b.x, b.y, b.vx, b.vy))


@settings(max_examples=200, deadline=None)
@given(target=st.sampled_from(["ball", "l1", "r1"]), x=finite, y=finite, body=finite, vx=finite, vy=finite)
def test_any_finite_move_stays_on_the_pitch_and_under_the_speed_limit(target, x, y, body, vx, vy):
    sim = _sim()
    sim.trainer_cmds([["move", target, x, y, body, vx, vy]])
    obj = sim.world.ball if target == "ball" else sim.world.players[target]
    vmax = P.ball_speed_max if target == "ball" else P.player_speed_max
    assert -MX <= obj.x <= MX and -MY <= obj.y <= MY
    assert math.hypot(obj.vx, obj.vy) <= vmax * (1 + 1e-9)
    _step_and_encode(sim)
    for o in (sim.world.ball, *sim.world.players.values()):
        assert all(math.isfinite(v) for v in (o.x, o.y, o.vx, o.vy))
