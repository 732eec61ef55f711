"""``freekick reproduce`` end to end over the real bus: figures, claims, report, resume."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from tests.conftest import REPO, child_env

EXPECTED_CLAIMS = {
    "exp1_pass_start", "exp1_pass_end", "exp1_score_start", "exp1_score_end", "exp1_score_gain",
    "exp1_weight_ratios_converge", "exp2_kicker_w5_exceeds_receiver_w5", "exp2_score_above_exp1",
    "exp3_pass_start", "exp3_pass_end", "exp3_score_start", "exp3_score_end", "exp3_score_gain",
    "exp4_pass_above_exp3", "exp4_score_vs_exp3", "exp4_reward_vs_exp3", "exp4_receiver_w4_dominates",
    "exp4_kicker_w5_grows", "exp4_kicker_passes_where_receiver_runs",
}


def _reproduce(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "services.cli", "reproduce", *args], cwd=REPO, env=child_env(),
                          capture_output=True, text=True, timeout=timeout)


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_quick_preset_produces_every_figure_and_claim(tmp_path):
    out = tmp_path / "quick"
    t0 = time.monotonic()
    r = _reproduce("--quick", "--out", str(out))
    wall = time.monotonic() - t0
    assert r.returncode == 0, r.stderr[-3000:]
    for name in ("fig2.png", "fig3.png", "fig4.png", "fig5.png", "fig6.png", "episodes.csv", "claims.csv",
                 "REPORT.md"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    rows = _rows(out / "episodes.csv")
    assert len(rows) == 4 * 2 * 100
    assert len({(r["experiment"], r["trial"], r["episode"]) for r in rows}) == len(rows)
    claims = _rows(out / "claims.csv")
    assert {c["claim"] for c in claims} == EXPECTED_CLAIMS
    assert all(c["verdict"] in ("reproduced", "not reproduced", "inconclusive") for c in claims)
    report = (out / "REPORT.md").read_text()
    assert all(name in report for name in EXPECTED_CLAIMS)
    assert "## Mechanism (from the log)" in report and "| 4 | end |" in report
    assert "[reproduce]" in r.stderr  # progress display
    platform = json.loads((out / "timing.json").read_text())["sessions"][-1]["platform"]
    assert platform["python"] == sys.version.split()[0] and platform["numpy"] and platform["libc"]
    print(f"quick preset wall time {wall:.1f} s")


def test_resume_after_kill_loses_and_duplicates_no_episode(tmp_path):
    out = tmp_path / "study"
    args = ["--out", str(out), "--experiments", "1", "3", "--trials", "2", "--episodes", "40", "--jobs", "1",
            "--games", "2", "--no-figures"]   # an experiment's two trials per run: one ends before the next starts
    proc = subprocess.Popen([sys.executable, "-m", "services.cli", "reproduce", *args], cwd=REPO, env=child_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    runs = out / "runs"
    deadline = time.monotonic() + 240
    # wait until one trial is complete and the next one is half-way
    while time.monotonic() < deadline:
        done = [d for d in runs.glob("*") if (d / "summary.json").exists()] if runs.exists() else []
        partial = [d for d in runs.glob("*") if not (d / "summary.json").exists()
                   and (d / "episodes.csv").exists() and len(_rows(d / "episodes.csv")) >= 10] if runs.exists() else []
        if done and partial:
            break
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.2)
    else:
        raise AssertionError("study never reached the kill point")
    os.killpg(proc.pid, signal.SIGKILL)  # no clean-up at all
    proc.wait(timeout=10)
    time.sleep(0.5)
    r = _reproduce(*args, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    rows = _rows(out / "episodes.csv")
    keys = [(r["experiment"], r["trial"], r["episode"]) for r in rows]
    assert len(keys) == len(set(keys)) == 2 * 2 * 40
    for exp in ("1", "3"):
        for trial in ("0", "1"):
            eps = sorted(int(r["episode"]) for r in rows if r["experiment"] == exp and r["trial"] == trial)
            assert eps == list(range(eps[0], eps[0] + 40))
