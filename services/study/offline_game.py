"""A training game in one process, without the bus: the real trainer and the four real agents on the
server's own Simulation, every message packed and unpacked with the wire codecs as over zenoh.

This is a development tool, not a way to run the study (a run is separate processes over zenoh:
``freekick train``).  It gives two things the bus cannot:

* **a deterministic game**: no arrival order, no wall-clock joins, so a digest of every command the
  agents and the trainer send tells whether a change of their code changed their behaviour
  (``tests/study/test_offline_game.py``);
* **each role's Python cost per cycle, hot** (decode + decide + encode, no zenoh), which
  ``benchmarks/agents.py`` prints.

One cycle is the server's lockstep in the order the server applies it: the senses and the look of
cycle t are packed (SenseEncoder, LookEncoder) and decoded by each role, each answers, the cmd bytes
are decoded as the server decodes them, the trainer's are applied first, then the players' in join
order, and the world steps.  The learners' reports go straight to the trainer's ``on_report``.
"""

from __future__ import annotations

import hashlib
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgpack

from common.protocol import InitReply, Look, Sense, TrainerCmd, decode, encode, unpack_map
from services.players.defender import Defender
from services.players.goalie import Goalie
from services.players.kicker import Kicker
from services.players.receiver import Receiver
from services.players.trilearn import TrilearnKnobs
from services.players.trilearn_defender import TrilearnDefender
from services.players.trilearn_goalie import TrilearnGoalie
from services.run_config import DEFAULT_STRENGTH, RunConfig
from services.trainer.trainer import COLUMNS, Trainer, TrainerConfig
from sim_server.params import ServerParams
from sim_server.simulation import Simulation
from sim_server.wire import LookEncoder, SenseEncoder, decode_player_cmd, decode_trainer_cmd

#: the run's players in the launcher's join order: (player id, side, unum, role, goalie)
ROSTER = (("l1", "l", 1, "kicker", False), ("l2", "l", 2, "receiver", False),
          ("r2", "r", 2, "defender", False), ("r1", "r", 1, "goalie", True))
#: the episode log's columns a digest covers: all up to ``run`` (the later ones, the learners' policy
#: concentration, are logging only and follow from the logged weights)
DIGEST_COLUMNS = COLUMNS[:COLUMNS.index("run") + 1]
ROLES = ("trainer", "kicker", "receiver", "defender", "goalie")


@dataclass
class GameResult:
    cycles: int
    episodes: int
    digest: str                                  # sha256 of every cmd sent, in order, and of the log
    seconds: dict[str, float] = field(default_factory=dict)   # per role: decode + act + encode
    rows: list[str] = field(default_factory=list)              # episodes.csv lines (without the header)


def make_agents(experiment: int, seed: int, trial: int, strength: dict[str, float] | None = None,
                opponents: str = "trilearn", knobs: dict[str, TrilearnKnobs] | None = None) -> dict[str, Any]:
    """The four players of a run, as the launcher starts them for ``opponents`` ("trilearn" or
    "planner"); ``strength`` overrides services.run_config.DEFAULT_STRENGTH per role (planner),
    ``knobs`` the trilearn opponents' defaults per role."""
    learners = {"l1": Kicker("l", 1, experiment=experiment, seed=seed, trial=trial)}
    if opponents == "planner":
        s = {**DEFAULT_STRENGTH, **(strength or {})}
        return {**learners, "l2": Receiver("l", 2, experiment=experiment, seed=seed, trial=trial, shot="farthest"),
                "r2": Defender("r", 2, s["defender"]), "r1": Goalie("r", 1, s["goalie"])}
    if opponents != "trilearn":
        raise ValueError(f"unknown opponents {opponents!r}: trilearn or planner")
    k = knobs or {}
    return {**learners, "l2": Receiver("l", 2, experiment=experiment, seed=seed, trial=trial),
            "r2": TrilearnDefender("r", 2, k.get("defender"), seed=seed, trial=trial),
            "r1": TrilearnGoalie("r", 1, k.get("goalie"), seed=seed, trial=trial)}


