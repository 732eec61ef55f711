"""Training runs over a real zenoh router, the real sim server and real player/trainer processes."""

from __future__ import annotations

import csv
import json
import math
import os
import threading
import time
from dataclasses import replace

from common.bus import BusConfig, close_quietly, open_session
from common.keys import Keys, id_from_key
from common.protocol import PROTOCOL_VERSION, ErrorMsg, InitRequest, PlayerCmd, decode, unpack_map
from services.learning import encode_weights
from services.learning.codec import max_error
from services.players.kicker import Kicker
from services.players.process import PlayerLink, join
from services.players.receiver import Receiver
from services.run_config import RunConfig
from services.study.launcher import TrainingConfig, run_training
from services.trainer.trainer import COLUMNS
from tests.players.scripted import ScriptedPlayer, players_on_bus

OUTCOMES = {"GOAL", "CAPTURED_BY_DEFENSE", "OUT_OF_BOUNDS", "OUT_OF_TIME", "SHOT_MISSED", "SHOT_SAVED", "OFFSIDE"}
REWARD = {(0, 0): -30.0, (1, 0): 5.0, (1, 1): 100.0}


def rows(out):
    with open(out / "episodes.csv", newline="") as f:
        return list(csv.DictReader(f))


def weights(row, prefix):
    return [float(row[f"{prefix}{j}"]) if row[f"{prefix}{j}"] else None for j in range(1, 6)]


def test_thirty_episode_run_then_resume_without_duplicates(router, tmp_path):
    out = tmp_path / "run"
    cfg = TrainingConfig(RunConfig(experiment=1, episodes=20, trial=1, seed=3), out=out, connect=router,
                         run_id="t30", progress=0, timeout=90)
    run_training(cfg)
    first = rows(out)
    assert [int(r["episode"]) for r in first] == list(range(20))
    state = json.loads((out / "state_kicker.jsonl").read_text().splitlines()[-1])
    assert state["episode"] == 19
    # a second launch with the same directory continues after the last logged episode
    cfg = replace(cfg, run=replace(cfg.run, episodes=30))
    run_training(cfg)
    got = rows(out)
    assert list(got[0].keys()) == COLUMNS
    assert [int(r["episode"]) for r in got] == list(range(30))
    assert got[:20] == first
    for r in got:
        assert r["outcome"] in OUTCOMES
        p, s = int(r["pass"]), int(r["shot"])
        assert float(r["reward"]) == REWARD[(p, s)]
        assert 0 <= int(r["kicker_cell"]) < 35 and 0 <= int(r["receiver_cell"]) < 35
        assert 1 <= int(r["cycles"]) <= 50
        wk, wr = weights(r, "wk"), weights(r, "wr")
        assert all(w is not None for w in wk[:4] + wr[:4]) and wk[4] is None and wr[4] is None   # exp 1: no U5
    # the resumed learners continued from their saved weights: one update step apart, not a new draw
    for prefix in ("wk", "wr"):
        w19, w20 = weights(got[19], prefix), weights(got[20], prefix)
        bound = 0.1 * abs(float(got[20]["reward"])) / 10.0 * 10.0 + 1e-3
        assert all(abs(a - b) <= bound for a, b in zip(w19[:4], w20[:4], strict=True)), (w19, w20)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["episodes"] == 30 and summary["start_episode"] == 20 and summary["complete"] is True
    assert 0.0 <= summary["pass_rate"] <= 1.0 and summary["cycles_per_s"] > 0


