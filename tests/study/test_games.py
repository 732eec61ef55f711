"""Batched games (``--games N``): a game's result is the same alone or batched, byte for byte.

Real processes on a real router on loopback (``freekick train`` hosts it): game k of
``freekick train --games N --seed S --trial T`` writes the episodes.csv of
``freekick train --seed S+k --trial T+k``, for N = 1 and N = 4; with ``--game-run E:T:S`` once per
game, game k writes that of ``freekick train --experiment E --trial T --seed S`` (games of other
experiments in one batch, as a study packs them).  Below, the batch transport's codec
and the server's refusal of a client of the other transport, without the bus.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import msgpack
import pytest

from common.batch import (
    MAX_GAMES,
    encode_batch,
    pack_batch,
    pack_many,
    pack_one,
    unpack_batch,
    unpack_many,
    unpack_one,
)
from common.keys import Keys, id_from_batch_key
from common.protocol import DecodeError, InitRequest, PlayerCmd, decode, encode
from services.run_config import ConfigError, RunConfig
from services.study.launcher import TrainingConfig, commands
from sim_server.batch import decode_batch
from sim_server.params import ServerParams
from sim_server.server import SimServer
from sim_server.wire import decode_player_cmd
from tests.conftest import REPO, child_env
from tests.sim.test_server_loop import _Sample, _Session

EPISODES = 30
SEED = 5


def _train(out: Path, *extra: str, seed: int = SEED, trial: int = 0, experiment: int = 1,
           timeout: float = 300) -> None:
    r = subprocess.run([sys.executable, "-m", "services.cli", "train", "--experiment", str(experiment), "--episodes",
                        str(EPISODES), "--seed", str(seed), "--trial", str(trial), "--out", str(out),
                        "--progress", "0", *extra],
                       cwd=REPO, env=child_env(), capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, r.stderr[-3000:]


@pytest.fixture(scope="module")
def alone(tmp_path_factory):
    """``alone(experiment, trial, seed)``: the directory of ``freekick train`` run alone with those,
    run once for the module (the tests below share the runs they both compare with)."""
    runs: dict[tuple[int, int, int], Path] = {}

    def run(experiment: int, trial: int, seed: int) -> Path:
        if (experiment, trial, seed) not in runs:
            out = tmp_path_factory.mktemp(f"alone-e{experiment}t{trial}s{seed}")
            _train(out, experiment=experiment, seed=seed, trial=trial)
            runs[experiment, trial, seed] = out
        return runs[experiment, trial, seed]

    return run


def _same_as_alone(game: Path, alone: Path, what: str) -> None:
    rows = (alone / "episodes.csv").read_bytes()
    assert rows.count(b"\n") == EPISODES + 1
    assert (game / "episodes.csv").read_bytes() == rows, f"{what}; {_replays(game)}; alone: {_replays(alone)}"


@pytest.mark.parametrize("games", [1, 4])
def test_every_game_of_a_batch_logs_what_it_logs_alone(tmp_path, alone, games):
    _train(tmp_path / "batch", "--games", str(games))
    for k in range(games):
        _same_as_alone(tmp_path / "batch" / f"game-{k}", alone(1, k, SEED + k), f"game {k}")


def test_a_batch_of_games_of_other_experiments_trials_and_seeds(tmp_path, alone):
    """``--game-run E:T:S`` once per game (how a study packs any trials in one run): each game logs
    what ``freekick train --experiment E --trial T --seed S`` logs alone, whatever the run's own flags."""
    games = [(1, 0, SEED), (3, 2, 9)]
    specs = [a for e, t, s in games for a in ("--game-run", f"{e}:{t}:{s}")]
    _train(tmp_path / "batch", "--games", "2", *specs)
    for k, game in enumerate(games):
        _same_as_alone(tmp_path / "batch" / f"game-{k}", alone(*game), f"game {k} {game}")


def _replays(out: Path) -> str:
    """What makes a run not replay from its seed: a cycle that timed out on a starved machine (the
    server or a player lost, an episode aborted and played again; docs/services.md, Supervision)."""
    s = json.loads((out / "summary.json").read_text())
    return f"aborted {s.get('aborted')}, server lost {s.get('server_lost')}"


