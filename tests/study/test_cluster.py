"""``freekick reproduce --scheduler``: a study's units on a Dask cluster (services/study/cluster.py).

The same seeds give the same episodes.csv on a LocalCluster of 2 workers as with the local executor,
and a worker killed with SIGKILL in the middle of a unit loses no trial and duplicates no row: Dask
gives the unit to another worker, and the study writes a unit's files only once it is complete.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
from distributed import Client, LocalCluster

from services.run_config import RunConfig, StudyConfig
from services.study.cluster import TrialOutput, UnitOutput, commit_unit, read_tree
from services.study.reproduce import Study, trial_complete
from tests.conftest import REPO, child_env

#: the quick study of both tests: 2 experiments x 2 trials x 20 episodes
STUDY = ["--experiments", "1", "3", "--trials", "2", "--episodes", "20", "--seed", "11", "--no-figures"]
TRIALS = [f"exp{e}_trial{t:02d}" for e in (1, 3) for t in (0, 1)]


def _reproduce(out: Path, *extra: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "services.cli", "reproduce", "--out", str(out), *STUDY, *extra],
                          cwd=REPO, env=child_env(), capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)


def _check_rows(out: Path) -> None:
    with open(out / "episodes.csv", newline="") as fh:
        keys = [(r["experiment"], r["trial"], r["episode"]) for r in csv.DictReader(fh)]
    assert len(keys) == len(set(keys)) == 2 * 2 * 20


@pytest.fixture(scope="module")
def local_study(tmp_path_factory) -> Path:
    """The quick study with the local executor (the reference)."""
    out = tmp_path_factory.mktemp("local") / "study"
    r = _reproduce(out, "--jobs", "2")
    assert r.returncode == 0, r.stderr[-3000:]
    return out


def _late_cycles(d: Path) -> str:
    """The server's synch timeouts in a run (a process starved of CPU for 10 s changes the game)."""
    log = d / "logs" / "server.log"
    return "".join(line for line in log.read_text().splitlines(True) if "timeouts" in line) if log.exists() else ""


def _same_episodes(out: Path, reference: Path) -> None:
    _check_rows(out)
    for name in TRIALS:
        d, ref = out / "runs" / name, reference / "runs" / name
        assert (d / "episodes.csv").read_bytes() == (ref / "episodes.csv").read_bytes(), (
            name, _late_cycles(d), _late_cycles(ref))
        assert not (d / "auth").exists(), "a worker's credentials came back with the unit"
    assert (out / "episodes.csv").read_bytes() == (reference / "episodes.csv").read_bytes()
    assert not (out / "runs" / ".incoming").exists()


def test_local_cluster_gives_the_local_executors_episodes(local_study, tmp_path):
    out = tmp_path / "dask"
    r = _reproduce(out, "--scheduler", "local:2")
    assert r.returncode == 0, r.stderr[-3000:]
    _same_episodes(out, local_study)
    assert "Dask scheduler tcp://127.0.0.1:" in r.stderr
    assert json.loads((out / "timing.json").read_text())["sessions"][-1]["executor"] == "local:2"
    # resume: a second run finds every trial complete and runs nothing
    again = _reproduce(out, "--scheduler", "local:2")
    assert again.returncode == 0, again.stderr[-3000:]
    assert "trials 4/4" in again.stderr and (out / "episodes.csv").read_bytes() == (
        local_study / "episodes.csv").read_bytes()


def _unit_on_a_worker(client: Client, deadline: float) -> tuple[str, int, str]:
    """(worker address, pid, task key) of a unit whose runs have started on that worker."""
    while time.monotonic() < deadline:
        pids = client.run(os.getpid)   # worker address -> its process id
        for address, keys in client.processing().items():
            for key in keys:
                if not str(key).startswith("freekick-") or address not in pids:
                    continue
                pid = pids[address]
                try:   # the unit's launcher and the run's processes under it
                    children = psutil.Process(pid).children(recursive=True)
                except psutil.NoSuchProcess:
                    continue
                if sum("services." in " ".join(c.cmdline()) for c in children if c.is_running()) >= 3:
                    return address, pid, str(key)
        time.sleep(0.5)
    raise AssertionError("no unit started on a worker in time")


