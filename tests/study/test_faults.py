"""Faults in the hand-spawned topology (one process per role on a router) never reach the episode log
as outcomes: the episode in flight when a player is lost is aborted and played again, with the same
seed, once the player is back; a player that never comes back ends the run with an error."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

from services.run_config import RunConfig
from services.study.launcher import TrainingConfig, commands
from tests.study.episode_log import rows as _rows

EPISODES = 40




def _start(spawn, router, out: Path, run: str, join_wait: float = 30.0) -> tuple[dict, dict]:
    cfg = TrainingConfig(RunConfig(experiment=1, episodes=EPISODES, seed=4), out=out, connect=router, run_id=run,
                         progress=0)
    cmds = commands(cfg, router)
    cmds["trainer"] += ["--join-wait", str(join_wait)]
    procs = {role: spawn(*args) for role, args in cmds.items()}
    return cmds, procs


def _wait_rows(out: Path, n: int, proc, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while len(_rows(out)) < n and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert len(_rows(out)) >= n, f"only {len(_rows(out))} rows"


def test_a_killed_kicker_that_comes_back_costs_no_episode(spawn, router, tmp_path):
    out = tmp_path / "run"
    cmds, procs = _start(spawn, router, out, "fkick")
    _wait_rows(out, 10, procs["trainer"])
    procs["kicker"].send_signal(signal.SIGKILL)
    procs["kicker"].wait(timeout=10)
    time.sleep(1.0)   # the run holds (no junk episodes meanwhile)
    held = len(_rows(out))
    assert held <= 12
    procs["kicker"] = spawn(*cmds["kicker"])   # the same process again: it resumes from its state file
    _, err = procs["trainer"].communicate(timeout=120)
    assert procs["trainer"].returncode == 0, err[-2000:]
    got = _rows(out)
    assert [int(r["episode"]) for r in got] == list(range(EPISODES))
    assert all(r["kicker_cell"] != "" and r["receiver_cell"] != "" for r in got)
    assert all(1 <= int(r["cycles"]) <= 50 for r in got)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is True
    assert sum(summary["aborted"].values()) >= 1 and summary["replayed"] >= 1


def test_a_player_that_never_comes_back_ends_the_run_with_an_error(spawn, router, tmp_path):
    out = tmp_path / "run"
    _, procs = _start(spawn, router, out, "fgoal", join_wait=2.0)
    _wait_rows(out, 5, procs["trainer"])
    procs["goalie"].send_signal(signal.SIGKILL)
    _, err = procs["trainer"].communicate(timeout=60)
    assert procs["trainer"].returncode == 1 and "did not come back" in err and "Traceback" not in err
    got = _rows(out)
    assert len(got) < EPISODES
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and sum(summary["aborted"].values()) == 1