def test_the_launcher_gives_each_process_every_games_part():
    cfg = TrainingConfig(RunConfig(seed=7, trial=2), out=Path("O"), games=3)
    cmds = commands(cfg, "tcp/127.0.0.1:5555")
    s = cmds["server"]
    assert s[s.index("--games") + 1] == "3" and s[s.index("--game-seeds") + 1] == "7002,8003,9004"
    t = cmds["trainer"]
    assert [t[i + 1] for i, a in enumerate(t) if a == "--game-out"] == ["O/game-0", "O/game-1", "O/game-2"]
    assert [t[i + 1] for i, a in enumerate(t) if a == "--game-run-id"] == ["e1t2s7", "e1t3s8", "e1t4s9"]
    k = cmds["kicker"]
    assert "--state" not in k and [k[i + 1] for i, a in enumerate(k) if a == "--game-state"] == \
        ["O/game-0/state_kicker.jsonl", "O/game-1/state_kicker.jsonl", "O/game-2/state_kicker.jsonl"]
    assert all(cmds[n][cmds[n].index("--games") + 1] == "3" for n in ("receiver", "defender", "goalie"))
    assert "--games" not in commands(TrainingConfig(), "tcp/127.0.0.1:5555")["server"]


def test_the_launcher_gives_every_process_that_plays_them_the_games_runs():
    from services.run_config import GameSpec

    specs = (GameSpec(1, 0, 5), GameSpec(3, 2, 9))
    cfg = TrainingConfig(RunConfig(seed=7, trial=2), out=Path("O"), games=2, game_specs=specs)
    assert [(r.experiment, r.trial, r.seed) for r in cfg.game_runs()] == [(1, 0, 5), (3, 2, 9)]
    assert cfg.game_labels() == ["e1t0s5", "e3t2s9"]
    cmds = commands(cfg, "tcp/127.0.0.1:5555")
    assert cmds["server"][cmds["server"].index("--game-seeds") + 1] == "5000,9002"
    for name in ("trainer", "kicker", "receiver", "defender", "goalie"):   # the trilearn opponents draw from them
        assert [cmds[name][i + 1] for i, a in enumerate(cmds[name]) if a == "--game-run"] == ["1:0:5", "3:2:9"]
    planner = commands(TrainingConfig(RunConfig(opponents="planner"), games=2, game_specs=specs), "tcp/127.0.0.1:5")
    assert "--game-run" not in planner["defender"] + planner["goalie"] and "--game-run" in planner["kicker"]
    assert "--game-run" not in commands(TrainingConfig(RunConfig(), games=2), "tcp/127.0.0.1:5")["kicker"]


