"""How ``freekick reproduce`` packs its trials into batched runs (``--games``).

A *unit* is one ``freekick train`` child: one trial as before, or up to ``--games`` trials played as
the games of one batched run (``freekick train --games N``, docs/protocol-extensions.md).  Each game
of a unit is given its trial's experiment, trial number and seed explicitly (``--game-run E:T:S``,
services.run_config.game_runs), so a unit may hold **any trials**: of several experiments, with gaps
left by complete trials.  Each game logs what its trial logs alone (its own directory
runs/exp<e>_trial<t>, its own run id), whichever unit it runs in.

The trials still to run (resume is per trial: a complete trial is never run again) are dealt, in study
order and like cards, to ``ceil(n / games)`` units of at most ``games`` trials each, their sizes differing
by one at most (41 trials at ``games`` 20: 14, 14 and 13, not 20, 20 and 1), so that every unit holds its
share of every experiment: the experiments' episodes differ in length (Exp 3's are about 12% shorter), and
units cut in study order (Exp 1 and 2 in one, Exp 3 and 4 in the other) differed by 5% in game-cycles, the
longer one's CPU working on while the other's idled; dealt, the default study's two units differ by 0.2%.

A unit's directory under runs/ (its launcher's logs; a one-trial unit's is its trial's own) is named
by its first and last trial in study order: ``exp1_trial03`` (one trial), ``exp1_trial00-08`` (trials
of one experiment: with two units, 0, 2, 4, 6 and 8), ``exp1_trial00-exp4_trial08`` (across
experiments).  Each unit begins with a different trial, so their names differ.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from services.run_config import RunConfig, game_run_flags

#: one ``freekick train`` child of a study: its trials (any, in study order) as its games
Unit = tuple[RunConfig, ...]


def unit_name(unit: Unit) -> str:
    """The unit's directory under runs/: its first and last trial (see the module)."""
    first, last = unit[0], unit[-1]
    if len(unit) == 1:
        return first.name
    if first.experiment == last.experiment:
        return f"{first.name}-{last.trial:02d}"
    return f"{first.name}-{last.name}"


def pack_trials(trials: list[RunConfig], games: int) -> list[Unit]:
    """The units of ``trials``: ``ceil(len / games)`` of at most ``games`` trials, trial i in unit
    ``i % count`` (dealt: every unit a share of every experiment; the first ones one longer), each in
    study order."""
    count = -(-len(trials) // games)
    return [tuple(trials[u::count]) for u in range(count)]


def unit_flags(unit: Unit, runs_dir: Path, run_id: Callable[[RunConfig], str]) -> list[str]:
    """The ``freekick train`` flags of what ``unit`` plays and where it writes: a trial's directory and
    run id, or a batch's own directory (its logs) with each game's trial (``--game-run``), directory
    and run id."""
    first = unit[0]
    if len(unit) == 1:
        return [*first.flags(), "--out", str(runs_dir / first.name), "--run-id", run_id(first)]
    flags = [*first.flags(), "--out", str(runs_dir / unit_name(unit)), "--run-id", run_id(first),
             "--games", str(len(unit)), *game_run_flags(unit)]
    for trial in unit:
        flags += ["--game-out", str(runs_dir / trial.name), "--game-run-id", run_id(trial)]
    return flags
