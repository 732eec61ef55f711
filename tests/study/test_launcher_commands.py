"""The launcher's process command lines (no processes started here)."""

import pytest

from services.run_config import ConfigError, RunConfig
from services.study.launcher import TrainingConfig, commands


def test_embedded_topology_server_hosts_the_router_with_no_half_time():
    cmds = commands(TrainingConfig(RunConfig(experiment=3, trial=2, seed=9), run_id="r1"), "tcp/127.0.0.1:5555")
    server = cmds["server"]
    assert server[:2] == ["-m", "sim_server"] and "--mode" in server and server[server.index("--mode") + 1] == "router"
    assert "half_time=-1" in server and "--synch" in server and "--lowlatency" in server
    for name in ("trainer", "kicker", "receiver", "defender", "goalie"):
        c = cmds[name]
        assert c[c.index("--run") + 1] == "r1" and c[c.index("--connect") + 1] == "tcp/127.0.0.1:5555"
        assert "--lowlatency" in c
    k = cmds["kicker"]
    assert k[k.index("--experiment") + 1] == "3" and k[k.index("--trial") + 1] == "2" and "--state" in k
    assert "--frozen" not in k


def test_connect_turns_lowlatency_off_and_frozen_reaches_the_learners():
    cfg = TrainingConfig(RunConfig(frozen=True, defender_strength=0.3, fullstate=True, opponents="planner"),
                         connect="tcp/127.0.0.1:7447")
    cmds = commands(cfg, cfg.connect)
    assert all("--lowlatency" not in c for c in cmds.values())
    assert "--frozen" in cmds["kicker"] and "--frozen" in cmds["receiver"] and "--frozen" not in cmds["trainer"]
    assert cmds["defender"][cmds["defender"].index("--strength") + 1] == "0.3"
    assert "--fullstate" in cmds["server"]
    assert cfg.resolved_run_id() == "e1t0s0"


def test_the_opponent_model_picks_the_opponents_processes_and_the_receivers_shot():
    tri = commands(TrainingConfig(RunConfig(seed=4, trial=1, goalie_args=("--catch-probability=0.8",))),
                   "tcp/127.0.0.1:5555")
    assert tri["goalie"][:2] == ["-m", "services.players.trilearn_goalie"]
    assert tri["defender"][:2] == ["-m", "services.players.trilearn_defender"]
    g = tri["goalie"]
    assert g[g.index("--seed") + 1] == "4" and g[g.index("--trial") + 1] == "1" and "--catch-probability=0.8" in g
    assert "--strength" not in g and "--shot" not in tri["receiver"]
    old = commands(TrainingConfig(RunConfig(opponents="planner")), "tcp/127.0.0.1:5555")
    assert old["goalie"][:2] == ["-m", "services.players.goalie"] and "--strength" in old["goalie"]
    assert old["defender"][:2] == ["-m", "services.players.defender"]
    r = old["receiver"]
    assert r[r.index("--shot") + 1] == "farthest"


def test_peer_topology_links_the_learners_to_the_trainer():
    cmds = commands(TrainingConfig(topology="peer"), "tcp/127.0.0.1:6000", trainer_endpoint="tcp/127.0.0.1:6001")
    t, k, d = cmds["trainer"], cmds["kicker"], cmds["defender"]
    assert t[t.index("--listen") + 1] == "tcp/127.0.0.1:6001"
    # the learners link to the trainer for their reports (peers do not route); the trainer learns who
    # left from the server's roster events, so the opponents need no link to it
    assert "tcp/127.0.0.1:6001" in k and "tcp/127.0.0.1:6001" not in d


@pytest.mark.parametrize("bad", [dict(experiment=9), dict(episodes=0), dict(goalie_strength=2.0),
                                 dict(defender_strength=-0.1), dict(seed=-1), dict(experiment="1"),
                                 dict(opponents="mystery"), dict(opponents="planner", defender_args=("--dash-power=50",))])
def test_bad_run_configs_are_one_line_config_errors(bad):
    with pytest.raises(ConfigError) as info:
        RunConfig(**bad)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("bad", [dict(topology="mesh"), dict(run_id="a b"), dict(connect="nonsense"),
                                 dict(setup_cycles=0), dict(uplink="tcp/127.0.0.1:1", connect="tcp/127.0.0.1:2")])
def test_bad_training_configs_are_one_line_config_errors(bad):
    with pytest.raises(ConfigError) as info:
        TrainingConfig(**bad)
    assert "\n" not in str(info.value)


def test_the_study_passes_every_run_parameter_to_its_trials():
    from pathlib import Path

    from services.run_config import StudyConfig, run_config_from_args
    from services.study.launcher import parser

    study = StudyConfig(Path("s"), experiments=(1, 3), trials=2,
                        run=RunConfig(episodes=7, seed=5, defender_strength=0.5, goalie_strength=0.25, frozen=True))
    trials = study.trial_runs()
    assert [(t.experiment, t.trial, t.seed) for t in trials] == [(1, 0, 1005), (1, 1, 1006), (3, 0, 3005),
                                                                 (3, 1, 3006)]
    for t in trials:   # the flags a trial gets parse back into the same RunConfig in freekick train
        assert run_config_from_args(parser().parse_args(t.flags())) == t


def test_children_get_the_lean_zenoh_runtime_unless_the_user_sets_one(monkeypatch):
    from common.bus import LEAN_RUNTIME
    from services.study.launcher import child_env

    monkeypatch.delenv("ZENOH_RUNTIME", raising=False)
    assert child_env()["ZENOH_RUNTIME"] == LEAN_RUNTIME
    monkeypatch.setenv("ZENOH_RUNTIME", "(app: (worker_threads: 2))")
    assert child_env()["ZENOH_RUNTIME"] == "(app: (worker_threads: 2))"
