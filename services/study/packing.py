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
from dataclasses import dataclass
from pathlib import Path

from services.run_config import RunConfig, game_run


@dataclass(frozen=True)
class Unit:
    """One ``freekick train`` child of a study: ``trials`` (consecutive, one experiment) as its games."""

    trials: tuple[RunConfig, ...]

    @property
    def name(self) -> str:
        """``exp1_trial03`` for one trial, ``exp1_trial00-09`` for a batch."""
        first, last = self.trials[0], self.trials[-1]
        return first.name if len(self.trials) == 1 else f"{first.name}-{last.trial:02d}"

    @property
    def batched(self) -> bool:
        return len(self.trials) > 1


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
    return [Unit(tuple(u)) for u in units]


def unit_flags(unit: Unit, runs_dir: Path, run_id: Callable[[RunConfig], str]) -> list[str]:
    """The ``freekick train`` flags of what ``unit`` plays and where it writes: a trial's directory and
    run id, or a batch's own directory (its logs) with each game's trial directory and run id."""
    first = unit.trials[0]
    if not unit.batched:
        return [*first.flags(), "--out", str(runs_dir / first.name), "--run-id", run_id(first)]
    flags = [*first.flags(), "--out", str(runs_dir / unit.name), "--run-id", run_id(first),
             "--games", str(len(unit.trials))]
    for trial in unit.trials:
        flags += ["--game-out", str(runs_dir / trial.name), "--game-run-id", run_id(trial)]
    return flags
