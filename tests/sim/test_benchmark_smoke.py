"""benchmarks/lockstep.py runs end to end (six real processes) and returns a rate."""

from __future__ import annotations

import sys

from tests.conftest import REPO


def test_run_trivial_lockstep_returns_a_positive_rate() -> None:
    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        import lockstep
    finally:
        sys.path.remove(str(REPO / "benchmarks"))
    rate = lockstep.run_trivial_lockstep("hosted", 300)
    assert rate > 20.0  # a loose floor on a shared machine; the benchmark itself reports the figure


def test_server_batch_replays_a_batch_the_same_every_time(capsys) -> None:
    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        import server_batch
    finally:
        sys.path.remove(str(REPO / "benchmarks"))
    assert server_batch.main(["--games", "2", "--cycles", "60", "--repeat", "2"]) == 0   # raises if they differ
    out = capsys.readouterr().out
    assert "us of server CPU per game-cycle" in out and len(out.split("digest ")[1].strip()) == 64
    assert server_batch.main(["--games", "0"]) == 2
