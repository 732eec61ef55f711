"""``freekick replay FILE --rcg OUT.rcg``: our .rcg follows rcssserver 19's own logs record by record.

The shared samples (shared/rcg-samples: v5 and v6 written by rcssserver 19.0.0) and our export of a
real game are parsed with the same reader (sim_server.rcg.read_rcg); the header, the parameter
records, the show entries (same fields in the same order), playmode, team and msg must match in form.
"""

from __future__ import annotations

import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

from sim_server.rcg import read_rcg
from tests.conftest import REPO, child_env, shared_dir
from tests.sim.small_game import write_game_log

PLAY_MODES = {"before_kick_off", "time_over", "play_on", "kick_off_l", "kick_off_r", "kick_in_l", "kick_in_r",
              "free_kick_l", "free_kick_r", "corner_kick_l", "corner_kick_r", "goal_kick_l", "goal_kick_r",
              "goal_l", "goal_r", "drop_ball", "offside_l", "offside_r", "catch_fault_l", "catch_fault_r",
              "free_kick_fault_l", "free_kick_fault_r", "back_pass_l", "back_pass_r"}


def sample(version: int) -> Path:
    return shared_dir() / "rcg-samples" / f"sample-v{version}.rcg"


def is_num(a) -> bool:
    try:
        float(a)
        return True
    except (TypeError, ValueError):
        return False


def shape(x):
    """The form of a parsed record: lists by head atom and length, atoms as num / hex / name."""
    if isinstance(x, list):
        head = x[0] if x and isinstance(x[0], str) and not is_num(x[0]) else None
        return ("(", head, tuple(shape(e) for e in x))
    if x.startswith("0x"):
        int(x, 16)
        return "hex"
    return "num" if is_num(x) else "name"


def entry_shape(e):
    """A show player entry's form, with the state as a number (rcssserver writes 0 for an empty slot)."""
    return tuple("num" if s == "hex" else s for s in shape(e)[2])


def load(path: Path):
    version, records = read_rcg(path)
    return version, list(records)


def export(tmp_path: Path, version: int) -> Path:
    log = write_game_log(tmp_path / "game.fkl")
    out = tmp_path / f"ours-v{version}.rcg"
    r = subprocess.run([sys.executable, "-m", "services.cli", "replay", str(log), "--rcg", str(out),
                        "--rcg-version", str(version)], capture_output=True, text=True, timeout=60,
                       env=child_env(), cwd=REPO)
    assert r.returncode == 0, r.stderr
    return out


@pytest.mark.parametrize("version", [5, 6])
def test_our_rcg_records_follow_rcssserver_19s(tmp_path, version):
    theirs_v, theirs = load(sample(version))
    ours_v, ours = load(export(tmp_path, version))
    assert theirs_v == ours_v == version
    # the same opening: server_param, player_param, the 18 player types, then the first playmode and team
    head = [r[0] for r in theirs[:22]]
    assert [r[0] for r in ours[:22]] == head == ["server_param", "player_param", *["player_type"] * 18,
                                                   "playmode", "team"]
    assert ours[22][0] == theirs[22][0] == "show"
    # ... and the same closing: the result message, then the final team line
    assert [r[0] for r in ours[-2:]] == [r[0] for r in theirs[-2:]] == ["msg", "team"]
    assert set(Counter(r[0] for r in ours)) == set(Counter(r[0] for r in theirs))
    # parameter records: the same names in the same order, values numbers or strings as theirs
    for i in range(20):
        assert [p[0] for p in ours[i][1:]] == [p[0] for p in theirs[i][1:]], ours[i][0]
        assert [shape(p[1]) for p in ours[i][1:]] == [shape(p[1]) for p in theirs[i][1:]], ours[i][0]
    game_log_version = dict((p[0], p[1]) for p in ours[0][1:])["game_log_version"]
    assert game_log_version == str(version)
    # show: time, the ball, 22 player slots in their order, each entry with their fields in their order
    their_shows = [r for r in theirs if r[0] == "show"]
    our_shows = [r for r in ours if r[0] == "show"]
    assert len(our_shows) == 60
    their_entries = {entry_shape(e) for s in their_shows for e in s[3:]}
    their_ball = {shape(s[2]) for s in their_shows}
    slots = [e[0] for e in their_shows[0][3:]]
    assert len(slots) == 22
    on_field = 0
    for s in our_shows:
        assert is_num(s[1]) and shape(s[2]) in their_ball
        assert [e[0] for e in s[3:]] == slots
        for e in s[3:]:
            assert entry_shape(e) in their_entries, e
            on_field += int(e[2], 16) & 0x1
    assert on_field == 4 * 60
    goalies = {e[0][0] + e[0][1] for s in our_shows for e in s[3:] if int(e[2], 16) & 0x8}
    assert goalies == {"r1"}
    assert any(int(e[2], 16) & 0x2 for s in our_shows for e in s[3:]), "a kick shows in the state"
    # playmode, team, msg: their forms
    for r in ours:
        if r[0] == "playmode":
            assert len(r) == 3 and r[1].isdigit() and r[2] in PLAY_MODES
        elif r[0] == "team":
            assert shape(r) == shape(next(t for t in theirs if t[0] == "team"))
        elif r[0] == "msg":
            assert shape(r) == shape(theirs[-2]) and r[3].startswith('"(result ')
    modes = [r[2] for r in ours if r[0] == "playmode"]
    assert "free_kick_l" in modes and "play_on" in modes
    # times never go back; a playmode comes before the show of its cycle
    times = [int(r[1]) for r in ours if r[0] in ("show", "playmode", "team", "msg")]
    assert times == sorted(times)


def test_rcg_of_a_file_that_is_not_a_game_log_is_one_line_and_exit_2(tmp_path):
    r = subprocess.run([sys.executable, "-m", "services.cli", "replay", str(sample(6)), "--rcg",
                        str(tmp_path / "x.rcg")], capture_output=True, text=True, timeout=60, env=child_env(), cwd=REPO)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "not a freekick game log" in r.stderr
    assert not (tmp_path / "x.rcg").exists()
