"""Golden behaviour of the agents and the trainer: a deterministic in-process game
(services/study/offline_game.py: the real roles on the server's Simulation, every message through the wire
codecs) must send the same commands, byte for byte, as the code it was recorded with.

A speed change of the agents, the world model, the skills, the learners, the trainer or the codec
must keep these digests.  A change of behaviour must record new ones (``python -m
tests.study.test_offline_game`` prints them) and say why in its commit.  The bus itself is tested
black-box elsewhere (test_training.py, test_agents.py); here it is left out on purpose, because the
arrival order of a real lockstep makes a game irreproducible bit for bit.
"""

from __future__ import annotations

import pytest

from services.players.trilearn import TrilearnKnobs
from services.study.offline_game import ROLES, play_game

EPISODES = 100
#: (experiment, fullstate) -> digest against the default (trilearn) opponents at their default knobs and
#: the receiver's Trilearn shot, recorded with the commit that made them the default
GOLDEN = {
    (1, False): "c285fcc2e006e352e53c995e496cb3908d7ccc756aee254e928c48578ec439e7",
    (2, True): "14f6378731cebdaa9717f73f5a5a887fc44d90e6de439dabec1551e14d71bddd",
    (3, False): "0be16b32d1e9556f2f8b662bf1db52430bb24c5b419a6558571fde6180b1bef8",
    (4, False): "b3940b48777cab48af720da05201d9030a474b9d56de5a38f5ca77b26ce4f0a3",
}
#: (experiment, seed, goalie knobs, defender knobs) -> digest: the trilearn opponents' other code paths
#: (reaction delays, weaker dashes, searches, fumbled catches)
GOLDEN_KNOBS = {
    (1, 3, (2, 0.95, 70.0, 0.5), (3, 0.95, 60.0, 1.0)): "db4d2fe8a8c1129384e90f450878234b693bc42ebcad0540d84c53d13c8fb5f5",
    (3, 5, (1, 0.5, 100.0, 0.8), (0, 0.5, 100.0, 1.0)): "f9b3769d549d4b4f767efd86e5b44a79ae379ea175adae65d9f4c705ddb30e3d",
}
#: (experiment, fullstate) -> digest against the planner opponents (``opponents="planner"``) at the
#: launcher's default strengths and the receiver's old shot (``shot="farthest"``), recorded at the
#: commit that added this test: bit-identical since
GOLDEN_PLANNER = {
    (1, False): "6ea7deb963f8f717c753621503972d035cd3fe286bbcfec8d4c00656b77e656c",
    (2, True): "ac6de2d8d6c3429577a2cc5a9ed17870e1358bd9be5603cb3dd3434bed7d7342",
    (3, False): "454711c7d7da07ffe16ae4a131389b7c3828d6a7e49b4ac9aa0057bddc8a6efc",
    (4, False): "abc24c6b4934b0cc1e6d300804157989d1546f621b3c83ca8f0acc15b48ac1ce",
}
#: (experiment, fullstate, seed, defender strength, goalie strength) -> digest: the planner opponents'
#: other strengths (other code paths: reaction delays, weaker dashes, shorter look-ahead); the same digests
#: come out of the code of commit 9f8cf6c, before the speed work, with this harness
GOLDEN_STRENGTHS = {
    (4, False, 3, 0.3, 0.5): "ac6bd022e9d4c0b09948e567641d41ebfa753547ad3297c08cdf3c35b546e6fb",
    (1, False, 3, 0.0, 0.0): "1003c06056fd001761258798305da92a657d3fdd83c5e1e9fd66a12dcf3dfc87",
    (3, True, 5, 1.0, 0.8): "dd57615d528092b98cb416f16ea16774ee5ff90ad5595c28e1089798e74ee435",
}


def knobs_game(case: tuple):
    experiment, seed, g, d = case
    return play_game(episodes=EPISODES, experiment=experiment, seed=seed,
                     knobs={"goalie": TrilearnKnobs(*g), "defender": TrilearnKnobs(*d)})


@pytest.mark.parametrize("experiment,fullstate", sorted(GOLDEN))
def test_game_sends_the_recorded_commands(experiment: int, fullstate: bool) -> None:
    r = play_game(episodes=EPISODES, experiment=experiment, fullstate=fullstate, seed=3)
    assert r.episodes == EPISODES
    assert r.digest == GOLDEN[(experiment, fullstate)]


@pytest.mark.parametrize("case", sorted(GOLDEN_KNOBS))
def test_game_at_other_knobs_sends_the_recorded_commands(case: tuple) -> None:
    assert knobs_game(case).digest == GOLDEN_KNOBS[case]


@pytest.mark.parametrize("experiment,fullstate", sorted(GOLDEN_PLANNER))
def test_game_against_the_planner_opponents_sends_the_recorded_commands(experiment: int, fullstate: bool) -> None:
    r = play_game(episodes=EPISODES, experiment=experiment, fullstate=fullstate, seed=3, opponents="planner")
    assert r.episodes == EPISODES
    assert r.digest == GOLDEN_PLANNER[(experiment, fullstate)]


