"""The episode log's integrity: one writer per --out, and a torn last line never survives a resume."""

from __future__ import annotations

import csv
import subprocess
import sys
import time

import pytest

from common import outlock
from common.runtime import UsageError
from services.trainer.trainer import COLUMNS, EpisodeLog
from tests.conftest import REPO, child_env


def _row(ep: int) -> list[str]:
    values = {"experiment": "1", "trial": "0", "episode": str(ep), "outcome": "OUT_OF_TIME", "pass": "0",
              "shot": "0", "reward": "-30", "cycles": "50"}
    return [values.get(c, "") for c in COLUMNS]


def _write(path, rows: int, tail: str = "") -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        for ep in range(rows):
            w.writerow(_row(ep))
        fh.write(tail)


@pytest.mark.parametrize("tail", ["1,0,3,12,7,GO", "1,0,3\n", ",".join(_row(3)[:-1])])
def test_a_torn_last_line_is_dropped_on_resume(tmp_path, tail):
    path = tmp_path / "episodes.csv"
    _write(path, 3, tail)
    log = EpisodeLog(path, experiment=1, trial=0, start_episode=None)
    try:
        assert log.start_episode == 3 and [r["episode"] for r in log.previous] == ["0", "1", "2"]
    finally:
        log.close()
    with open(path, newline="") as fh:
        assert [r["episode"] for r in csv.DictReader(fh)] == ["0", "1", "2"]   # rewritten without it


def test_one_writer_per_directory(tmp_path):
    first = EpisodeLog(tmp_path / "episodes.csv", experiment=1, trial=0, start_episode=None)
    try:
        with pytest.raises(UsageError, match="in use by another run"):
            EpisodeLog(tmp_path / "episodes.csv", experiment=1, trial=0, start_episode=None)
    finally:
        first.close()
    EpisodeLog(tmp_path / "episodes.csv", experiment=1, trial=0, start_episode=None).close()   # free again


def test_a_lock_goes_with_a_killed_holder(tmp_path):
    code = f"from common import outlock; outlock.hold({str(tmp_path)!r}, '.x.lock', 'test'); print('held', flush=True);" \
           " import time; time.sleep(60)"
    p = subprocess.Popen([sys.executable, "-c", code], cwd=REPO, env=child_env(), stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "held"
        with pytest.raises(UsageError, match=f"pid {p.pid}"):
            outlock.hold(tmp_path, ".x.lock", "me")
    finally:
        p.kill()
        p.wait(timeout=10)
    outlock.hold(tmp_path, ".x.lock", "me").release()


def test_a_second_training_run_on_the_same_out_is_refused(tmp_path):
    out = tmp_path / "run"
    args = [sys.executable, "-m", "services.cli", "train", "--episodes", "2000", "--out", str(out), "--progress", "0"]
    first = subprocess.Popen(args, cwd=REPO, env=child_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
    try:
        deadline = time.monotonic() + 60
        while not (out / "episodes.csv").exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        second = subprocess.run(args, cwd=REPO, env=child_env(), capture_output=True, text=True, timeout=60)
        assert second.returncode == 2
        lines = second.stderr.strip().splitlines()
        assert len(lines) == 1 and "in use by another run" in lines[0] and f"pid {first.pid}" in lines[0], lines
        assert first.poll() is None   # the first run goes on
    finally:
        first.terminate()
        first.communicate(timeout=30)
