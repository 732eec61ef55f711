"""Golden equivalence: the Simulation's outputs over a scripted game, byte for byte, against digests
recorded with the code before the speed work (commit e704f38).

The script plays a busy game with the world's exact state (players chase the ball, turn, dash, kick at
the goal, turn their necks, change their view, say things; the goalie catches; the trainer moves the
ball and restarts every 120 cycles), once with noise (seeded) and once ``deterministic``.  Every
sense, look and refusal is packed with msgpack and hashed, so any change of a float's last bit, of
the random stream, of a key order or of a referee decision shows.  A legitimate change of behaviour
must record new digests (``python -m tests.sim.test_golden`` prints them) and say why.
"""

from __future__ import annotations

import hashlib
import math

import msgpack
import pytest

from common.protocol import PlayerCmd
from sim_server.params import ServerParams
from sim_server.simulation import Simulation
from sim_server.wire import LookEncoder, SenseEncoder
from tests.stand_in import StandInSession

PLAYERS = (("l", 1, "kicker", False), ("l", 2, "receiver", False), ("r", 1, "goalie", True),
           ("r", 2, "defender", False))
CYCLES = 600

GOLDEN = {
    "noisy": "275f8d30f95a3b8291776c6081d15ed973e8a682cbececf45347a37bc4c33e3a",
    "deterministic": "4c745f9f87a3ea4a382e2e33b046fa628f5ccc0ec4b5c762fb6601500c45d837",
    "noisy_fullstate": "b802dbbe3edad42db8b328a267189eb9be9368003bc34927d1a849fc9d10b54c",
}


