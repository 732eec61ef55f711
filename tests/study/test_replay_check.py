"""``freekick replay-check``: a finished study's trials rerun from its study.json give its rows, and a
log that was changed afterwards is caught (the row and column named)."""

from __future__ import annotations

import gzip
import subprocess
import sys

import numpy as np
import pytest

from services.study.provenance import compare_line, platform_record
from tests.conftest import REPO, child_env

EPISODES = 20


def _cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "services.cli", *args], cwd=REPO, env=child_env(),
                          capture_output=True, text=True, timeout=timeout)


def test_a_study_replays_and_an_edited_log_does_not(tmp_path):
    out = tmp_path / "study"
    r = _cli("reproduce", "--out", str(out), "--experiments", "1", "3", "--trials", "2", "--episodes", str(EPISODES),
             "--no-figures", "--seed", "21")
    assert r.returncode == 0, r.stderr[-3000:]
    r = _cli("replay-check", str(out), "--trials", "exp1_trial01", "exp3_trial00")
    assert r.returncode == 0, r.stderr[-3000:]
    assert "exp1_trial01: identical (20 rows" in r.stderr and "2 of 2 trials replay identically" in r.stderr
    # --report-only reads the same study.json: the report is of this study, not of the defaults
    r = _cli("reproduce", "--out", str(out), "--report-only")
    assert r.returncode == 0, r.stderr[-3000:]
    report = (out / "REPORT.md").read_text()
    assert "experiments 1, 3; 2 trials x 20 episodes" in report and "base seed 21" in report, report[:400]
    assert "Report redrawn from the log (`--report-only`); the runs: 1 invocation(s)" in report, report[:600]
    # the committed form: only the gzipped log, and one field of one row changed
    text = (out / "episodes.csv").read_text()
    (out / "episodes.csv").unlink()
    lines = text.splitlines(keepends=True)
    header = lines[0].strip().split(",")
    row = lines[1 + EPISODES + 3].split(",")        # exp1_trial01's 4th episode
    assert row[:2] == ["1", "1"]
    col = header.index("kicker_cell")
    row[col] = str((int(row[col]) + 1) % 35)
    lines[1 + EPISODES + 3] = ",".join(row)
    with gzip.open(out / "episodes.csv.gz", "wt", newline="") as fh:
        fh.write("".join(lines))
    r = _cli("replay-check", str(out), "--trials", "exp1_trial01")
    assert r.returncode == 1, r.stderr[-3000:]
    assert "exp1_trial01: DIFFERS: row 4 (episode 3), column 'kicker_cell'" in r.stderr, r.stderr
    # the study recorded this machine's platform, so the difference is said not to be the platform's
    assert "the platform is the study's (python " in r.stderr and "not the platform's" in r.stderr, r.stderr
    r = _cli("replay-check", str(out), "--trials", "exp2_trial00")
    assert r.returncode == 2 and "no trial 'exp2_trial00'" in r.stderr, r.stderr
    (out / "study.json").unlink()
    for cmd in (("replay-check", str(out)), ("reproduce", "--out", str(out), "--report-only")):
        r = _cli(*cmd)
        assert r.returncode == 2 and "study.json does not exist" in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_a_platform_difference_is_named():
    here = platform_record()
    assert here["numpy"] == np.__version__ and here["python"] and here["libc"]
    there = dict(here, numpy="1.0.0", cpu="another CPU")
    line = compare_line(there, here)
    assert line.startswith("the platform differs") and f"numpy 1.0.0 there, {np.__version__} here" in line
    assert "cpu" not in line   # the CPU no longer changes a replay
    assert "only the CPU differs: another CPU there" in compare_line(dict(here, cpu="another CPU"), here)
    assert "records no platform" in compare_line(None, here)


@pytest.mark.parametrize("study, trial", [("full-study-trilearn", "exp4_trial04"), ("full-study", "exp3_trial02")])
def test_the_committed_studies_replay_on_this_machine(study, trial):
    """The committed studies (docs/results/) were made on one machine; their first episodes must replay
    on whatever machine runs the tests (another CPU, the same Python, numpy and C library:
    docs/reproduce.md, "Replaying on another machine")."""
    r = _cli("replay-check", str(REPO / "docs" / "results" / study), "--trials", trial, "--episodes", "20")
    assert r.returncode == 0, r.stderr[-3000:]
    assert f"{trial}: identical (20 rows" in r.stderr, r.stderr
