"""The clients' decoding cost per message: ``decode(data, Sense)``, ``decode(data, Look)`` and the batch
payloads that carry them (common.batch.decode_batch_of), on a real game's payloads, no zenoh.

    python benchmarks/decode.py [--episodes 40] [--games 40] [--repeat 5]

Plays an in-process game (services/study/offline_game.py: the server's SenseEncoder and LookEncoder
bytes) and keeps every sense and look payload the roles decode; then times, best of ``--repeat``, the
microseconds per message of msgpack's unpacking alone (``unpack_map``) and of the whole decode, and per
game of ``decode_batch_of`` over batches of ``--games`` payloads (``--games 1``: no batch line).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import services.study.offline_game as offline_game  # noqa: E402
from common.batch import decode_batch_of, pack_batch  # noqa: E402
from common.protocol import decode, unpack_map  # noqa: E402
from common.runtime import ArgumentParser, UsageError, run_cli  # noqa: E402


def collect(episodes: int) -> dict[type, list[bytes]]:
    """The sense and look payloads of an in-process game of ``episodes`` episodes, in decoding order."""
    return offline_game.received_payloads(episodes, experiment=1, seed=0)


def per_message(fn, items: list, repeat: int) -> float:
    """Best of ``repeat`` passes of ``fn`` over ``items``: microseconds per item."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for it in items:
            fn(it)
        best = min(best, time.perf_counter() - t0)
    return best / len(items) * 1e6


def main(argv: list[str] | None = None) -> int:
    ap = ArgumentParser(prog="benchmarks/decode.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=40)
    ap.add_argument("--games", type=int, default=40)
    ap.add_argument("--repeat", type=int, default=5)
    ns = ap.parse_args(argv)
    if ns.episodes < 1 or ns.repeat < 1 or ns.games < 1:
        raise UsageError("--episodes, --games and --repeat must be at least 1")
    payloads = collect(ns.episodes)
    for kind, items in payloads.items():
        size = sum(map(len, items)) / len(items)
        unpack = per_message(unpack_map, items, ns.repeat)
        whole = per_message(lambda d, k=kind: decode(d, k), items, ns.repeat)
        line = (f"{kind.__name__:5s} {len(items):6d} payloads, {size:5.0f} B: unpack_map {unpack:5.2f} us, "
                f"decode {whole:5.2f} us / message")
        if ns.games > 1 and len(items) >= ns.games:
            batches = [pack_batch(items[i:i + ns.games]) for i in range(0, len(items) - ns.games + 1, ns.games)]
            batch = per_message(lambda b, k=kind: decode_batch_of(b, ns.games, k), batches, ns.repeat) / ns.games
            line += f", decode_batch_of({ns.games}) {batch:5.2f} us / game"
        print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(run_cli("benchmarks/decode.py", main))
