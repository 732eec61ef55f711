"""The parameter table, config files, and the command lines' handling of bad input (exit 2, one line)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from sim_server.params import DEFAULTS, RCSSSERVER_DEFAULTS, ServerParams, load_config, parse_assignment
from tests.conftest import REPO, child_env


def test_table_has_rcssserver_names_and_defaults() -> None:
    p = ServerParams()
    assert len(RCSSSERVER_DEFAULTS) == 203
    assert (p.ball_decay, p.kickable_margin, p.say_msg_size, p.hear_max, p.drop_ball_time) == (0.94, 0.7, 10, 1, 100)
    assert (p.inertia_moment, p.player_speed_max, p.catch_ban_cycle, p.half_time) == (5.0, 1.05, 5, 300)
    assert p.synch_mode is True and p.synch_timeout_ms == 1000  # freekick's documented changes
    assert p.as_dict().keys() == DEFAULTS.keys()


def test_assignments_are_typed_and_checked() -> None:
    assert parse_assignment("ball_decay=0.9") == ("ball_decay", 0.9)
    assert parse_assignment("server::half_time=-1") == ("half_time", -1)
    assert parse_assignment("use_offside=false") == ("use_offside", False)
    assert parse_assignment("inertia_moment=4") == ("inertia_moment", 4.0)
    for bad, word in (("nosuch=1", "unknown"), ("half_time=abc", "integer"), ("ball_decay=nan", "finite"),
                      ("use_offside=maybe", "true or false"), ("ball_decay", "name=value")):
        with pytest.raises(ValueError, match=word):
            parse_assignment(bad)


def test_deterministic_zeroes_the_noise() -> None:
    p = ServerParams({"deterministic": True})
    assert (p.kick_rand, p.ball_rand, p.player_rand, p.self_pos_noise, p.self_dir_noise) == (0, 0, 0, 0, 0)


def test_config_json_and_toml(tmp_path) -> None:
    j = tmp_path / "a.json"
    j.write_text('{"ball_decay": 0.9, "server::half_time": -1}')
    assert load_config(j) == {"ball_decay": 0.9, "half_time": -1}
    t = tmp_path / "b.toml"
    t.write_text("[server]\nuse_offside = false\nkick_rand = 0\n")
    assert load_config(t) == {"use_offside": False, "kick_rand": 0.0}
    bad = tmp_path / "c.toml"
    bad.write_text("use_offside = = 1")
    with pytest.raises(ValueError, match="not valid toml"):
        load_config(bad)
    unknown = tmp_path / "d.json"
    unknown.write_text('{"nosuch": 1}')
    with pytest.raises(ValueError, match="unknown server parameter 'nosuch'"):
        load_config(unknown)


def run_module(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True, timeout=30,
                          env=child_env(), cwd=REPO)


@pytest.mark.parametrize("args, word", [
    (["--run", "x", "--connect", "tcp/127.0.0.1:1", "--param", "nosuch=1"], "nosuch"),
    (["--run", "x", "--connect", "tcp/127.0.0.1:1", "--param", "ball_decay=fast"], "ball_decay"),
    (["--run", "x", "--connect", "tcp/127.0.0.1:1", "--config", "/nonexistent/p.json"], "cannot read config"),
    (["--run", "bad run!", "--connect", "tcp/127.0.0.1:1"], "run id"),
    (["--connect", "tcp/127.0.0.1:1"], "--run"),
    (["--run", "x", "--connect", "tcp/nonsense"], "endpoint"),
    (["--run", "x", "--synch", "--realtime"], "not allowed"),
    (["--run", "x", "--seed", "abc"], "seed"),
])
def test_server_bad_input_is_one_line_and_exit_2(args: list[str], word: str) -> None:
    env_run = run_module("sim_server", *args)
    assert env_run.returncode == 2, env_run.stderr
    lines = env_run.stderr.strip().splitlines()
    assert len(lines) == 1 and word in lines[0] and "Traceback" not in env_run.stderr


@pytest.mark.parametrize("make, word", [(None, "cannot read"), ("garbage", "not a freekick game log")])
def test_replay_bad_input_is_one_line_and_exit_2(tmp_path, make, word) -> None:
    path = tmp_path / "log.msgpack"
    if make:
        path.write_bytes(b"\x93\x01\x02\x03")
    res = run_module("sim_server.replay", str(path), "--summary")
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and word in lines[0]