def _policy(sim: Simulation, pid: str, t: int) -> PlayerCmd:
    w = sim.world
    pl, b = w.players[pid], w.ball
    dx, dy = b.x - pl.x, b.y - pl.y
    d = math.hypot(dx, dy)
    to_ball = math.degrees(math.atan2(dy, dx)) - pl.body
    to_ball = (to_ball + 180.0) % 360.0 - 180.0
    goal_x = 52.5 if pl.side == "l" else -52.5
    neck = 20.0 if t % 7 == 0 else (-20.0 if t % 7 == 3 else None)
    view = ("narrow", "normal", "wide")[(t // 50 + pl.unum) % 3] if t % 50 == pl.unum else None
    say = f"{pid} at {t}" if t % 13 == pl.unum else None
    if pl.goalie and d < 1.5 and t % 3 == 0:
        body = ["catch", to_ball]
    elif d <= 1.0:
        to_goal = math.degrees(math.atan2(-pl.y, goal_x - pl.x)) - pl.body
        body = ["kick", 60.0 + (t % 5) * 10.0, (to_goal + 180.0) % 360.0 - 180.0]
    elif abs(to_ball) > 15.0:
        body = ["turn", to_ball]
    elif t % 17 == 0:
        body = ["dash", 60.0, 45.0 if pl.unum == 1 else -90.0]
    else:
        body = ["dash", 100.0, 0.0]
    if t % 97 == 5 and pid == "l2":
        body = ["move", 1.0, 2.0]  # refused outside before_kick_off / goals
    return PlayerCmd(t, body, neck, view, say)


def _trainer(t: int) -> list[list]:
    if t == 0:
        return [["move", "l1", -10.0, 0.0, 0.0], ["move", "l2", -5.0, 8.0, 0.0], ["move", "r1", 48.0, 0.0, 180.0],
                ["move", "r2", 10.0, -3.0, 180.0], ["move", "ball", -9.0, 0.5], ["change_mode", "play_on"]]
    if t % 120 == 0:
        x = -20.0 + (t // 120) * 7.0
        return [["move", "ball", x, (t % 240) / 40.0 - 3.0], ["change_mode", "free_kick_l" if t % 240 else
                                                               "indirect_free_kick_r"], ["say", f"t{t}"]]
    if t % 150 == 75:
        return [["recover"]]
    return []


def _sim(mode: str) -> Simulation:
    values = {"half_time": -1}
    if mode == "deterministic":
        values["deterministic"] = True
    if mode.endswith("fullstate"):
        values["fullstate"] = True
    sim = Simulation(ServerParams(values), seed=11)
    for side, unum, role, goalie in PLAYERS:
        sim.join(side, unum, role, goalie)
    return sim


def _step(sim: Simulation, pids: list[str], t: int) -> list:
    sim.begin_step()
    out = [sim.trainer_cmds(_trainer(t))]
    for pid in pids:
        out.append(sim.player_cmd(pid, _policy(sim, pid, t)))
    sim.end_step()
    return out


def play(mode: str, cycles: int = CYCLES) -> str:
    sim = _sim(mode)
    pids = [f"{s}{u}" for s, u, _, _ in PLAYERS]
    h = hashlib.sha256()
    packer = msgpack.Packer(use_bin_type=True)
    pack = packer.pack
    encode_look = LookEncoder(packer).encode
    for t in range(cycles):
        assert sim.cycle == t
        for refusals in _step(sim, pids, t):
            h.update(pack(refusals))
        for msg in sim.senses(pids):
            h.update(pack(msg))
        h.update(pack(sim.sense(pids[t % 4])))
        look = pack(sim.look())
        assert encode_look(sim) == look, t  # the server's fast path gives the same bytes
        h.update(look)
    return h.hexdigest()


@pytest.mark.parametrize("mode", sorted(GOLDEN))
def test_sense_encoder_gives_the_packed_senses(mode: str) -> None:
    """Two games in step, one built as dicts and packed, one through the server's SenseEncoder."""
    a, b = _sim(mode), _sim(mode)
    pids = [f"{s}{u}" for s, u, _, _ in PLAYERS]
    packer = msgpack.Packer(use_bin_type=True)
    encode = SenseEncoder(packer).encode
    for t in range(CYCLES):
        assert _step(a, pids, t) == _step(b, pids, t)
        order = pids if t % 2 else pids[::-1]
        assert encode(b, order) == [packer.pack(m) for m in a.senses(order)], t
    a.world.players["l1"].stamina = 7000  # ints where the physics keeps floats: the Packer's bytes
    b.world.players["l1"].stamina = 7000
    assert encode(b, pids) == [packer.pack(m) for m in a.senses(pids)]


@pytest.mark.parametrize("mode", sorted(GOLDEN))
def test_game_is_byte_identical_to_the_recorded_one(mode: str) -> None:
    assert play(mode) == GOLDEN[mode]



def test_look_encoder_falls_back_to_the_packer_for_ints_and_odd_values() -> None:
    sim = Simulation(ServerParams({"half_time": -1}), seed=1)
    sim.join("l", 1, "kicker")
    sim.join("r", 2, "", goalie=True)
    packer = msgpack.Packer(use_bin_type=True)
    enc = LookEncoder(packer)
    assert enc.encode(sim) == packer.pack(sim.look())
    sim.world.players["l1"].x = 3  # an int where the physics keeps floats
    sim.world.ball.vy = 2
    sim.world.players["r2"].role = "keeper"
    sim.world.players["r2"].neck = float("nan")
    sim._players_wire = None  # the look's player list is cached per cycle; the encoder reads the world
    assert enc.encode(sim) == packer.pack(sim.look())
    for side in "lr":  # 22 players: more than 15, a 16-bit array header
        for unum in range(1, 12):
            sim.join(side, unum)
    assert enc.encode(sim) == packer.pack(sim.look())


# ---- the same through the server's lockstep (a stand-in zenoh session records every put) --------
_Session = StandInSession


SERVER_GOLDEN = {  # recorded with commit e704f38's server
    "noisy": "6dcd873a28ec60394604a041424b52643ecfe491ce57562b03ec7c45d4f04a73",
    "deterministic": "0cc0a69bb8feb0fd22bf1d87f62d4e7e349193e770798670fbab6953dfb93394",
}


def play_server(mode: str, cycles: int = 400) -> str:
    """The scripted game through SimServer's callbacks: cmds arrive in a rotating order (the trainer's
    among them), every sense, look and error put is hashed with its key (a cycle's puts sorted)."""
    from common.protocol import InitRequest
    from sim_server.server import TRAINER, SimServer
    from sim_server.wire import decode_player_cmd, decode_trainer_cmd

    values = {"half_time": -1, "deterministic": mode == "deterministic"}
    session = _Session()
    srv = SimServer(session, "golden", ServerParams(values), seed=11)
    with srv.sim_lock, srv.lock:
        assert srv._join(InitRequest(protocol=1, client="trainer")).ok
        for side, unum, role, goalie in PLAYERS:
            assert srv._join(InitRequest(protocol=1, client="player", side=side, unum=unum, role=role,
                                         goalie=goalie)).ok
        srv.alive.update([TRAINER, *(f"{s}{u}" for s, u, _, _ in PLAYERS)])
        srv._running = True
    with srv.sim_lock:
        srv._publish()
    ids = [TRAINER, *(f"{s}{u}" for s, u, _, _ in PLAYERS)]
    h = hashlib.sha256()
    pack = msgpack.packb
    for t in range(cycles):
        assert srv.cycle == t
        for key, data in sorted(session.log):  # the order of a cycle's puts is not the game's
            h.update(key.encode())
            h.update(data)
        session.log.clear()
        sim = srv.sim
        payloads = {pid: pack({"cycle": t, "cmds": _trainer(t)}) if pid == TRAINER else
                    pack({k: v for k, v in vars_of(_policy(sim, pid, t)).items() if v is not None})
                    for pid in ids}
        k = t % len(ids)
        for pid in ids[k:] + ids[:k]:
            if pid == TRAINER:
                srv._store(pid, decode_trainer_cmd(payloads[pid]))
            else:
                srv._store(pid, decode_player_cmd(payloads[pid]))
    srv.close()
    return h.hexdigest()


def vars_of(cmd: PlayerCmd) -> dict:
    return {"cycle": cmd.cycle, "body": cmd.body, "neck": cmd.neck, "view": cmd.view, "say": cmd.say}


@pytest.mark.parametrize("mode", sorted(SERVER_GOLDEN))
def test_server_lockstep_puts_are_byte_identical_to_the_recorded_ones(mode: str) -> None:
    assert play_server(mode) == SERVER_GOLDEN[mode]


if __name__ == "__main__":
    for m in sorted(GOLDEN):
        print(f'    "{m}": "{play(m)}",')
    for m in sorted(SERVER_GOLDEN):
        print(f'    server "{m}": "{play_server(m)}",')
