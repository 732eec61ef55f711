"""``freekick reproduce --tls``: every unit a ``freekick train --tls`` run on a mutual-TLS bus of its own.

The bus's security changes no row: the same quick study (1 experiment, 2 trials, 20 episodes) gives
the same episodes.csv, byte for byte, on the default usrpwd bus, on mutual TLS with the local executor
(both trials one batched unit) and on mutual TLS on a Dask worker (one unit per trial).  study.json
records ``tls``; a study resumes on another bus (nothing to rerun, no row changed), and replay-check
reruns a trial on the bus the study last ran on.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from services.run_config import RunConfig, StudyConfig
from services.study import cluster
from services.study.replay_check import _train_command
from services.study.reproduce import Study, saved_study
from tests.conftest import REPO, child_env

STUDY = ["--experiments", "1", "--trials", "2", "--episodes", "20", "--seed", "11", "--no-figures",
         "--games", "2"]   # its two trials in one batched run, whatever the CPUs (the default packs one unit per job)
TRIALS = ("exp1_trial00", "exp1_trial01")


def _cli(*args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "services.cli", *args], cwd=REPO, env=child_env(),
                          capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)


def _study(out: Path, *extra: str) -> None:
    r = _cli("reproduce", "--out", str(out), *STUDY, *extra)
    assert r.returncode == 0, r.stderr[-3000:]


def _same_rows(out: Path, reference: Path) -> None:
    assert (out / "episodes.csv").read_bytes() == (reference / "episodes.csv").read_bytes()
    assert (out / "episodes.csv").read_bytes().count(b"\n") == 1 + 2 * 20
    for name in TRIALS:
        assert (out / "runs" / name / "episodes.csv").read_bytes() == (
            reference / "runs" / name / "episodes.csv").read_bytes(), name


@pytest.fixture(scope="module")
def plain(tmp_path_factory) -> Path:
    """The quick study on the default bus (usrpwd and the ACL, linked to the study router)."""
    out = tmp_path_factory.mktemp("plain") / "study"
    _study(out)
    assert json.loads((out / "study.json").read_text())["tls"] is False
    return out


@pytest.fixture(scope="module")
def tls_study(plain, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("tls") / "study"
    _study(out, "--tls")
    return out


def test_a_tls_study_logs_the_rows_of_the_default_bus(plain, tls_study):
    _same_rows(tls_study, plain)
    assert json.loads((tls_study / "study.json").read_text())["tls"] is True
    assert not (tls_study / "auth").exists(), "a TLS study starts no study router and writes no passwords"
    # the batched unit's launcher made the certificates (freekick train --tls): the router's bundle
    # went to the server that hosts the run's bus, one bundle to every other role
    store = tls_study / "runs" / "exp1_trial00-01" / "tls"
    assert (store / "router" / "clients.txt").read_text().split() == sorted(
        f"s11-e1t0.{role}" for role in ("server", "trainer", "l1", "l2", "r1", "r2", "observer"))
    assert not (tls_study / "runs" / "exp1_trial00-01" / "auth").exists()


def test_a_study_resumes_on_another_bus_and_replays_on_its_own(tls_study, plain):
    assert saved_study(tls_study).tls is True
    # replay-check reruns a trial as the study last ran it: on mutual TLS
    cmd = _train_command(saved_study(tls_study), saved_study(tls_study).trial_runs()[1], Path("/x"))
    assert "--tls" in cmd and "--auth-dir" not in cmd and "--uplink" not in cmd
    r = _cli("replay-check", str(tls_study), "--trials", "exp1_trial01", timeout=200)
    assert r.returncode == 0 and "exp1_trial01: identical (20 rows" in r.stderr, r.stderr[-2000:]
    # tls decides no row: the same study resumes without it, finds every trial done, changes nothing
    _study(tls_study)
    _same_rows(tls_study, plain)
    assert json.loads((tls_study / "study.json").read_text())["tls"] is False
    assert "--tls" not in _train_command(saved_study(tls_study), saved_study(tls_study).trial_runs()[1], Path("/x"))


def test_a_dask_worker_runs_its_unit_on_tls_and_keeps_the_keys(plain, tmp_path, monkeypatch):
    """A unit's job carries tls to the worker; the run made its certificates there, and they stay there."""
    cfg = StudyConfig(out=tmp_path / "s", experiments=(1,), trials=2, tls=True, run=RunConfig(episodes=20, seed=11))
    study = Study(cfg)
    trial = cfg.trial_runs()[0]
    job = cluster.DaskExecutor(None, study, insecure=False, bus_config_text=None).job((trial,))
    assert job.tls is True
    stores = []
    read_tree = cluster.read_tree

    def spy(root: Path) -> dict[str, bytes]:
        stores.append((root / "tls" / "router" / "cert.pem").is_file())
        return read_tree(root)

    monkeypatch.setattr(cluster, "read_tree", spy)
    output = cluster.run_unit(job)   # what the Dask task runs, here in this process
    assert stores == [True], "the run on the worker made no TLS store"
    files = output.trials[0].files
    assert files["episodes.csv"] == (plain / "runs" / trial.name / "episodes.csv").read_bytes()
    assert not any(rel.startswith(("tls/", "auth/")) for rel in files), "credentials came back with the unit"


def test_a_tls_study_on_a_local_dask_cluster(plain, tmp_path):
    out = tmp_path / "dask"
    _study(out, "--tls", "--scheduler", "local:1", "--games", "1")
    _same_rows(out, plain)
    assert not any((out / "runs" / name / "tls").exists() for name in TRIALS)