class Rogue:
    """A real extra player that talks every cycle: r3 says a well-formed receiver weight message
    (wrong sender), l3 says a garbled kicker message on even cycles only."""

    role, goalie, done = "rogue", False, False

    def __init__(self, pid: str):
        self.pid = pid
        self.report_fn = None
        self.fake = encode_weights([99.0, 99.0, 99.0, 99.0], "receiver")[0]
        good = encode_weights([1.0, 2.0, 3.0, 4.0], "kicker")[0]
        self.garbled = good[:4] + ("x" if good[4] != "x" else "y") + good[5:]
        self.said = 0

    def act(self, sense) -> PlayerCmd:
        for h in sense.hear:
            if h.sender == "trainer" and isinstance(h.msg, dict) and h.msg.get("ev") == "stop":
                self.done = True
        cmd = PlayerCmd(sense.cycle)
        if self.pid == "r3":
            cmd.say = self.fake
        elif sense.cycle % 2 == 0:
            cmd.say = self.garbled
        self.said += cmd.say is not None
        return cmd


def test_weight_messages_reach_the_teammate_on_schedule_and_foreign_says_change_nothing(router, tmp_path):
    run = "tsay"
    keys = Keys(run)
    session = open_session(BusConfig(connect=[router]))
    reports: dict[tuple[str, int], dict] = {}
    say_errors: list[tuple[str, ErrorMsg]] = []
    stop = threading.Event()
    links = []

    def on_report(sample):
        msg = unpack_map(sample.payload.to_bytes())
        pid = id_from_key(str(sample.key_expr))
        if isinstance(msg, dict) and pid in ("l1", "l2"):
            reports[(pid, msg["ep"])] = msg

    def on_error(sample):
        err = decode(sample.payload.to_bytes(), ErrorMsg)
        if err and err.command == "say":
            say_errors.append((id_from_key(str(sample.key_expr)), err))

    subs = [session.declare_subscriber(keys.report_all, on_report),
            session.declare_subscriber(f"fk/{run}/player/*/error", on_error)]
    rogues = [Rogue("r3"), Rogue("l3")]

    def start_rogues():
        for rg in rogues:
            links.append(PlayerLink(session, keys, rg.pid, rg, stop))
            join(session, keys, InitRequest(PROTOCOL_VERSION, "player", rg.pid[0], int(rg.pid[1:]), "rogue",
                                            token=True), 30.0, stop, links[-1].cmd)

    t = threading.Thread(target=start_rogues, daemon=True)
    t.start()
    try:
        out = tmp_path / "say"
        run_training(TrainingConfig(RunConfig(experiment=2, episodes=21, seed=11), out=out, connect=router, run_id=run,
                                    progress=0, timeout=90))
        t.join(10)
        got = rows(out)
        assert len(got) == 21
        assert all(rg.said > 0 for rg in rogues)
        # learners' say messages were within the limits: the server refused none of theirs
        assert not [e for pid, e in say_errors if pid in ("l1", "l2")]
        # the receiver's weights at the start of episode 0 and 10 reached the kicker's model, and back
        initial = {"l1": Kicker("l", 1, experiment=2, seed=11).learner.weights[:4],
                   "l2": Receiver("l", 2, experiment=2, seed=11).learner.weights[:4]}
        for learner, mate, prefix in (("l1", "l2", "wr"), ("l2", "l1", "wk")):
            for ep, mate_w in ((0, initial[mate]), (10, weights(got[9], prefix)[:4])):
                rep = reports[(learner, ep)]
                model = rep["teammate"]
                assert all(w is None or not math.isclose(w, 99.0, rel_tol=0.01) for w in model), model
                for m, w in zip(model, mate_w, strict=True):
                    assert (m is None) == (w is None)
                    if w is not None:
                        assert abs(m - w) <= max_error(w) + 1e-4, (learner, ep, model, mate_w)
                assert rep["teammate_updates"] >= (1 if ep == 0 else 2)
            # the model is stale between the marks: episode 9 still holds what was said at episode 0
            assert reports[(learner, 9)]["teammate"] == reports[(learner, 0)]["teammate"]
    finally:
        stop.set()
        for lk in links:
            lk.close()
        for s in subs:
            s.undeclare()
        close_quietly(session)


