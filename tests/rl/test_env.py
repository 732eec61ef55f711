"""FreeKickEnv over the real processes: PettingZoo's API and seed tests, the Gymnasium checker,
both action levels, validation and clean shutdown.  Each test starts its own process sets (a
few seconds each on a loaded machine); the episodes themselves take milliseconds."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

from services.rl import EnvConfig, EnvError, FreeKickEnv
from services.rl.gym_wrapper import KickerEnv
from services.run_config import ConfigError
from tests.conftest import REPO


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:   # a zombie is gone for our purposes
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except OSError:
        return False


def _children(env: FreeKickEnv) -> list[int]:
    return [p.pid for p in env._res.procs.supervisor.children.values()]


def test_parallel_api_cells():
    env = FreeKickEnv()
    try:
        parallel_api_test(env, num_cycles=5)
    finally:
        env.close()


def test_parallel_api_low_fullstate_four_agents():
    env = FreeKickEnv(agents=("l1", "l2", "r1", "r2"), action_level="low", observation="fullstate")
    try:
        parallel_api_test(env, num_cycles=60)
        assert "catch" in env.action_space("r1").spaces and "catch" not in env.action_space("r2").spaces
    finally:
        env.close()


def test_parallel_seed_low():
    parallel_seed_test(lambda: FreeKickEnv(action_level="low"), num_cycles=60)


def test_seeded_episodes_repeat_and_differ_by_seed():
    env = FreeKickEnv(reward_fn=lambda o: 1.0 if o.passed else 0.0)
    try:
        runs = {}
        for seed in (5, 6, 5):
            obs, _ = env.reset(seed=seed)
            rows = [obs["l1"]["self"].copy()]
            for cell in (20, 3, 33):
                _, rew, term, trunc, info = env.step({"l1": cell, "l2": cell})
                assert term["l1"] and not trunc["l1"] and info["l1"]["outcome"]
                assert rew["l1"] == float(info["l1"]["pass"])   # the user's reward_fn
                rows.append((rew["l1"], info["l1"]["outcome"]))
                env.reset()
            runs.setdefault(seed, []).append(rows)
        first, again = runs[5]
        assert np.array_equal(first[0], again[0]) and first[1:] == again[1:]
        assert not np.array_equal(first[0], runs[6][0][0])
    finally:
        env.close()


def test_gym_wrapper_passes_check_env():
    env = KickerEnv()
    try:
        check_env(env, skip_render_check=True)
    finally:
        env.close()


def test_gym_wrapper_with_the_scripted_receiver():
    with pytest.raises(ConfigError):
        KickerEnv(action_level="low", teammate="follow")
    env = KickerEnv(teammate="follow")
    try:
        obs, info = env.reset(seed=4)
        assert obs in env.observation_space and "situation" in info
        _, reward, terminated, truncated, info = env.step(20)
        assert terminated and not truncated and reward in (-30.0, 5.0, 100.0) and info["outcome"]
    finally:
        env.close()


def test_bad_config_and_actions():
    with pytest.raises(ConfigError):
        EnvConfig(agents=("l1", "r2"))          # the cell level is the learners'
    with pytest.raises(ConfigError):
        EnvConfig(agents=("x9",))
    with pytest.raises(ConfigError):
        EnvConfig(action_level="joystick")
    with pytest.raises(ConfigError, match="unknown server parameters"):
        EnvConfig(server_params={"say_msg_sise": 12})
    wide = FreeKickEnv(action_level="low", server_params={"say_msg_size": 12})
    assert wide.action_space("l1")["say"].max_length == 12   # the spaces follow the server's parameters
    env = FreeKickEnv(action_level="low")
    try:
        env.reset(seed=1)
        with pytest.raises(ValueError, match="outside its action space"):
            env.step({"l1": {"body": 1, "dash": np.array([500.0, 0.0], np.float32)}})
        with pytest.raises(ValueError, match="outside its action space"):
            env.step({"l1": {"say": "x" * 11}})       # longer than say_msg_size
        with pytest.raises(ValueError, match="outside its action space"):
            env.step({"l1": {"say": "a,b"}})          # ',' is not in the say alphabet
        with pytest.raises(ValueError, match="unknown keys"):
            env.step({"l1": {"jump": 1}})
        # a valid say reaches the teammate: it is in its observation of the next cycle
        obs, *_ = env.step({"l1": {"say": "hello"}})
        assert list(obs["l2"]["hear_from"]) == [1, 0] and obs["l2"]["hear_msg"] == ("hello", "")
        obs, *_ = env.step({})
        assert list(obs["l2"]["hear_from"]) == [0, 0]
    finally:
        env.close()


def test_close_and_several_envs_leave_no_process():
    a, b = FreeKickEnv(), FreeKickEnv()
    try:
        a.reset(seed=1)
        b.reset(seed=1)
        assert a.run_id != b.run_id
        pids = _children(a) + _children(b)
        assert all(_alive(p) for p in pids)
        a.step({"l1": 0, "l2": 0})
    finally:
        a.close()
        b.close()
    assert not any(_alive(p) for p in pids)
    with pytest.raises(RuntimeError):
        a.step({"l1": 0, "l2": 0})


@pytest.mark.parametrize("how", ["exception", "sigint", "sigkill"])
def test_no_process_left_when_the_user_process_dies(how, tmp_path):
    script = textwrap.dedent(f"""
        import os, signal, sys, time
        from services.rl import FreeKickEnv
        env = FreeKickEnv()
        env.reset(seed=2)
        print(" ".join(str(p.pid) for p in env._res.procs.supervisor.children.values()), flush=True)
        how = {how!r}
        if how == "exception":
            raise SystemExit("boom")
        time.sleep(60)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True,
                            env={**os.environ, "PYTHONPATH": str(REPO)})
    try:
        line = proc.stdout.readline()
        pids = [int(p) for p in line.split()]
        assert pids, "the env did not start"
        if how == "sigint":
            proc.send_signal(signal.SIGINT)
        elif how == "sigkill":
            proc.kill()
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    end = time.monotonic() + 15
    while time.monotonic() < end and any(_alive(p) for p in pids):
        time.sleep(0.1)
    assert not any(_alive(p) for p in pids)


def test_a_lost_process_is_an_env_error():
    env = FreeKickEnv(step_timeout=20)
    try:
        env.reset(seed=3)
        env._res.procs.supervisor.children["server"].kill()
        with pytest.raises(EnvError, match="server"):
            for _ in range(100):
                env.step({"l1": 0, "l2": 0})
                env.reset()
    finally:
        env.close()
