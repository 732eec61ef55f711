"""The viewer without a browser: game-log index, the learners' panel, command-line errors."""

from __future__ import annotations

import socket
import subprocess
import sys

import pytest

from services.learning import Learner, Situation
from services.viewer.episodes import KEEP, EpisodeTracker, trainer_says
from services.viewer.gamelog import GameLog
from tests.conftest import REPO, child_env
from tests.sim.small_game import write_game_log


def view(*args: str, timeout: float = 30) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "services.cli", "view", *args], capture_output=True, text=True,
                          timeout=timeout, env=child_env(), cwd=REPO)


def test_game_log_index_seek_and_trail(tmp_path):
    log = GameLog.open(write_game_log(tmp_path / "g.fkl", cycles=50))
    assert len(log) == 50 and log.cycles == list(range(50))
    assert log.index_of(20) == 20 and log.index_of(-5) == 0 and log.index_of(10_000) == 49
    f = log.frame(10)
    assert f["cycle"] == 10 and f["index"] == 10 and f["count"] == 50
    assert {p["id"] for p in f["players"]} == {"l1", "l2", "r1", "r2"}
    assert 1 <= len(f["trail"]) <= 11 and f["trail"][-1] == [round(f["ball"][0], 2), round(f["ball"][1], 2)]


def test_a_torn_game_log_ends_before_the_torn_record(tmp_path):
    path = write_game_log(tmp_path / "g.fkl", cycles=30)
    path.write_bytes(path.read_bytes()[:-7])
    assert len(GameLog.open(path)) == 29


def test_the_panel_computes_the_learners_policy_from_their_reports():
    tr = EpisodeTracker()
    pos = {"l1": (28.0, 3.0), "l2": (40.0, -5.0), "r1": (50.0, 0.0), "r2": (44.0, 1.0), "ball": (28.5, 3.0)}
    weights = [12.0, 25.0, 18.0, 9.0, None]
    tr.on_say({"ev": "setup", "ep": 4, "exp": 1, "trial": 0}, pos)
    tr.on_say({"ev": "end", "ep": 4, "outcome": "GOAL", "pass": 1, "shot": 1, "reward": 100}, pos)
    tr.on_report("l1", {"ep": 4, "cell": 33, "weights": weights, "teammate": [20.0, 20.0, 20.0, 20.0]})
    tr.on_report("l2", {"ep": 4, "cell": 17, "weights": weights, "teammate": [20.0, 20.0, 20.0, 20.0]})
    tr.on_say({"ev": "setup", "ep": 5, "exp": 1, "trial": 0}, pos)
    tr.on_say({"ev": "go", "ep": 5}, pos)
    snap = tr.snapshot()
    assert snap["last"]["ep"] == 4 and snap["last"]["outcome"] == "GOAL"
    assert snap["last"]["cells"] == {"kicker": 33, "receiver": 17}
    cur = snap["current"]
    assert cur["ep"] == 5 and cur["phase"] == "play"
    pi = cur["policy"]["kicker"]
    assert len(pi) == 35 and abs(sum(pi) - 1) < 1e-3
    # the same policy as the learner's own for those weights and that situation
    ref = Learner("kicker", 1, seed=0, teammate_id=None, weights=[12.0, 25.0, 18.0, 9.0, 0.0])
    want = ref.policy(Situation(kicker=pos["l1"], receiver=pos["l2"], opponents=(pos["r1"], pos["r2"]),
                                ball=pos["ball"]))
    assert max(abs(a - b) for a, b in zip(pi, want, strict=True)) < 1e-4


def test_reports_that_come_before_their_episodes_says_still_give_its_cells_and_policy():
    """The says are drained from a ring at the page's pace, the reports arrive by callback: a whole
    episode (its setup, go, end and both reports) can pass between two polls, so the reports of
    episode 5 are in before the tracker has seen its setup (the browser test's flaky "?" cells)."""
    tr = EpisodeTracker()
    pos = {"l1": (28.0, 3.0), "l2": (40.0, -5.0), "r1": (50.0, 0.0), "r2": (44.0, 1.0), "ball": (28.5, 3.0)}
    weights = [12.0, 25.0, 18.0, 9.0, None]
    for ep, cells in ((4, (33, 17)), (5, (21, 8))):
        tr.on_report("l1", {"ep": ep, "cell": cells[0], "weights": weights, "teammate": [20.0] * 4})
        tr.on_report("l2", {"ep": ep, "cell": cells[1], "weights": weights, "teammate": [20.0] * 4})
    for ev in ({"ev": "setup", "ep": 5, "exp": 1, "trial": 0}, {"ev": "go", "ep": 5}):
        tr.on_say(ev, pos)
    assert len(tr.snapshot()["current"]["policy"]["kicker"]) == 35   # from the report of episode 4
    tr.on_say({"ev": "end", "ep": 5, "outcome": "GOAL", "pass": 1, "shot": 1, "reward": 100}, pos)
    tr.on_say({"ev": "setup", "ep": 6, "exp": 1, "trial": 0}, pos)
    snap = tr.snapshot()
    assert snap["last"]["ep"] == 5 and snap["last"]["cells"] == {"kicker": 21, "receiver": 8}
    assert snap["current"]["ep"] == 6 and snap["current"]["cells"] == {}
    for ep in range(7, 7 + 3 * KEEP):   # the kept reports stay bounded
        tr.on_report("l1", {"ep": ep, "cell": 1, "weights": weights})
    assert len(tr._by_ep["l1"]) == KEEP