# ------------------------------------------------------------------------------------------------
# Scripted situations: the real trainer judges, scripted players act, the real server plays.
# ------------------------------------------------------------------------------------------------
SITUATIONS = [
    # 0: a hard kick straight at an empty goal -> GOAL
    {"ball": [44.0, 0.0], "l1": [43.5, 0.0, 0.0], "l2": [35.0, 15.0], "r1": [50.0, 25.0], "r2": [40.0, -25.0]},
    # 1: a pass straight at the defender, who kicks it away -> CAPTURED_BY_DEFENSE
    {"ball": [30.0, 0.0], "l1": [29.5, 0.0, 0.0], "l2": [35.0, 15.0], "r1": [51.0, 5.0], "r2": [40.0, 0.0, 180.0]},
    # 2: a kick over the touch line -> OUT_OF_BOUNDS
    {"ball": [30.0, 28.0], "l1": [29.5, 28.0, 0.0], "l2": [35.0, 10.0], "r1": [51.0, 0.0], "r2": [45.0, -10.0]},
    # 3: nobody kicks -> OUT_OF_TIME
    {"ball": [30.0, 0.0], "l1": [29.5, 0.0, 0.0], "l2": [35.0, 10.0], "r1": [51.0, 0.0], "r2": [45.0, -10.0]},
]
KICKS = {0: (100.0, 0.0), 1: (60.0, 0.0), 2: (100.0, 90.0), 3: None}
EXPECTED = ["GOAL", "CAPTURED_BY_DEFENSE", "OUT_OF_BOUNDS", "OUT_OF_TIME"]


class Scripted(ScriptedPlayer):
    """A scripted player: the kicker kicks (power, dir) once after "go"; the defender kicks the ball
    away whenever it is within reach; everybody else stands still."""

    def act(self, sense) -> PlayerCmd:
        self.follow_trainer(sense)
        cmd = PlayerCmd(sense.cycle)
        ball = sense.ball
        near = ball is not None and ball.dist <= 1.0
        if self.pid == "l1" and self.go and not self.kicked and near and KICKS[self.episode] is not None:
            power, direction = KICKS[self.episode]
            cmd.body = ["kick", power, direction]
            self.kicked = True
        elif self.pid == "r2" and self.go and near:
            cmd.body = ["kick", 100.0, 180.0]
        return cmd


def test_outcomes_of_scripted_situations_are_judged_right(router, spawn, tmp_path):
    run = "tscript"
    placements = tmp_path / "placements.json"
    placements.write_text(json.dumps(SITUATIONS))
    out = tmp_path / "scripted"
    server = spawn("-m", "sim_server", "--run", run, "--connect", router, "--synch", "--seed", "5",
                   "--param", "half_time=-1")
    trainer = spawn("-m", "services.trainer", "--run", run, "--connect", router, "--episodes", str(len(SITUATIONS)),
                    "--out", str(out), "--placements", str(placements), "--progress", "0", "--join-wait", "30")
    players = [Scripted("l1"), Scripted("l2"), Scripted("r1", goalie=True), Scripted("r2")]
    with players_on_bus(router, run, {pl.pid: pl for pl in players}):
        rc = trainer.wait(timeout=60)
        assert rc == 0, trainer.stderr.read()
        got = rows(out)
        assert [r["outcome"] for r in got] == EXPECTED, [(r["outcome"], r["by"], r["cycles"]) for r in got]
        assert got[1]["by"] == "r2"
        assert int(got[3]["cycles"]) == 50
        assert [float(r["reward"]) for r in got] == [100.0, -30.0, -30.0, -30.0]
        # nobody reports: the row still comes, with empty learner fields
        assert got[0]["wk1"] == "" and got[0]["kicker_cell"] == ""
        assert server.poll() is None