def test_killing_a_worker_mid_unit_loses_no_trial_and_duplicates_no_row(local_study, tmp_path, monkeypatch):
    monkeypatch.setenv("PYTHONPATH", child_env()["PYTHONPATH"])   # the workers import this checkout
    out = tmp_path / "killed"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", scheduler_port=0,
                      dashboard_address=None, memory_limit=0) as cluster, Client(cluster) as client:
        study = subprocess.Popen([sys.executable, "-m", "services.cli", "reproduce", "--out", str(out), *STUDY,
                                  "--scheduler", cluster.scheduler_address], cwd=REPO, env=child_env(),
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)
        try:
            address, pid, key = _unit_on_a_worker(client, time.monotonic() + 180)
            orphans = psutil.Process(pid).children(recursive=True)
            os.kill(pid, signal.SIGKILL)   # no clean-up at all: the unit's runs die with their worker
            _, err = study.communicate(timeout=300)
        finally:
            if study.poll() is None:
                study.kill()
                study.wait(timeout=10)
        assert study.returncode == 0, err[-3000:]
        gone, alive = psutil.wait_procs(orphans, timeout=30)
        assert not alive, f"the killed worker's runs outlived it: {alive}"
        # the scheduler's own story of the killed unit: sent to a worker twice, done once
        story = [t[2:4] for t in client.story(key) if t[0] == "scheduler"]
        assert sum(end == "processing" for _, end in story) >= 2 and ("processing", "memory") in story, story
    _same_episodes(out, local_study)


# ------------------------------------------------------------- committing a unit's files (no cluster)
def _study(tmp_path: Path) -> Study:
    return Study(StudyConfig(out=tmp_path / "s", experiments=(1,), trials=1, run=RunConfig(episodes=2, seed=11)))


def _files(complete: bool) -> dict[str, bytes]:
    rows = "experiment,trial,episode\n1,0,0\n1,0,1\n"
    return {"episodes.csv": rows.encode(), "train.log": b"log\n", "logs/server.log": b"server\n",
            "summary.json": json.dumps({"complete": complete, "episodes": 2}).encode()}


def test_a_complete_unit_is_written_whole(tmp_path):
    study = _study(tmp_path)
    trial = study.trials[0]
    ended = commit_unit(study, (trial,), UnitOutput("w1", (TrialOutput(trial.name, "exit 0", _files(True)),)))
    d = study.trial_dir(trial)
    assert trial_complete(d, 2) and (d / "logs" / "server.log").read_bytes() == b"server\n"
    assert ended == {trial.name: "exit 0 on w1"}
    assert not (study.runs_dir / ".incoming").exists()


def test_an_incomplete_unit_leaves_only_its_logs(tmp_path):
    study = _study(tmp_path)
    trial = study.trials[0]
    commit_unit(study, (trial,), UnitOutput("w1", (TrialOutput(trial.name, "exit 1", _files(False)),)))
    d = study.trial_dir(trial)
    assert (d / "train.log").is_file() and (d / "logs" / "server.log").is_file()
    assert not (d / "episodes.csv").exists() and not (d / "summary.json").exists()


def test_a_units_files_are_read_without_credentials_or_locks(tmp_path):
    (tmp_path / "auth").mkdir()
    (tmp_path / "auth" / "users.txt").write_text("secret")
    (tmp_path / ".train.lock").write_text("pid 1")
    (tmp_path / "logs").mkdir()
    (tmp_path / "logs" / "server.log").write_text("s")
    (tmp_path / "episodes.csv").write_text("e")
    assert read_tree(tmp_path) == {"episodes.csv": b"e", "logs/server.log": b"s"}
