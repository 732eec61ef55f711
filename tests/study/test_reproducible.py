"""Runs replay from their seeds: the same seeds give the same episodes.csv, byte for byte, in every
topology of ``freekick train`` and for every trial of ``freekick reproduce`` (``--jobs 2``, trials of two
experiments batched in one run).

Before the server held its start until every participant had joined, two runs of the same seed
differed from their first row: the noise drawn and the cycle the first episode started at depended
on when each process happened to join.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import REPO, child_env

EPISODES = 30


def _train(out: Path, *extra: str, seed: int = 5, trial: int = 0, experiment: int = 1, timeout: float = 240) -> bytes:
    r = subprocess.run([sys.executable, "-m", "services.cli", "train", "--experiment", str(experiment), "--episodes",
                        str(EPISODES), "--seed", str(seed), "--trial", str(trial), "--out", str(out),
                        "--progress", "0", *extra],
                       cwd=REPO, env=child_env(), capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, r.stderr[-3000:]
    return (out / "episodes.csv").read_bytes()


def test_same_seed_same_episode_log_in_every_topology(tmp_path):
    first = _train(tmp_path / "a")
    assert first.count(b"\n") == EPISODES + 1
    assert _train(tmp_path / "b") == first
    for topology in ("router", "peer"):
        assert _train(tmp_path / topology, "--topology", topology) == first, topology


def test_another_seed_gives_another_log(tmp_path):
    assert _train(tmp_path / "a", seed=5) != _train(tmp_path / "b", seed=6)


@pytest.mark.parametrize("jobs", [2])
def test_study_trials_replay_as_single_runs(tmp_path, jobs):
    """The study's two trials, of experiments 1 and 3, packed in one batched run (``--games 2``)."""
    out = tmp_path / "study"
    r = subprocess.run([sys.executable, "-m", "services.cli", "reproduce", "--out", str(out), "--experiments", "1",
                        "3", "--trials", "1", "--episodes", str(EPISODES), "--jobs", str(jobs), "--games", "2",
                        "--no-figures", "--seed", "11"], cwd=REPO, env=child_env(), capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    assert (out / "runs" / "exp1_trial00-exp3_trial00" / "train.log").exists(), "one batched run of both"
    for experiment in (1, 3):
        got = (out / "runs" / f"exp{experiment}_trial00" / "episodes.csv").read_bytes()
        # the study's trial seeds are seed + 1000 * experiment + trial, its run ids s<seed>-e<exp>t<trial>;
        # a study runs its trials with the opponents' default strength, as freekick train does
        alone = _train(tmp_path / f"alone{experiment}", "--run-id", f"s11-e{experiment}t0",
                       seed=11 + 1000 * experiment, trial=0, experiment=experiment)
        assert got == alone, f"experiment {experiment}"