def test_bad_input_to_the_commands_is_one_line_and_exit_2(spawn, tmp_path):
    cases = [
        ["-m", "services.trainer", "--run", "x", "--connect", "tcp/127.0.0.1:1", "--episodes", "zero"],
        ["-m", "services.players.kicker", "--run", "x", "--connect", "tcp/127.0.0.1:1", "--experiment", "7"],
        ["-m", "services.players.goalie", "--run", "x", "--connect", "tcp/127.0.0.1:1", "--strength", "1.5"],
        ["-m", "services.players.defender", "--run", "bad run", "--connect", "tcp/127.0.0.1:1"],
        ["-m", "services.players.trilearn_goalie", "--run", "x", "--connect", "tcp/127.0.0.1:1",
         "--catch-probability", "2"],
        ["-m", "services.players.trilearn_defender", "--run", "x", "--connect", "tcp/127.0.0.1:1",
         "--reaction-delay", "soon"],
        ["-m", "services.players.receiver", "--run", "x", "--connect", "tcp/127.0.0.1:1", "--shot", "lob"],
        ["-m", "services.study.launcher", "--opponents", "mystery", "--out", str(tmp_path)],
        ["-m", "services.study.launcher", "--opponents", "planner", "--goalie-arg=--dash-power=50",
         "--out", str(tmp_path)],
        ["-m", "services.players.receiver", "--run", "x", "--connect", "nonsense"],
        ["-m", "services.study.launcher", "--experiment", "5", "--out", str(tmp_path)],
        ["-m", "services.study.launcher", "--topology", "mesh", "--out", str(tmp_path)],
        ["-m", "services.study.launcher", "--episodes", "2", "--out", "/proc/no/such/dir"],
        ["-m", "services.trainer", "--run", "x", "--connect", "tcp/127.0.0.1:1", "--out", "/proc/no/such"],
        ["-m", "services.players.kicker", "--run", "x", "--connect", "tcp/127.0.0.1:1", "--init-weights", "1,2,3"],
    ]
    for args in cases:
        p = spawn(*args)
        _, err = p.communicate(timeout=30)
        assert p.returncode == 2, (args, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in err, (args, err)


def test_sigterm_stops_every_child_and_keeps_the_log(spawn, tmp_path):
    out = tmp_path / "sig"
    p = spawn("-m", "services.study.launcher", "--episodes", "2000", "--out", str(out), "--progress", "0",
              "--run-id", "tsig")
    csv_path = out / "episodes.csv"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (not csv_path.exists() or len(csv_path.read_text().splitlines()) < 4):
        time.sleep(0.1)
    assert csv_path.exists() and len(csv_path.read_text().splitlines()) >= 4
    p.terminate()
    _, err = p.communicate(timeout=30)
    assert p.returncode == 130, err
    kept = rows(out)
    assert len(kept) >= 3 and [int(r["episode"]) for r in kept] == list(range(len(kept)))
    # no child left behind: the run's processes are gone (their liveliness would keep the server waiting)
    import subprocess
    ps = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout
    assert "--run tsig" not in ps


def test_each_topology_runs_a_short_training(tmp_path):
    for topology in ("embedded", "router", "peer"):
        out = tmp_path / topology
        run_training(TrainingConfig(RunConfig(episodes=4), out=out, topology=topology, run_id=f"top-{topology}", progress=0,
                                    timeout=60))
        got = rows(out)
        assert [int(r["episode"]) for r in got] == [0, 1, 2, 3], topology
        assert all(r["wk1"] != "" for r in got), topology


def test_two_runs_share_one_router_without_mixing_and_fullstate_works(router, tmp_path):
    results: dict[str, Exception | None] = {}

    def go(name, **kw):
        try:
            run_training(TrainingConfig(RunConfig(episodes=5, **kw), out=tmp_path / name, connect=router, run_id=name,
                                        progress=0, timeout=90))
            results[name] = None
        except Exception as exc:  # reported below
            results[name] = exc

    threads = [threading.Thread(target=go, args=("shareA",), kwargs={"seed": 1}),
               threading.Thread(target=go, args=("shareB",), kwargs={"seed": 2, "fullstate": True, "experiment": 4})]
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    assert results == {"shareA": None, "shareB": None}
    a, b = rows(tmp_path / "shareA"), rows(tmp_path / "shareB")
    assert [r["run"] for r in a] == ["shareA"] * 5 and [r["run"] for r in b] == ["shareB"] * 5
    assert [r["experiment"] for r in b] == ["4"] * 5
    # experiment 4: the kicker uses U1 U2 U3 U5 (no w4), the receiver U2 U3 U4 U5 (no w1)
    assert all(r["wk4"] == "" and r["wk5"] != "" and r["wr1"] == "" and r["wr5"] != "" for r in b)


def test_trainer_gives_up_when_the_players_do_not_join(router, spawn, tmp_path):
    spawn("-m", "sim_server", "--run", "tlonely", "--connect", router, "--synch")
    t0 = time.monotonic()
    trainer = spawn("-m", "services.trainer", "--run", "tlonely", "--connect", router, "--episodes", "3",
                    "--out", str(tmp_path), "--join-wait", "1.5", "--progress", "0")
    _, err = trainer.communicate(timeout=30)
    assert trainer.returncode == 1 and "did not join" in err and "Traceback" not in err
    assert time.monotonic() - t0 < 20
    assert rows(tmp_path) == []   # the log exists (header only) and no episode was played


def test_a_launcher_killed_hard_leaves_no_orphans(spawn, tmp_path):
    import signal
    import subprocess
    p = spawn("-m", "services.study.launcher", "--episodes", "2000", "--out", str(tmp_path / "k"), "--progress", "0",
              "--run-id", "tkill9")
    csv_path = tmp_path / "k" / "episodes.csv"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (not csv_path.exists() or len(csv_path.read_text().splitlines()) < 2):
        time.sleep(0.1)
    p.send_signal(signal.SIGKILL)
    p.wait(timeout=10)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        ps = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout
        if "--run tkill9" not in ps:
            break
        time.sleep(0.2)
    assert "--run tkill9" not in ps


def test_run_linked_to_a_study_router_is_reachable_through_it_and_pinned(router, tmp_path):
    """``--uplink``: the run hosts its own router (its lockstep stays local) linked to ``router``;
    a client of ``router`` alone reaches the run's server; ``--cpu`` pins every process of the run."""
    from common.protocol import StatusReply
    from services.study.launcher import available_cpus

    cpu = max(available_cpus())
    out = tmp_path / "linked"
    cfg = TrainingConfig(RunConfig(experiment=1, episodes=400, trial=0, seed=5), out=out, run_id="linked1",
                         uplink=router, cpu=cpu, progress=0, timeout=120)
    errors: list[BaseException] = []

    def run():
        try:
            run_training(cfg)
        except BaseException as exc:  # reported below
            errors.append(exc)

    before = os.sched_getaffinity(0)
    t = threading.Thread(target=run, daemon=True)
    t.start()
    session = open_session(BusConfig(connect=[router]))
    try:
        keys = Keys("linked1")
        status = None
        deadline = time.monotonic() + 30
        while status is None and time.monotonic() < deadline and t.is_alive():
            for reply in session.get(keys.status, timeout=2.0):
                if reply.ok is not None:
                    msg = decode(reply.ok.payload.to_bytes(), StatusReply)
                    if msg and len(msg.participants) >= 5 and msg.cycle > 0:
                        status = msg
            if status is None:
                time.sleep(0.2)
        assert status is not None, f"no status of the linked run through the study router ({errors})"
        pids = [int(p) for p in os.listdir("/proc") if p.isdigit()]
        pinned = []
        for pid in pids:
            try:
                cmdline = open(f"/proc/{pid}/cmdline", "rb").read()
            except OSError:
                continue
            if b"linked1" in cmdline and b"sim_server" in cmdline:
                pinned.append(os.sched_getaffinity(pid))
        assert pinned == [{cpu}]
    finally:
        close_quietly(session)
        t.join(timeout=150)
    assert not errors
    assert os.sched_getaffinity(0) == before   # run_training gave the calling process its CPUs back
    assert len(rows(out)) == 400
