"""benchmarks/episodes.py and benchmarks/agents.py run end to end and print their figures."""

from __future__ import annotations

import re
import subprocess
import sys

from tests.conftest import REPO


def _run(args: list[str], timeout: float) -> str:
    p = subprocess.run([sys.executable, *args], cwd=REPO, capture_output=True, text=True, timeout=timeout)
    assert p.returncode == 0, p.stderr[-2000:]
    return p.stdout


def test_episodes_benchmark_repeats_and_sums_up_against_the_target() -> None:
    out = _run(["benchmarks/episodes.py", "--episodes", "15", "--repeat", "2", "--lockstep-cycles", "0"], 240)
    assert out.count("training run (embedded): 15 episodes") == 2
    assert out.count("trivial-client lockstep: not measured: skipped") == 2
    m = re.search(r"2 runs: (\d+)-(\d+) cycles/s, median (\d+); (\d) of 2 at or above the target 1000", out)
    assert m, out
    lo, hi, median = int(m[1]), int(m[2]), int(m[3])
    assert 0 < lo <= median <= hi


def test_episodes_benchmark_refuses_a_zero_repeat() -> None:
    p = subprocess.run([sys.executable, "benchmarks/episodes.py", "--repeat", "0"], cwd=REPO, capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 2 and "--repeat must be at least 1" in p.stderr and "Traceback" not in p.stderr


def test_agents_benchmark_prints_every_role() -> None:
    out = _run(["benchmarks/agents.py", "--episodes", "10", "--repeat", "1"], 120)
    for role in ("trainer", "kicker", "receiver", "defender", "goalie", "total"):
        assert re.search(rf"^  {role}\s+\d+\.\d$", out, re.M), (role, out)


def test_decode_benchmark_prints_both_messages() -> None:
    out = _run(["benchmarks/decode.py", "--episodes", "3", "--repeat", "1", "--games", "4"], 120)
    for kind in ("Sense", "Look"):
        assert re.search(rf"^{kind}\s+\d+ payloads, .* decode\s+\d+\.\d\d us / message, decode_batch_of\(4\)", out,
                         re.M), (kind, out)
    p = subprocess.run([sys.executable, "benchmarks/decode.py", "--repeat", "0"], cwd=REPO, capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "at least 1" in p.stderr


def test_coldcache_benchmark_prints_each_ring_size() -> None:
    out = _run(["benchmarks/coldcache.py", "--episodes", "3", "--games", "4", "--rounds", "5", "--processes", "1,3",
                "--pollute"], 180)
    rows = re.findall(r"^\s+(\d+)\s+(\d+\.\d\d)\s+(\d+\.\d\d)\s+(\d+\.\d\d)\s+(\S+)$", out, re.M)
    assert [r[0] for r in rows] == ["1", "3"], out
    assert rows[0][4] == "1.00x" and all(float(r[1]) > 0 for r in rows), out
    p = subprocess.run([sys.executable, "benchmarks/coldcache.py", "--processes", "1,x"], cwd=REPO, capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "--processes" in p.stderr


def test_opponent_checks_print_a_line_per_check_and_experiment() -> None:
    out = _run(["benchmarks/opponent_checks.py", "--checks",
                "freeze,goalie-exact,goalie-sim-intercept,setup-positioning", "--experiments", "1", "3",
                "--trials", "1", "--episodes", "6", "--setup-cycles", "4", "--details"], 180)
    assert "setup 4 cycles" in out
    assert len(re.findall(r"^  outcomes: \S+/\S+ \d+\.\d%", out, re.M)) == 8, out
    assert len(re.findall(r"^  goalie at the kick \(6 kicks, every episode\): \d+\.\d m", out, re.M)) == 8, out
    for check in ("freeze", "goalie-exact", "goalie-sim-intercept", "setup-positioning"):
        for e in (1, 3):
            assert re.search(rf"^{check}\s+{e}\s+all\s+6\s+\d+\.\d% \[", out, re.M), (check, e, out)
    p = subprocess.run([sys.executable, "benchmarks/opponent_checks.py", "--checks", "default,nosuch"], cwd=REPO,
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "--checks must name some of" in p.stderr and "Traceback" not in p.stderr
    p = subprocess.run([sys.executable, "benchmarks/opponent_checks.py", "--setup-cycles", "0"], cwd=REPO,
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "--setup-cycles must be at least 1" in p.stderr and "Traceback" not in p.stderr


def test_compiled_benchmark_refuses_bad_arguments_before_building() -> None:
    p = subprocess.run([sys.executable, "benchmarks/compiled.py", "--pairs", "0"], cwd=REPO, capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 2 and "must be at least 1" in p.stderr and "Traceback" not in p.stderr
    assert "compiling" not in p.stdout


def test_opponent_checks_learn_reports_the_first_and_last_window() -> None:
    out = _run(["benchmarks/opponent_checks.py", "--learn", "--checks", "chase-all", "--experiments", "3",
                "--trials", "1", "--episodes", "8", "--window", "3"], 180)
    for window in ("start", "end"):
        assert re.search(rf"^chase-all\s+3\s+{window}\s+3\s+\d+\.\d% \[", out, re.M), (window, out)
    p = subprocess.run([sys.executable, "benchmarks/opponent_checks.py", "--learn", "--episodes", "8", "--window", "5"],
                       cwd=REPO, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "--window must be between 1 and half the episodes (4)" in p.stderr
