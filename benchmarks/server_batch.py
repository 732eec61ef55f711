"""The server's per-game Python in a batched cycle, in process, and a digest of every byte it sends.

    python benchmarks/server_batch.py [--games 20] [--cycles 1500] [--repeat 3] [--seed 2011]

A ``--games N`` server's CPU per game-cycle is its Python (this) plus zenoh's per-message part
(docs/benchmarks.md, "The cost model").  This measures the first without the bus:

1. it plays N single games (seeds ``--seed`` + k) with the real trainer and agents
   (services/study/offline_game.py's), the roster in the server's canonical order, and records every
   cycle's trainer and player cmd bytes, packed as the batch clients pack them;
2. it replays the recorded cmds through the batch server's own code (sim_server.batch: BatchSim, the
   batch transport's sense/look encoders and cmd decoders) ``--repeat`` times, and prints the CPU
   time of each phase per game-cycle (the thread's CPU clock, best of the repeats).

The digest is the sha256 of every sense, look and error payload of the replay: a change of the
server's code that keeps the games the same byte for byte keeps it (compare two checkouts with
the same arguments).  Recording is the slow part (the agents' Python: about 1 s per 1,000 game-cycles).
"""

from __future__ import annotations

import hashlib
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import msgpack

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from common.batch import pack_batch  # noqa: E402
from common.keys import Keys  # noqa: E402
from common.protocol import InitReply, Look, Sense, TrainerCmd, decode, encode, unpack_map  # noqa: E402
from common.runtime import ArgumentParser, UsageError, print_error  # noqa: E402
from services.run_config import RunConfig  # noqa: E402
from services.study.offline_game import ROSTER, make_agents  # noqa: E402
from services.trainer.trainer import Trainer, TrainerConfig  # noqa: E402
from sim_server.batch import BatchSim, batch_transport  # noqa: E402
from sim_server.params import ServerParams  # noqa: E402
from sim_server.simulation import Simulation  # noqa: E402
from sim_server.wire import LookEncoder, SenseEncoder, decode_player_cmd, decode_trainer_cmd, packer  # noqa: E402

PLAYERS = sorted(r[0] for r in ROSTER)   # the server's canonical order (SimServer._begin)
PHASES = ("senses", "look", "begin_step", "decode", "cmds", "end_step")


def _params() -> ServerParams:
    return ServerParams({"half_time": -1})   # as the training launcher runs the server


@dataclass
class Recording:
    seeds: list[int]
    #: per cycle: the trainer's batch cmd payload and each player's
    cycles: list[tuple[bytes, dict[str, bytes]]]


def record(games: int, cycles: int, seed: int) -> Recording:
    """Play each game alone for ``cycles`` cycles and keep its cmds (see the module docstring)."""
    params = _params()
    per_game = []
    with tempfile.TemporaryDirectory(prefix="fk-server-batch-") as tmp:
        for k in range(games):
            sim = Simulation(params, seed=seed + k)
            agents = make_agents(1, seed + k, k)
            for pid, side, unum, role, goalie in ROSTER:
                sim.join(side, unum, role, goalie)
                agents[pid].on_joined(InitReply(ok=True, id=pid, cycle=0, server_params=params.as_dict()))
            sim.canonical_order()
            trainer = Trainer(TrainerConfig(RunConfig(experiment=1, episodes=10**6, trial=k, seed=seed + k),
                                            out=Path(tmp) / f"game-{k}", run_id=f"bench{k}", progress=0))
            for pid in ("l1", "l2"):   # the learners' reports go straight to their game's trainer
                agents[pid].report_fn = (lambda tr, p: lambda msg: tr.on_report(p, unpack_map(encode(msg))))(trainer,
                                                                                                            pid)
            pk = msgpack.Packer(use_bin_type=True)
            encode_senses, encode_look = SenseEncoder(pk).encode, LookEncoder(pk).encode
            game = []
            for _ in range(cycles):
                senses, look = encode_senses(sim, PLAYERS), encode_look(sim)
                sim.begin_step()
                lk = decode(look, Look)
                tcmd = encode(TrainerCmd(lk.cycle, trainer.on_look(lk)))
                cmds = {pid: encode(agents[pid].act(decode(data, Sense))) for pid, data in zip(PLAYERS, senses,
                                                                                               strict=True)}
                game.append((tcmd, cmds))
                tc = decode_trainer_cmd(tcmd)
                if tc.cmds:
                    sim.trainer_cmds(tc.cmds)
                for pid in PLAYERS:
                    sim.player_cmd(pid, decode_player_cmd(cmds[pid]))
                sim.end_step()
            per_game.append(game)
    batches = [(pack_batch([g[c][0] for g in per_game]), {pid: pack_batch([g[c][1][pid] for g in per_game])
                                                          for pid in PLAYERS}) for c in range(cycles)]
    return Recording([seed + k for k in range(games)], batches)