def test_a_second_of_episodes_between_two_polls_still_finds_each_episodes_cells():
    """At the default of one frame a second, a run's 20-50 episodes of reports are in before the
    viewer drains their says (the browser test's "?" cells with 16 reports kept)."""
    tr = EpisodeTracker()
    pos = {"l1": (28.0, 3.0), "l2": (40.0, -5.0), "r1": (50.0, 0.0), "r2": (44.0, 1.0), "ball": (28.5, 3.0)}
    weights = [12.0, 25.0, 18.0, 9.0, None]
    episodes = range(5, 55)
    for ep in episodes:
        tr.on_report("l1", {"ep": ep, "cell": ep % 32, "weights": weights, "teammate": [20.0] * 4})
        tr.on_report("l2", {"ep": ep, "cell": (ep + 7) % 32, "weights": weights, "teammate": [20.0] * 4})
    for ep in episodes:
        for ev in ({"ev": "setup", "ep": ep, "exp": 1, "trial": 0}, {"ev": "go", "ep": ep},
                   {"ev": "end", "ep": ep, "outcome": "GOAL", "pass": 1, "shot": 1, "reward": 100}):
            tr.on_say(ev, pos)
        last = tr.snapshot()["last"]
        assert last["ep"] == ep and last["cells"] == {"kicker": ep % 32, "receiver": (ep + 7) % 32}, ep


def test_a_batched_runs_panel_takes_game_0s_reports_only():
    from types import SimpleNamespace

    from common.batch import pack_one
    from common.protocol import encode
    from services.viewer.live import LiveSource
    from tests.stand_in import StandInSession

    source = LiveSource(StandInSession(), "tcp/127.0.0.1:1", run="batched")
    source.episodes.on_say({"ev": "setup", "ep": 3, "exp": 1, "trial": 0}, {})

    def report(game: int, pid: str, cell: int):
        payload = SimpleNamespace(to_bytes=lambda: pack_one(game, encode({"ep": 3, "cell": cell, "weights": [1.0] * 5})))
        return SimpleNamespace(payload=payload, key_expr=f"fk/batched/batch/player/{pid}/report")

    source._on_batch_report(report(1, "l1", 30))   # game 1's: not the game shown
    source._on_batch_report(report(0, "l1", 12))
    source._on_batch_report(report(0, "l2", 7))
    source._on_batch_report(SimpleNamespace(payload=SimpleNamespace(to_bytes=lambda: b"\xc1"),
                                            key_expr="fk/batched/batch/player/l2/report"))
    assert source.episodes.snapshot()["current"]["cells"] == {"kicker": 12, "receiver": 7}
    source.close()


def test_trainer_says_are_picked_from_a_trainer_cmd():
    cmd = {"cycle": 9, "cmds": [["move", "ball", 1.0, 2.0], ["say", {"ev": "go", "ep": 3}], ["say", "text"]]}
    assert trainer_says(cmd) == [{"ev": "go", "ep": 3}]
    assert trainer_says({"cycle": 1, "cmds": []}) == [] and trainer_says(b"junk") == []


@pytest.mark.parametrize("args, says", [
    ((), "give a game log FILE"),
    (("--run", "bad id!", "--connect", "tcp/127.0.0.1:9"), "bad run id"),
    (("x.fkl", "--run", "r"), "not both"),
    (("--port", "notanumber", "x.fkl"), "--port"),
])
def test_bad_arguments_are_one_line_and_exit_2(args, says):
    r = view(*args)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and says in r.stderr, r.stderr
    assert r.stderr.startswith("freekick view: error: ")


def test_a_file_that_is_not_a_game_log_is_exit_2(tmp_path):
    bad = tmp_path / "notes.txt"
    bad.write_text("hello\n")
    r = view(str(bad), "--port", "0")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "not a freekick game log" in r.stderr
    r = view(str(tmp_path / "missing.fkl"), "--port", "0")
    assert r.returncode == 2 and "cannot read" in r.stderr


def test_a_port_in_use_is_exit_2(tmp_path):
    log = write_game_log(tmp_path / "g.fkl", cycles=5)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        r = view(str(log), "--port", str(s.getsockname()[1]))
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "in use" in r.stderr, r.stderr
