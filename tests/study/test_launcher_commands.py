"""The launcher's process command lines (no processes started here)."""

import pytest

from services.study.launcher import LaunchError, TrainingConfig, commands


def test_embedded_topology_server_hosts_the_router_with_no_half_time():
    cmds = commands(TrainingConfig(experiment=3, trial=2, seed=9, run_id="r1"), "tcp/127.0.0.1:5555")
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
    cfg = TrainingConfig(connect="tcp/127.0.0.1:7447", frozen=True, defender_strength=0.3, fullstate=True)
    cmds = commands(cfg, cfg.connect)
    assert all("--lowlatency" not in c for c in cmds.values())
    assert "--frozen" in cmds["kicker"] and "--frozen" in cmds["receiver"] and "--frozen" not in cmds["trainer"]
    assert cmds["defender"][cmds["defender"].index("--strength") + 1] == "0.3"
    assert "--fullstate" in cmds["server"]
    assert cfg.run() == "e1t0s0"


def test_peer_topology_links_the_learners_to_the_trainer():
    cmds = commands(TrainingConfig(topology="peer"), "tcp/127.0.0.1:6000", trainer_endpoint="tcp/127.0.0.1:6001")
    t, k, d = cmds["trainer"], cmds["kicker"], cmds["defender"]
    assert t[t.index("--listen") + 1] == "tcp/127.0.0.1:6001"
    # every player links to the trainer: peers do not route, and the trainer judges presence by the tokens
    assert "tcp/127.0.0.1:6001" in k and "tcp/127.0.0.1:6001" in d


@pytest.mark.parametrize("bad", [dict(experiment=9), dict(episodes=0), dict(topology="mesh"), dict(run_id="a b"),
                                 dict(goalie_strength=2.0), dict(connect="nonsense")])
def test_bad_configs_are_one_line_launch_errors(bad):
    with pytest.raises(LaunchError) as info:
        TrainingConfig(**bad).validate()
    assert "\n" not in str(info.value)


def test_children_get_the_lean_zenoh_runtime_unless_the_user_sets_one(monkeypatch):
    from common.bus import LEAN_RUNTIME
    from services.study.launcher import child_env

    monkeypatch.delenv("ZENOH_RUNTIME", raising=False)
    assert child_env()["ZENOH_RUNTIME"] == LEAN_RUNTIME
    monkeypatch.setenv("ZENOH_RUNTIME", "(app: (worker_threads: 2))")
    assert child_env()["ZENOH_RUNTIME"] == "(app: (worker_threads: 2))"
