"""Golden behaviour of the agents and the trainer: a deterministic in-process game
(services/offline_game.py: the real roles on the server's Simulation, every message through the wire
codecs) must send the same commands, byte for byte, as the code it was recorded with.

A speed change of the agents, the world model, the skills, the learners, the trainer or the codec
must keep these digests.  A change of behaviour must record new ones (``python -m
tests.services.test_offline_game`` prints them) and say why in its commit.  The bus itself is tested
black-box elsewhere (test_training.py, test_agents.py); here it is left out on purpose, because the
arrival order of a real lockstep makes a game irreproducible bit for bit.
"""

from __future__ import annotations

import pytest

from services.offline_game import ROLES, play_game

EPISODES = 100
#: (experiment, fullstate) -> digest, recorded at the commit that added this test
GOLDEN = {
    (1, False): "6ea7deb963f8f717c753621503972d035cd3fe286bbcfec8d4c00656b77e656c",
    (2, True): "ac6de2d8d6c3429577a2cc5a9ed17870e1358bd9be5603cb3dd3434bed7d7342",
    (3, False): "454711c7d7da07ffe16ae4a131389b7c3828d6a7e49b4ac9aa0057bddc8a6efc",
    (4, False): "abc24c6b4934b0cc1e6d300804157989d1546f621b3c83ca8f0acc15b48ac1ce",
}


@pytest.mark.parametrize("experiment,fullstate", sorted(GOLDEN))
def test_game_sends_the_recorded_commands(experiment: int, fullstate: bool) -> None:
    r = play_game(episodes=EPISODES, experiment=experiment, fullstate=fullstate, seed=3)
    assert r.episodes == EPISODES
    assert r.digest == GOLDEN[(experiment, fullstate)]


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
