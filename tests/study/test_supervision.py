"""Supervision that never logs junk: under ``freekick train`` a player that dies or exits early is
restarted (bounded tries, a backoff) and rejoins, the episode in flight is replayed, and
summary.json counts the restarts; when the tries are used up the error names the signal and shows
the child's own last log lines.  In the hand-spawned topology a restarted server is noticed by its
liveliness token: every client rejoins and the run completes."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path

from services.run_config import RunConfig
from services.study.launcher import LaunchError, TrainingConfig, child_pids, commands, run_training
from services.trainer.episode import OUTCOMES
from tests.study.episode_log import rows as _rows

EPISODES = 30




def _assert_clean(out: Path, episodes: int) -> dict:
    """Every episode exactly once, none junk; returns summary.json."""
    rows = _rows(out)
    assert [int(r["episode"]) for r in rows] == list(range(episodes))
    junk = [r for r in rows if not r["kicker_cell"] or not r["receiver_cell"] or int(r["cycles"]) > 50
            or r["outcome"] not in OUTCOMES]
    assert junk == []
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is True
    return summary


def _wait_rows(out: Path, n: int, timeout: float = 60.0, alive=lambda: True) -> None:
    deadline = time.monotonic() + timeout
    while len(_rows(out)) < n and time.monotonic() < deadline and alive():
        time.sleep(0.05)
    assert len(_rows(out)) >= n, f"only {len(_rows(out))} rows"


def _train_with_faults(tmp_path: Path, name: str, faults, episodes: int = EPISODES, **kw):
    """Run ``freekick train`` (run_training) in a thread; ``faults`` is a list of (rows, fault): once
    that many rows are in, ``fault(pids)`` is called with the run's children ({role: pid}).
    Returns the output directory and the run's exception (or None)."""
    out = tmp_path / name
    cfg = TrainingConfig(RunConfig(experiment=1, episodes=episodes, seed=2), out=out, run_id=name, progress=0,
                         timeout=150, **kw)
    failure: list[BaseException] = []

    def target():
        try:
            run_training(cfg)
        except BaseException as exc:   # the test looks at it
            failure.append(exc)

    t = threading.Thread(target=target)
    t.start()
    try:
        for rows, fault in faults:
            _wait_rows(out, rows, timeout=90, alive=t.is_alive)
            fault(child_pids(out))
    finally:
        t.join(timeout=180)
    assert not t.is_alive()
    return out, (failure[0] if failure else None)


def test_killed_and_early_exiting_players_are_restarted_and_no_junk_is_logged(tmp_path):
    """A SIGKILLed kicker, then a SIGKILLed goalie, then a receiver that exits 0 (SIGTERM) long
    before the end: each is restarted once, rejoins, and the episode in flight is replayed."""
    def kill(role, sig):
        return lambda pids: os.kill(pids[role], sig)

    out, failure = _train_with_faults(tmp_path, "faulty", [(6, kill("kicker", signal.SIGKILL)),
                                                            (14, kill("goalie", signal.SIGKILL)),
                                                            (22, kill("receiver", signal.SIGTERM))])
    assert failure is None, failure
    summary = _assert_clean(out, EPISODES)
    assert summary["restarts"] == {"goalie": 1, "kicker": 1, "receiver": 1}
    assert sum(summary["aborted"].values()) >= 3 and summary["replayed"] >= 3
    logs = out / "logs"
    assert "kicker was killed by SIGKILL; restarting it in 0.5 s" in (logs / "kicker.log").read_text()
    assert "goalie was killed by SIGKILL" in (logs / "goalie.log").read_text()
    assert "receiver exited with code 0 before the trainer was done" in (logs / "receiver.log").read_text()


def test_with_no_tries_left_the_error_names_the_signal_and_shows_the_childs_log(tmp_path):
    def fault(pids):
        with open(tmp_path / "norestart" / "logs" / "defender.log", "a") as fh:
            fh.write("the defender's last words\n")
        os.kill(pids["defender"], signal.SIGKILL)

    out, failure = _train_with_faults(tmp_path, "norestart", [(3, fault)], max_restarts=0)
    assert isinstance(failure, LaunchError)
    text = str(failure)
    assert text.startswith("defender was killed by SIGKILL; no restart left (0 of --max-restarts 0 used)")
    assert "the defender's last words" in text and "\n" not in text and "l1" not in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and summary["restarts"] == {}
    rows = _rows(out)
    assert all(r["kicker_cell"] and r["receiver_cell"] and int(r["cycles"]) <= 50 for r in rows)


def test_a_restarted_server_is_rejoined_and_the_run_completes(spawn, router, tmp_path):
    """Hand-spawned topology: the server is killed and started again by hand; the players and the
    trainer see its token vanish, wait, rejoin the new server (which starts at cycle 0), and the
    episode in flight is replayed."""
    out = tmp_path / "srv"
    cfg = TrainingConfig(RunConfig(experiment=1, episodes=EPISODES, seed=4), out=out, connect=router,
                         run_id="srvrestart", progress=0)
    cmds = commands(cfg, router)
    procs = {role: spawn(*args) for role, args in cmds.items()}
    _wait_rows(out, 8, alive=lambda: procs["trainer"].poll() is None)
    procs["server"].send_signal(signal.SIGKILL)
    procs["server"].wait(timeout=10)
    time.sleep(1.0)
    held = len(_rows(out))
    procs["server"] = spawn(*cmds["server"])
    _, err = procs["trainer"].communicate(timeout=120)
    assert procs["trainer"].returncode == 0, err[-2000:]
    assert "the server of run srvrestart is gone" in err and "is back" in err
    summary = _assert_clean(out, EPISODES)
    assert summary["server_lost"] == 1
    assert held < EPISODES
    for role in ("kicker", "receiver", "defender", "goalie"):
        assert procs[role].wait(timeout=10) == 0
