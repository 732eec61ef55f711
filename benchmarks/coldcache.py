"""Why a role's per-game Python costs more in a run than in process: K processes on one CPU, cold caches.

    python benchmarks/coldcache.py [--games 20] [--processes 1,2,6] [--rounds 300] [--episodes 40]

A run pins its six processes (server, trainer, four players) to one CPU, and each wakes once a cycle
after the other five have run.  This benchmark keeps only that: K processes pinned to one CPU pass a
token round a ring of pipes (no zenoh), and each, on its turn, decodes one batch sense of ``--games``
games (``common.batch.decode_batch_of`` on a real game's payloads, as a player does on every cycle),
timing every game's decode.  With K = 1 the process wakes after only itself ran; with K = 6, after five
others, as in a run.  It prints the microseconds per game (the mean, game 0, the last game), and the
ratio to the first K measured (K = 1 by default) in the same invocation: the cost a process pays on each
wake-up for its caches (and, in a VM, its TLB) having been filled by the other processes since.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from common.batch import pack_batch, unpack_batch  # noqa: E402
from common.protocol import Sense, decode  # noqa: E402
from common.runtime import ArgumentParser, UsageError, run_cli  # noqa: E402

WAIT_S = 30.0   # the longest a worker waits for its turn (a lost peer ends the benchmark, never hangs it)


def _worker(cpu: int, batches: list[bytes], games: int, rounds: int, inbox, outbox, results, measure: bool) -> None:
    os.sched_setaffinity(0, {cpu})
    per_game = [0] * games
    if not measure:
        import services.study.offline_game as offline_game
    for r in range(rounds):
        if not inbox.poll(WAIT_S):
            results.send(None)
            return
        inbox.recv_bytes()
        if not measure:   # the others' share of a cycle: the project's other code (server, trainer, agents)
            offline_game.play_game(episodes=1, seed=r)
            outbox.send_bytes(b"t")
            continue
        parts = unpack_batch(batches[r % len(batches)], games)
        for k, part in enumerate(parts):
            t0 = time.perf_counter_ns()
            decode(part, Sense)
            per_game[k] += time.perf_counter_ns() - t0
        outbox.send_bytes(b"t")
    results.send([v / rounds / 1000.0 for v in per_game])


def ring(k: int, cpu: int, batches: list[bytes], games: int, rounds: int, pollute: bool) -> list[list[float]]:
    """Per measuring worker, the mean microseconds of each game's decode, K workers in a token ring on
    ``cpu`` (with ``pollute``, only worker 0 decodes; the others play an episode of an in-process game)."""
    ctx = mp.get_context("spawn")
    pipes = [ctx.Pipe(duplex=False) for _ in range(k)]   # pipe i: (reader of worker i, writer into it)
    res = [ctx.Pipe(duplex=False) for _ in range(k)]
    procs = [ctx.Process(target=_worker, args=(cpu, batches, games, rounds, pipes[i][0], pipes[(i + 1) % k][1],
                                               res[i][1], i == 0 or not pollute), daemon=True) for i in range(k)]
    for p in procs:
        p.start()
    pipes[0][1].send_bytes(b"t")   # the first turn
    out = []
    for i in range(k):
        if not res[i][0].poll(WAIT_S * 4 + rounds):
            raise RuntimeError(f"worker {i} of {k} did not finish")
        got = res[i][0].recv()
        if got is None:
            raise RuntimeError(f"worker {i} of {k} waited {WAIT_S:.0f} s for its turn")
        if i == 0 or not pollute:
            out.append(got)
    for p in procs:
        p.join(10)
        if p.is_alive():
            p.kill()
    return out


def main(argv: list[str] | None = None) -> int:
    ap = ArgumentParser(prog="benchmarks/coldcache.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--games", type=int, default=20, help="games per batch sense (default 20, a study's packing)")
    ap.add_argument("--processes", default="1,2,6", help="ring sizes K to measure (default 1,2,6)")
    ap.add_argument("--rounds", type=int, default=300, help="turns per process (default 300)")
    ap.add_argument("--episodes", type=int, default=40, help="episodes of the game whose senses are decoded")
    ap.add_argument("--pollute", action="store_true",
                    help="the other K - 1 processes play an in-process game's episode on their turn instead of decoding")
    ap.add_argument("--cpu", type=int, default=None, help="the CPU to pin to (default: the last available)")
    ns = ap.parse_args(argv)
    try:
        ks = [int(x) for x in ns.processes.split(",") if x.strip()]
    except ValueError:
        raise UsageError(f"--processes must be a comma-separated list of integers, got {ns.processes!r}") from None
    if not ks or min(ks) < 1 or max(ks) > 16 or ns.games < 1 or ns.rounds < 1 or ns.episodes < 1:
        raise UsageError("--processes 1..16 each; --games, --rounds and --episodes at least 1")
    cpu = ns.cpu if ns.cpu is not None else max(os.sched_getaffinity(0))
    if cpu not in os.sched_getaffinity(0):
        raise UsageError(f"--cpu {cpu} is not available (available: {sorted(os.sched_getaffinity(0))})")
    import services.study.offline_game as offline_game
    senses = offline_game.received_payloads(ns.episodes, experiment=1, seed=0)[Sense]
    if len(senses) < ns.games:
        raise UsageError(f"the game gave {len(senses)} senses, fewer than --games {ns.games}: raise --episodes")
    batches = [pack_batch(senses[i:i + ns.games]) for i in range(0, len(senses) - ns.games + 1, ns.games)]
    print(f"# {time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime())}, CPU {cpu}, {ns.games} games a batch, "
          f"{len(batches)} distinct batches, {ns.rounds} turns per process, load average "
          f"{os.getloadavg()[0]:.1f}", flush=True)
    print(f"{'K':>3} {'us/game':>8} {'game 0':>8} {'last':>8} {f'vs K={ks[0]}':>7}")
    base = None   # the first K's mean: the ratios are to it
    for k in ks:
        per = ring(k, cpu, batches, ns.games, ns.rounds, ns.pollute)
        games = [sum(w[g] for w in per) / len(per) for g in range(ns.games)]
        mean = sum(games) / ns.games
        base = mean if base is None else base
        print(f"{k:3d} {mean:8.2f} {games[0]:8.2f} {games[-1]:8.2f} {mean / base:6.2f}x", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(run_cli("benchmarks/coldcache.py", main))