def replay(rec: Recording) -> tuple[dict[str, float], str]:
    """One replay through the batch server's code: CPU us per game-cycle of each phase, and the digest."""
    bsim = BatchSim(_params(), list(rec.seeds))
    for _, side, unum, role, goalie in ROSTER:
        bsim.join(side, unum, role, goalie)
    bsim.canonical_order()
    t = batch_transport(Keys("bench"), packer(), len(rec.seeds))
    h = hashlib.sha256()
    clock = time.thread_time_ns
    spent = dict.fromkeys(PHASES, 0)
    for tb, pbs in rec.cycles:
        t0 = clock()
        senses = t.encode_senses(bsim, PLAYERS)
        t1 = clock()
        look = t.encode_look(bsim)
        t2 = clock()
        bsim.begin_step()
        t3 = clock()
        tcmd = t.decode_trainer(tb)
        pcmds = [t.decode_player(pbs[pid]) for pid in PLAYERS]
        t4 = clock()
        if tcmd.cmds:
            bsim.trainer_cmds(tcmd.cmds)
        errors = [bsim.player_cmd(pid, cmd) for pid, cmd in zip(PLAYERS, pcmds, strict=True)]
        t5 = clock()
        bsim.end_step()
        t6 = clock()
        for phase, dt in zip(PHASES, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t6 - t5), strict=True):
            spent[phase] += dt
        for data in (*senses, look, *(e for errs in errors for e in errs)):
            h.update(data)
    n = len(rec.seeds) * len(rec.cycles)
    return {phase: ns / n / 1000.0 for phase, ns in spent.items()}, h.hexdigest()


def main(argv: list[str] | None = None) -> int:
    ap = ArgumentParser(prog="benchmarks/server_batch.py", description=__doc__.splitlines()[0])
    ap.add_argument("--games", type=int, default=20, help="games in the batch (default 20)")
    ap.add_argument("--cycles", type=int, default=1500, help="cycles of each game (default 1500)")
    ap.add_argument("--repeat", type=int, default=3, help="replays, the best one printed (default 3)")
    ap.add_argument("--seed", type=int, default=2011, help="game k plays seed + k (default 2011)")
    try:
        ns = ap.parse_args(argv)
        if ns.games < 1 or ns.cycles < 1 or ns.repeat < 1:
            raise UsageError("--games, --cycles and --repeat must be at least 1")
    except UsageError as exc:
        print_error("benchmarks/server_batch.py", exc)
        return 2
    t0 = time.perf_counter()
    rec = record(ns.games, ns.cycles, ns.seed)
    print(f"# recorded {ns.games} games x {ns.cycles} cycles in {time.perf_counter() - t0:.1f} s", flush=True)
    best: dict[str, float] | None = None
    digests = set()
    for i in range(ns.repeat):
        per, digest = replay(rec)
        digests.add(digest)
        total = sum(per.values())
        print(f"replay {i + 1}: {total:6.1f} us/game-cycle  " + "  ".join(f"{k} {v:.1f}" for k, v in per.items()),
              flush=True)
        if best is None or total < sum(best.values()):
            best = per
    assert best is not None
    if len(digests) != 1:
        raise SystemExit(f"benchmarks/server_batch.py: the replays differ ({sorted(digests)}): a bug")
    print(f"best of {ns.repeat}: {sum(best.values()):.1f} us of server CPU per game-cycle (no zenoh)")
    for k, v in best.items():
        print(f"  {k:10s} {v:6.1f}")
    print(f"digest {digests.pop()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