@pytest.mark.parametrize("case", sorted(GOLDEN_STRENGTHS))
def test_game_at_other_strengths_sends_the_recorded_commands(case: tuple) -> None:
    experiment, fullstate, seed, defender, goalie = case
    r = play_game(episodes=EPISODES, experiment=experiment, fullstate=fullstate, seed=seed,
                  strength={"defender": defender, "goalie": goalie}, opponents="planner")
    assert r.digest == GOLDEN_STRENGTHS[case]


def test_game_is_deterministic_and_sensitive() -> None:
    a = play_game(episodes=10, seed=3)
    assert play_game(episodes=10, seed=3).digest == a.digest
    assert play_game(episodes=10, seed=4).digest != a.digest     # other initial weights, other placements
    assert play_game(episodes=10, seed=3, server_seed=8).digest != a.digest   # other noise
    assert set(a.seconds) == set(ROLES) and all(v > 0 for v in a.seconds.values())
    assert len(a.rows) == 10 and all(r.startswith("1,0,") for r in a.rows)


if __name__ == "__main__":
    for (exp, fs) in sorted(GOLDEN):
        print(f"    ({exp}, {fs}): {play_game(episodes=EPISODES, experiment=exp, fullstate=fs, seed=3).digest!r},")
    for case in sorted(GOLDEN_KNOBS):
        print(f"    {case}: {knobs_game(case).digest!r},")
    for (exp, fs) in sorted(GOLDEN_PLANNER):
        r = play_game(episodes=EPISODES, experiment=exp, fullstate=fs, seed=3, opponents="planner")
        print(f"    ({exp}, {fs}): {r.digest!r},")
    for (exp, fs, seed, d, g) in sorted(GOLDEN_STRENGTHS):
        r = play_game(episodes=EPISODES, experiment=exp, fullstate=fs, seed=seed, strength={"defender": d, "goalie": g},
                      opponents="planner")
        print(f"    ({exp}, {fs}, {seed}, {d}, {g}): {r.digest!r},")


def test_rows_log_the_policys_concentration():
    """Each row carries both learners' max pi and entropy of the episode's policy over the 35 cells."""
    import csv
    import math

    from services.study.offline_game import play_game
    from services.trainer.trainer import COLUMNS

    res = play_game(episodes=6, experiment=1, seed=3)
    for row in csv.DictReader(res.rows, fieldnames=COLUMNS):
        for role in ("kicker", "receiver"):
            top, ent = float(row[f"{role}_max_pi"]), float(row[f"{role}_entropy"])
            assert 1 / 35 <= top <= 1.0 and 0.0 <= ent <= math.log(35) + 1e-9


def test_what_if_hooks_give_exact_state_to_the_named_players_only_and_adapt_the_agents() -> None:
    """play_game's ``adapt`` and ``exact`` (benchmarks/opponent_checks.py): the named players decode
    senses that carry the true state, the others not; an adapted (frozen) learner keeps its weights."""
    from services.trainer.trainer import COLUMNS

    seen: dict[str, list[bool]] = {}

    def adapt(agents):
        for pid, agent in agents.items():
            act = agent.act

            def spy(sense, pid=pid, act=act):
                seen.setdefault(pid, []).append(sense.full is not None)
                return act(sense)
            agent.act = spy
        for pid in ("l1", "l2"):
            agents[pid].frozen = True

    r = play_game(episodes=8, experiment=1, seed=5, adapt=adapt, exact=frozenset({"r1"}))
    assert seen["r1"] and all(seen["r1"])
    assert not any(seen["l1"]) and not any(seen["l2"]) and not any(seen["r2"])
    wk = [COLUMNS.index(f"wk{j}") for j in range(1, 5)]
    assert len({tuple(line.split(",")[i] for i in wk) for line in r.rows}) == 1, "a frozen kicker's weights moved"
    with pytest.raises(ValueError, match="unknown players"):
        play_game(episodes=1, exact=frozenset({"r9"}))


def test_the_observe_hook_sees_every_cycle_and_leaves_the_game_unchanged() -> None:
    """play_game's ``observe(sim)`` (opponent_checks --details) runs after every cycle and reads the server's
    state; the game it watches is the same game, and a longer setup is another one."""
    seen: list[int] = []
    plain = play_game(episodes=3, experiment=1, seed=5)
    watched = play_game(episodes=3, experiment=1, seed=5, observe=lambda sim: seen.append(sim.look()["cycle"]))
    assert watched.digest == plain.digest and seen == list(range(1, plain.cycles + 1))
    assert play_game(episodes=3, experiment=1, seed=5, setup_cycles=5).digest != plain.digest
