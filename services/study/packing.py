"""How ``freekick reproduce`` packs its trials into batched runs (``--games``).

A *unit* is one ``freekick train`` child: one trial as before, or up to ``--games`` trials played as
the games of one batched run (``freekick train --games N``, docs/protocol-extensions.md).  Game k of a
batched run plays trial ``T + k`` with seed ``S + k`` (services.run_config.game_run), and a study's
trial t of experiment e has seed ``base + 1000 e + t``: so a unit is a run of **consecutive trials of
one experiment**, and its games are exactly those trials, each logging what it logs alone (its own
directory runs/exp<e>_trial<t>, its own run id).  The trials still to run (resume is per trial: a
complete trial is never run again) are cut into such runs of at most ``games``; a gap left by a
complete trial starts a new unit.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from services.run_config import RunConfig, game_run

#: one ``freekick train`` child of a study: its trials (consecutive, one experiment) as its games
Unit = tuple[RunConfig, ...]


def unit_name(unit: Unit) -> str:
    """``exp1_trial03`` for one trial, ``exp1_trial00-09`` for a batch (its directory under runs/)."""
    first, last = unit[0], unit[-1]
    return first.name if len(unit) == 1 else f"{first.name}-{last.trial:02d}"


def _follows(unit: list[RunConfig], trial: RunConfig) -> bool:
    """Whether ``trial`` is the next game of ``unit`` (its game_run of the unit's first trial)."""
    return game_run(unit[0], len(unit)) == trial


def pack_trials(trials: list[RunConfig], games: int) -> list[Unit]:
    """The units of ``trials`` (in their order) with at most ``games`` trials each (see the module)."""
    units: list[list[RunConfig]] = []
    for trial in trials:
        if units and len(units[-1]) < games and _follows(units[-1], trial):
            units[-1].append(trial)
        else:
            units.append([trial])
    return [tuple(u) for u in units]


def unit_flags(unit: Unit, runs_dir: Path, run_id: Callable[[RunConfig], str]) -> list[str]:
    """The ``freekick train`` flags of what ``unit`` plays and where it writes: a trial's directory and
    run id, or a batch's own directory (its logs) with each game's trial directory and run id."""
    first = unit[0]
    if len(unit) == 1:
        return [*first.flags(), "--out", str(runs_dir / first.name), "--run-id", run_id(first)]
    flags = [*first.flags(), "--out", str(runs_dir / unit_name(unit)), "--run-id", run_id(first),
             "--games", str(len(unit))]
    for trial in unit:
        flags += ["--game-out", str(runs_dir / trial.name), "--game-run-id", run_id(trial)]
    return flags