@pytest.mark.parametrize("argv, message", [
    (["--games", "2", "--game-run", "1:0:5"], r"--game-run must be given once per game \(2\), got 1"),
    (["--game-run", "1:0:5"], r"--game-run needs? --games"),
    (["--games", "1", "--game-run", "5:0:5"], r"--game-run EXPERIMENT must be one of 1 2 3 4, got 5"),
    (["--games", "1", "--game-run", "1:-1:5"], r"--game-run TRIAL must be at least 0, got -1"),
    (["--games", "1", "--game-run", "1:0"], r"--game-run must be EXPERIMENT:TRIAL:SEED \(three integers\), got '1:0'"),
    (["--games", "1", "--game-run", "1:x:5"], r"EXPERIMENT:TRIAL:SEED \(three integers\), got '1:x:5'"),
])
def test_bad_game_runs_are_one_line_and_exit_2(tmp_path, capsys, argv, message):
    from services.players.trilearn_goalie import main as goalie_main
    from services.study.launcher import train_main
    from services.trainer.trainer import main as trainer_main

    for main in (train_main, trainer_main, goalie_main):   # the launcher, the trainer, a player: one parser
        assert main([*argv, "--run", "r"] if main is not train_main else [*argv, "--out", str(tmp_path)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and re.search(message, err[0]), err


@pytest.mark.parametrize("bad", [dict(games=0), dict(games=2, game_outs=("a",)), dict(game_outs=("a",)),
                                 dict(games=2, game_outs=("a", "a")), dict(games=2, game_run_ids=("x", "bad id"))])
def test_bad_game_options_are_config_errors(bad):
    with pytest.raises(ConfigError):
        TrainingConfig(**bad)


def test_a_batch_payload_is_every_games_single_payload():
    cmds = [encode({"cycle": 3, "body": ["dash", float(k)]}) for k in range(4)]
    got = decode_batch(pack_batch(cmds), 4, decode_player_cmd)
    assert got.cycle == 3 and [c.body for c in got.games] == [["dash", float(k)] for k in range(4)]
    assert unpack_batch(pack_batch(cmds), 4) == cmds
    for bad in (b"\xc1", msgpack.packb(cmds[:3]), msgpack.packb({"cycle": 3}), msgpack.packb(["x"] * 4),
                pack_batch([*cmds[:3], b"junk"]), pack_batch([*cmds[:3], encode({"cycle": 4})])):
        assert isinstance(decode_batch(bad, 4, decode_player_cmd), DecodeError)
    same = [encode({"cycle": 3})] * 3 + [b"junk"]   # equal parts are decoded once: the same cmds, the same error
    assert [c.body for c in decode_batch(pack_batch(same[:3] + cmds[:1]), 4, decode_player_cmd).games] == \
        [None, None, None, ["dash", 0.0]]
    assert decode_batch(pack_batch(same), 4, decode_player_cmd).reason.startswith("game 3: ")
    msgs = [PlayerCmd(3, ["dash", 1.5], 10.0, "wide", "hi").to_wire(), PlayerCmd(3), {"cycle": 3, "cmds": []}]
    assert encode_batch(msgs) == pack_batch([encode(m) for m in msgs])
    assert unpack_one(pack_one(2, b"x"), 4) == (2, b"x")
    assert isinstance(unpack_one(pack_many([(1, b"a"), (2, b"b")]), 4), DecodeError)   # one item only
    assert isinstance(unpack_one(pack_one(4, b"x"), 4), DecodeError)
    # a cycle's reports in one message; one report is pack_one's bytes, so either reader takes it
    assert pack_one(2, b"x") == pack_many([(2, b"x")]) == msgpack.packb([2, b"x"], use_bin_type=True)
    assert unpack_many(pack_many([(0, b"a"), (3, b"b"), (0, b"c")]), 4) == [(0, b"a"), (3, b"b"), (0, b"c")]
    for bad in (b"\xc1", msgpack.packb([]), msgpack.packb([1, b"a", 2]), msgpack.packb({"0": b"a"}),
                pack_many([(1, b"a"), (4, b"b")]), msgpack.packb([1, "text"]), msgpack.packb([True, b"a"]),
                msgpack.packb([0, b"a"] * (MAX_GAMES + 1))):
        assert isinstance(unpack_many(bad, 4), DecodeError)
    keys = Keys("r")
    assert id_from_batch_key(keys.batch_cmd("l2")) == "l2" and id_from_batch_key(keys.cmd("l2")) is None


def test_a_server_refuses_a_client_of_the_other_transport():
    one = SimServer(_Session(), "g", ServerParams({"half_time": -1}), seed=1)
    batch = SimServer(_Session(), "g", ServerParams({"half_time": -1}), game_seeds=[1, 2])
    with one.sim_lock, one.lock, batch.sim_lock, batch.lock:
        assert not one._join(InitRequest(1, "trainer", games=2)).ok
        assert not batch._join(InitRequest(1, "trainer")).ok
        assert "--games 2" in batch._join(InitRequest(1, "trainer", games=3)).error
        assert batch._join(InitRequest(1, "player", "l", 1, "kicker", games=2)).ok
        assert one._join(InitRequest(1, "player", "l", 1, "kicker")).ok
    assert decode(encode(InitRequest(1, "trainer")), InitRequest).games is None
    assert decode(encode(InitRequest(1, "trainer", games=4)), InitRequest).games == 4
    assert isinstance(decode(msgpack.packb({"protocol": 1, "client": "trainer", "games": 0}), InitRequest),
                      DecodeError)
    # a single-game cmd on a batch server is dropped (counted): the batch keys are its transport
    batch._on_cmd(_Sample("fk/g/player/l1/cmd", encode({"cycle": 0})))
    assert batch.counters["malformed"] + batch.counters["unjoined"] == 1 and not batch.pending


def test_a_study_deals_any_trials_to_its_units():
    from services.run_config import StudyConfig
    from services.study.packing import pack_trials, unit_flags, unit_name

    study = StudyConfig(out=Path("S"), experiments=(1, 2), trials=5, run=RunConfig(seed=11), games=None, jobs=2)
    trials = study.trial_runs()
    # the default: one unit per job, an even share each, across experiments
    assert study.packing_games(len(trials)) == 5 and replace(study, jobs=3).packing_games(len(trials)) == 4
    assert replace(study, jobs=1).packing_games(400) == MAX_GAMES and replace(study, games=3).packing_games(10) == 3
    # dealt like cards: every unit holds its share of each experiment, each unit in study order
    two = pack_trials(trials, 5)
    assert [[t.name for t in u] for u in two] == [
        ["exp1_trial00", "exp1_trial02", "exp1_trial04", "exp2_trial01", "exp2_trial03"],
        ["exp1_trial01", "exp1_trial03", "exp2_trial00", "exp2_trial02", "exp2_trial04"]]
    assert [unit_name(u) for u in two] == ["exp1_trial00-exp2_trial03", "exp1_trial01-exp2_trial04"]
    units = pack_trials(trials, 3)   # at most 3 each, as even as can be: 3, 3, 2, 2
    assert [len(u) for u in units] == [3, 3, 2, 2]
    assert [unit_name(u) for u in units] == ["exp1_trial00-exp2_trial03", "exp1_trial01-exp2_trial04",
                                             "exp1_trial02-exp2_trial01", "exp1_trial03-exp2_trial02"]
    assert sorted((t for u in units for t in u), key=trials.index) == trials
    assert all(list(u) == sorted(u, key=trials.index) for u in units)
    # resume: the complete trials (exp1 trial 1, exp2 trial 3) are not run again; the rest is packed anew, gaps and all
    todo = [t for t in trials if (t.experiment, t.trial) not in ((1, 1), (2, 3))]
    gapped = pack_trials(todo, study.packing_games(len(todo)))
    assert [[t.name for t in u] for u in gapped] == [["exp1_trial00", "exp1_trial03", "exp2_trial00", "exp2_trial02"],
                                                     ["exp1_trial02", "exp1_trial04", "exp2_trial01", "exp2_trial04"]]
    assert [unit_name(u) for u in pack_trials(trials, 1)] == [t.name for t in trials]
    assert pack_trials([], 4) == []
    flags = unit_flags(units[0], Path("S/runs"), lambda t: f"s11-e{t.experiment}t{t.trial}")
    assert flags[flags.index("--games") + 1] == "3" and flags[flags.index("--seed") + 1] == "1011"
    assert [flags[i + 1] for i, a in enumerate(flags) if a == "--game-out"] == \
        ["S/runs/exp1_trial00", "S/runs/exp1_trial04", "S/runs/exp2_trial03"]
    assert [flags[i + 1] for i, a in enumerate(flags) if a == "--game-run-id"] == ["s11-e1t0", "s11-e1t4", "s11-e2t3"]
    assert "--games" not in unit_flags(units[1][:1], Path("S/runs"), str)
    mixed = unit_flags(gapped[0][1:], Path("S/runs"), str)   # each game's trial, given explicitly
    assert [mixed[i + 1] for i, a in enumerate(mixed) if a == "--game-run"] == ["1:3:1014", "2:0:2011", "2:2:2013"]
    assert mixed[mixed.index("--out") + 1] == "S/runs/exp1_trial03-exp2_trial02"


def test_a_game_retires_two_cycles_after_its_trainers_stop():
    from sim_server.batch import RETIRE_AFTER, BatchSim, batch_transport

    params = ServerParams({"half_time": -1})
    bsim = BatchSim(params, [1, 2, 3])
    for side, unum in (("l", 1), ("r", 1)):
        bsim.join(side, unum)
    t = batch_transport(Keys("g"), msgpack.Packer(use_bin_type=True), 3)
    stop_cycle = 4
    for _ in range(stop_cycle):
        bsim.begin_step()
        bsim.end_step()
    bsim.begin_step()
    assert bsim.trainer_cmds([[], [["say", {"ev": "stop"}]], [["say", {"ev": "go", "ep": 1}]]]) == []
    bsim.end_step()
    assert bsim.live == [True, True, True]   # the players hear the stop in this cycle's sense
    bsim.begin_step()
    bsim.end_step()
    assert bsim.cycle == stop_cycle + RETIRE_AFTER and bsim.live == [True, False, True] and bsim.retired == 1
    frozen = bsim.games[1].cycle
    senses = t.encode_senses(bsim, ["l1", "r1"])
    assert [unpack_batch(s, 3)[1] for s in senses] == [None, None]
    assert unpack_batch(t.encode_look(bsim), 3)[1] is None
    parts = [encode({"cycle": bsim.cycle, "body": ["dash", 50.0]}), None, encode({"cycle": bsim.cycle})]
    got = decode_batch(pack_batch(parts), 3, decode_player_cmd)
    assert got.cycle == bsim.cycle and got.games[1] is None
    bsim.begin_step()
    assert bsim.player_cmd("l1", got) == []
    # a non-nil cmd for a retired game is ignored, and so is its trainer's
    bsim.player_cmd("r1", decode_batch(pack_batch([parts[2], parts[0], parts[2]]), 3, decode_player_cmd))
    bsim.trainer_cmds([[], [["move", "ball", 0.0, 0.0]], []])
    bsim.end_step()
    assert bsim.games[1].cycle == frozen and bsim.games[0].cycle == bsim.cycle
    assert isinstance(decode_batch(pack_batch([None, None, None]), 3, decode_player_cmd), DecodeError)
    assert encode_batch([PlayerCmd(3), None]) == pack_batch([encode(PlayerCmd(3)), None])