def play_game(episodes: int = 30, experiment: int = 1, seed: int = 0, trial: int = 0, fullstate: bool = False,
              server_seed: int = 7, max_cycles: int = 200_000, out: Path | None = None,
              strength: dict[str, float] | None = None, opponents: str = "trilearn",
              knobs: dict[str, TrilearnKnobs] | None = None,
              clock: Callable[[], float] = time.perf_counter,
              adapt: Callable[[dict[str, Any]], None] | None = None,
              exact: frozenset[str] = frozenset(), setup_cycles: int = 2,
              observe: Callable[[Simulation], None] | None = None) -> GameResult:
    """Play ``episodes`` episodes of ``experiment`` in this process against ``opponents`` (see
    :func:`make_agents`); see the module docstring.

    ``setup_cycles`` is the trainer's (``freekick train --setup-cycles``).  Three hooks, for checks that
    are not settings of a run (benchmarks/opponent_checks.py):

    * ``adapt(agents)`` may change or replace the players (player id -> agent) before they join;
    * the players in ``exact`` get the exact state in every sense as well (the ``full`` part that the
      server's ``fullstate`` option gives every player), so their world model is the truth;
    * ``observe(sim)`` reads the server's state after every cycle (it must not change it)."""
    values: dict[str, Any] = {"half_time": -1}
    if fullstate:
        values["fullstate"] = True
    params = ServerParams(values)
    sim = Simulation(params, seed=server_seed)
    agents = make_agents(experiment, seed, trial, strength, opponents, knobs)
    if adapt is not None:
        adapt(agents)
    if not exact <= set(agents):
        raise ValueError(f"exact: unknown players {sorted(exact - set(agents))}")
    server_params = params.as_dict()
    for pid, side, unum, role, goalie in ROSTER:
        sim.join(side, unum, role, goalie)
        agents[pid].on_joined(InitReply(ok=True, id=pid, cycle=sim.cycle, server_params=server_params))
    pids = [r[0] for r in ROSTER]
    role_of = {r[0]: r[3] for r in ROSTER}
    with tempfile.TemporaryDirectory() as tmp:
        out_dir = Path(out) if out is not None else Path(tmp)
        trainer = Trainer(TrainerConfig(RunConfig(experiment=experiment, episodes=episodes, trial=trial, seed=seed),
                                        out=out_dir, run_id="offline", progress=0, setup_cycles=setup_cycles))
        for pid in ("l1", "l2"):
            agents[pid].report_fn = (lambda p: lambda msg: trainer.on_report(p, unpack_map(encode(msg))))(pid)
        packer = msgpack.Packer(use_bin_type=True)
        encode_senses, encode_look = SenseEncoder(packer).encode, LookEncoder(packer).encode
        h = hashlib.sha256()
        spent = dict.fromkeys(ROLES, 0.0)
        cycles = 0
        while trainer.state != Trainer.DONE and cycles < max_cycles:
            senses, look = encode_senses(sim, pids), encode_look(sim)
            if exact:
                senses = [_with_full(sim, data) if pid in exact else data for pid, data in zip(pids, senses, strict=True)]
            sim.begin_step()   # where the server calls it: after the puts
            t0 = clock()
            lk = decode(look, Look)
            tcmd = encode(TrainerCmd(lk.cycle, trainer.on_look(lk)))
            t1 = clock()
            spent["trainer"] += t1 - t0
            h.update(tcmd)
            cmds = []
            for pid, data in zip(pids, senses, strict=True):
                agent = agents[pid]
                t0 = clock()
                raw = encode(agent.act(decode(data, Sense)))
                t1 = clock()
                spent[role_of[pid]] += t1 - t0
                h.update(raw)
                cmds.append(raw)
            tc = decode_trainer_cmd(tcmd)
            if tc.cmds:
                sim.trainer_cmds(tc.cmds)
            for pid, raw in zip(pids, cmds, strict=True):
                sim.player_cmd(pid, decode_player_cmd(raw))
            sim.end_step()
            if observe is not None:
                observe(sim)
            cycles += 1
        log = (out_dir / "episodes.csv").read_text().splitlines()[1:]
        for line in log:   # the game's columns: the policy-concentration ones follow from the weights
            h.update(",".join(line.split(",")[:len(DIGEST_COLUMNS)]).encode())
    return GameResult(cycles=cycles, episodes=len(log), digest=h.hexdigest(), seconds=spent, rows=log)


def _with_full(sim: Simulation, data: bytes) -> bytes:
    """A sense payload with the exact state added (no noise drawn: the game's draws are unchanged)."""
    msg = msgpack.unpackb(data, raw=False)
    msg["full"] = {"ball": sim.perception.ball_state(sim.world), "players": sim.players_wire()}
    return msgpack.packb(msg, use_bin_type=True)


def received_payloads(episodes: int, experiment: int = 1, seed: int = 0,
                      fullstate: bool = False) -> dict[type, list[bytes]]:
    """The sense and look payloads of an in-process game, as the roles receive them, in decoding order
    (benchmarks/decode.py times the codec on them; tests/common/test_layout.py checks its fast path)."""
    global decode
    seen: dict[type, list[bytes]] = {Sense: [], Look: []}
    plain = decode

    def keep(data: bytes, kind: type):
        if kind in seen:
            seen[kind].append(data)
        return plain(data, kind)

    decode = keep   # play_game decodes through this module's name
    try:
        play_game(episodes=episodes, experiment=experiment, seed=seed, fullstate=fullstate)
    finally:
        decode = plain
    return seen
