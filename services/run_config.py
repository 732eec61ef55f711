"""The one run configuration: what a training run plays, validated here once, from the study
through a trial to each process's command line.

* :class:`RunConfig`: one training run (experiment, episodes, trial, seed, the opponents'
  strength, perception, frozen learners).  ``freekick train`` parses its flags into one
  (:func:`add_run_arguments`, :func:`run_config_from_args`); a study makes one per trial
  (:meth:`StudyConfig.trial_runs`); the launcher writes each process's part of it with
  :meth:`RunConfig.flags`, and the trainer and the learners parse those flags back into a
  RunConfig with the same two functions.
* :class:`StudyConfig`: the paper's study, experiments x trials of one RunConfig.
* :func:`check_strength`, :func:`check_experiment`, :func:`check_at_least`: the checks, also
  used where a process takes one such value by itself (an opponent's ``--strength``).
* :func:`game_runs`: what each game of a batched run (``--games N``) plays, game k either
  :func:`game_run` ``(run, k)`` or its ``--game-run EXPERIMENT:TRIAL:SEED`` (:class:`GameSpec`,
  :func:`add_game_run_argument`, :func:`game_run_flags`): the launcher, the trainer and the
  players all read it here.

Every check raises :class:`ConfigError`, a :class:`common.runtime.UsageError`: the command prints
it as one line ``prog: error: message`` and exits with code 2.  Messages name the flag.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from common import batch
from common.runtime import UsageError
from services.learning.experiments import EXPERIMENTS


class ConfigError(UsageError):
    """A run parameter out of its range (one line naming the flag)."""


#: the opponents' strength of training runs and of the study: the calibration's choice
#: (docs/reproduce.md, docs/results/calibration.md).  A player process started by itself
#: (``python -m services.players.defender``) plays at ``--strength`` 1 unless told otherwise.
DEFAULT_STRENGTH = {"defender": 0.75, "goalie": 1.0}
#: how a study's trials reach its router (StudyConfig.bus)
BUSES = ("linked", "shared")
#: the opponent models (docs/opponents.md): UvA Trilearn Base's rules (the default), or the older
#: planner goalie and defender with their strength knob
OPPONENTS = ("trilearn", "planner")


# ---------------------------------------------------------------------------------------- checks
def check_experiment(value: Any, flag: str = "--experiment") -> int:
    """An experiment number of services.learning.experiments.EXPERIMENTS (1..4)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or int(value) not in EXPERIMENTS:
        raise ConfigError(f"{flag} must be one of {' '.join(map(str, sorted(EXPERIMENTS)))}, got {value!r}")
    return int(value)


def check_strength(value: Any, flag: str = "--strength") -> float:
    """An opponent's strength: a number in [0, 1]."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not 0.0 <= float(value) <= 1.0:
        raise ConfigError(f"{flag} must be a number in [0, 1], got {value!r}")
    return float(value)


def check_at_least(value: Any, flag: str, lo: int) -> int:
    """An integer >= ``lo``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ConfigError(f"{flag} must be an integer, got {value!r}")
    if value < lo:
        raise ConfigError(f"{flag} must be at least {lo}, got {value}")
    return int(value)


def check_games(value: Any, flag: str = "--games") -> int:
    """A number of games of one batched run (``--games``): an integer in 1..common.batch.MAX_GAMES."""
    try:
        return batch.check_games(value, flag)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


def game_run(run: RunConfig, k: int) -> RunConfig:
    """Game k of a batched run (``--games``): trial ``run.trial + k`` with seed ``run.seed + k``, the
    very run ``freekick train --trial T+k --seed S+k`` plays alone (and a study's consecutive trials
    of one experiment: their seeds are base + 1000 x experiment + trial)."""
    return replace(run, trial=run.trial + k, seed=run.seed + k)


#: the flag of one game's run in a batched run: ``--game-run EXPERIMENT:TRIAL:SEED``, once per game
GAME_RUN_FLAG = "--game-run"


@dataclass(frozen=True)
class GameSpec:
    """What one game of a batched run plays, when it is not ``game_run(run, k)``: its experiment,
    trial and seed (``--game-run EXPERIMENT:TRIAL:SEED``), the rest shared with the run."""

    experiment: int
    trial: int
    seed: int

    def __post_init__(self) -> None:
        check_experiment(self.experiment, f"{GAME_RUN_FLAG} EXPERIMENT")
        check_at_least(self.trial, f"{GAME_RUN_FLAG} TRIAL", 0)
        check_at_least(self.seed, f"{GAME_RUN_FLAG} SEED", 0)

    @classmethod
    def of(cls, run: RunConfig) -> GameSpec:
        return cls(run.experiment, run.trial, run.seed)

    @property
    def text(self) -> str:
        """The flag's value: ``EXPERIMENT:TRIAL:SEED``."""
        return f"{self.experiment}:{self.trial}:{self.seed}"


def parse_game_spec(text: str) -> GameSpec:
    """An argparse ``type=`` of ``--game-run``: ``EXPERIMENT:TRIAL:SEED`` (ConfigError otherwise)."""
    parts = text.split(":")
    try:
        if len(parts) != 3:
            raise ValueError
        values = [int(p) for p in parts]
    except ValueError:
        raise ConfigError(f"{GAME_RUN_FLAG} must be EXPERIMENT:TRIAL:SEED (three integers), got {text!r}") from None
    return GameSpec(*values)


parse_game_spec.__name__ = "game run"


def add_game_run_argument(parser) -> None:
    """Declare ``--game-run EXPERIMENT:TRIAL:SEED`` (repeatable; parsed into ``ns.game_run``)."""
    parser.add_argument(GAME_RUN_FLAG, dest="game_run", action="append", default=[], type=parse_game_spec,
                        metavar="E:T:S",
                        help="with --games: game k's experiment, trial and seed, once per game (default: "
                             "--trial + k, --seed + k of --experiment)")


def game_runs(run: RunConfig, games: int | None, specs: Sequence[GameSpec] = ()) -> list[RunConfig]:
    """What each game of a run plays: ``[run]`` for one game (``games`` None), else game k is
    ``specs[k]`` (with the rest of ``run``) or, without specs, :func:`game_run` ``(run, k)``.
    ConfigError when specs are given without ``games`` or not once per game."""
    specs = check_game_specs(games, specs)
    if games is None:
        return [run]
    if not specs:
        return [game_run(run, k) for k in range(games)]
    return [replace(run, experiment=s.experiment, trial=s.trial, seed=s.seed) for s in specs]


def check_game_specs(games: int | None, specs: Sequence[GameSpec]) -> tuple[GameSpec, ...]:
    """``specs`` (``--game-run``) as a tuple: none, or one per game of ``--games`` (ConfigError otherwise)."""
    if specs and games is None:
        raise ConfigError(f"{GAME_RUN_FLAG} needs --games")
    if specs and len(specs) != games:
        raise ConfigError(f"{GAME_RUN_FLAG} must be given once per game ({games}), got {len(specs)}")
    return tuple(specs)


def game_run_flags(runs: Sequence[RunConfig]) -> list[str]:
    """The ``--game-run`` flags that make a batched run's games play ``runs`` (:func:`game_runs`)."""
    return [a for r in runs for a in (GAME_RUN_FLAG, GameSpec.of(r).text)]


def flag_type(flag: str, kind: type, check: Callable[[Any, str], Any] | None = None) -> Callable[[str], Any]:
    """An argparse ``type=``: the text as ``kind`` (int or float), then ``check(value, flag)``.

    Raises ConfigError (not ValueError, which argparse would reword) so the message names the flag.
    """
    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except ValueError:
            raise ConfigError(f"{flag} must be {'an integer' if kind is int else 'a number'}, got {text!r}") from None
        if kind is float and not math.isfinite(value):
            raise ConfigError(f"{flag} must be a finite number, got {text!r}")
        return value if check is None else check(value, flag)

    parse.__name__ = kind.__name__
    return parse


# ------------------------------------------------------------------------------------- one run
@dataclass(frozen=True)
class RunConfig:
    """One training run: what the trainer and the four players play.  Validated on construction."""

    experiment: int = 1
    episodes: int = 2000
    trial: int = 0
    seed: int = 0
    defender_strength: float = DEFAULT_STRENGTH["defender"]
    goalie_strength: float = DEFAULT_STRENGTH["goalie"]
    fullstate: bool = False      # the players get exact state (the server's fullstate)
    frozen: bool = False         # the learners never update (untrained play, for calibration)
    opponents: str = "trilearn"  # OPPONENTS
    defender_args: tuple[str, ...] = ()   # extra flags of the trilearn defender (its knobs)
    goalie_args: tuple[str, ...] = ()     # extra flags of the trilearn goalie

    def __post_init__(self) -> None:
        if self.opponents not in OPPONENTS:
            raise ConfigError(f"--opponents must be one of {', '.join(OPPONENTS)}, got {self.opponents!r}")
        for name in ("defender_args", "goalie_args"):
            value = getattr(self, name)
            if isinstance(value, str) or not all(isinstance(a, str) for a in value):
                raise ConfigError(f"{FLAGS[name][0]} takes one flag per use, got {value!r}")
            object.__setattr__(self, name, tuple(value))
            if value and self.opponents != "trilearn":
                raise ConfigError(f"{FLAGS[name][0]} is a flag of the trilearn opponents only")
        check_experiment(self.experiment, FLAGS["experiment"][0])
        check_at_least(self.episodes, FLAGS["episodes"][0], 1)
        check_at_least(self.trial, FLAGS["trial"][0], 0)
        check_at_least(self.seed, FLAGS["seed"][0], 0)
        for role in DEFAULT_STRENGTH:
            check_strength(self.strength(role), FLAGS[f"{role}_strength"][0])

    def strength(self, role: str) -> float:
        """The strength of the opponent ``role`` ("defender" or "goalie")."""
        return getattr(self, f"{role}_strength")

    @property
    def name(self) -> str:
        """The run's directory name in a study: ``exp1_trial03``."""
        return f"exp{self.experiment}_trial{self.trial:02d}"

    def flags(self, *names: str) -> list[str]:
        """The command-line flags of the fields ``names`` (all when none), which
        :func:`run_config_from_args` parses back into these values."""
        out: list[str] = []
        for name in names or tuple(FLAGS):
            flag, value = FLAGS[name][0], getattr(self, name)
            if isinstance(value, bool):
                out += [flag] if value else []
            elif isinstance(value, tuple):   # a repeatable flag
                out += [f"{flag}={v}" for v in value]
            else:
                out += [flag, str(value)]
        return out


#: field of RunConfig -> (flag, help)
FLAGS: dict[str, tuple[str, str]] = {
    "experiment": ("--experiment", "experiment 1..4 (default 1)"),
    "episodes": ("--episodes", "episodes of the run, resumed ones included (default 2000)"),
    "trial": ("--trial", "trial number; with --seed it seeds the placements, the initial weights and the choices"),
    "seed": ("--seed", "random seed (default 0)"),
    "defender_strength": ("--defender-strength", f"defender strength in [0, 1] "
                          f"(default {DEFAULT_STRENGTH['defender']:g}, the calibration's)"),
    "goalie_strength": ("--goalie-strength", f"goalie strength in [0, 1] "
                        f"(default {DEFAULT_STRENGTH['goalie']:g}, the calibration's)"),
    "fullstate": ("--fullstate", "players get exact state (the server's fullstate)"),
    "frozen": ("--frozen", "learners keep their initial weights (calibration)"),
    "opponents": ("--opponents", "the opponent model: trilearn (default; UvA Trilearn Base's rules) or planner "
                                 "(the older goalie and defender, with their --*-strength)"),
    "defender_args": ("--defender-arg", "extra flag of the trilearn defender, e.g. --defender-arg=--reaction-delay=2 "
                                        "(repeatable)"),
    "goalie_args": ("--goalie-arg", "extra flag of the trilearn goalie, e.g. "
                                    "--goalie-arg=--catch-probability=0.8 (repeatable)"),
}
_DEFAULTS = {f.name: f.default for f in fields(RunConfig)}
assert set(FLAGS) == set(_DEFAULTS), "every RunConfig field has its flag"


def add_run_arguments(parser, *names: str, **defaults: Any) -> None:
    """Declare the flags of the RunConfig fields ``names`` (all when none) on an argparse parser;
    ``defaults`` overrides a field's default for this command."""
    for name in names or tuple(FLAGS):
        flag, text = FLAGS[name]
        default = defaults.get(name, _DEFAULTS[name])
        if isinstance(_DEFAULTS[name], bool):
            parser.add_argument(flag, action="store_true", help=text)
        elif isinstance(_DEFAULTS[name], tuple):
            parser.add_argument(flag, action="append", dest=name, default=list(default), metavar="ARG", help=text)
        elif name == "opponents":
            parser.add_argument(flag, choices=OPPONENTS, default=default, help=text)
        else:
            parser.add_argument(flag, type=flag_type(flag, type(_DEFAULTS[name])), default=default, help=text)


def run_config_from_args(ns, **values: Any) -> RunConfig:
    """The RunConfig of parsed flags (those :func:`add_run_arguments` declared); a field without
    a flag takes ``values[name]`` or its default.  ConfigError when a value is out of range."""
    given = {name: getattr(ns, name) for name in FLAGS if hasattr(ns, name)}
    given = {k: tuple(v) if isinstance(v, list) else v for k, v in given.items()}
    return RunConfig(**{**given, **values})


# ------------------------------------------------------------------------------------ a study
@dataclass(frozen=True)
class StudyConfig:
    """The paper's study: ``trials`` runs of each of ``experiments``, ``jobs`` at once, up to ``games``
    trials batched in one run (services.study.packing; None: :meth:`packing_games`).

    ``run`` holds what every trial shares (episodes, the opponents, perception, frozen, and the
    base seed); each trial takes its experiment and trial number from the study and the seed
    ``run.seed + 1000 * experiment + trial``.
    """

    out: Path
    experiments: tuple[int, ...] = (1, 2, 3, 4)
    trials: int = 10
    jobs: int = 1
    games: int | None = 1    # trials per batched run; None: as many as spread the pending ones over the jobs
    run: RunConfig = field(default_factory=RunConfig)
    bus: str = "linked"      # "linked": each run hosts its router, linked to the study's; "shared": all on it
    pin: bool = True         # each run's processes on one CPU (runs spread over the CPUs)
    trial_timeout_s: float = 3600.0
    tls: bool = False        # each run on its own mutual-TLS bus (freekick train --tls), linked to nothing

    def __post_init__(self) -> None:
        object.__setattr__(self, "experiments", tuple(self.experiments))
        if not self.experiments:
            raise ConfigError("--experiments needs at least one experiment")
        for e in self.experiments:
            check_experiment(e, "--experiments")
        check_at_least(self.trials, "--trials", 1)
        check_at_least(self.jobs, "--jobs", 1)
        if self.games is not None:
            check_games(self.games)
        if self.bus not in BUSES:
            raise ConfigError(f"--bus must be one of {', '.join(BUSES)}, got {self.bus!r}")
        if self.tls and self.bus != "linked":
            raise ConfigError("--tls runs every trial on a bus of its own: it does not go with --bus shared")

    def packing_games(self, pending: int) -> int:
        """Trials per batched run for ``pending`` trials to run: ``games``, or by default (None) one
        unit per job, ``ceil(pending / jobs)``, at most common.batch.MAX_GAMES."""
        if self.games is not None:
            return self.games
        return max(1, min(batch.MAX_GAMES, -(-pending // self.jobs)))

    def trial_runs(self) -> list[RunConfig]:
        """Every trial's RunConfig, experiment by experiment."""
        return [replace(self.run, experiment=e, trial=t, seed=self.run.seed + 1000 * e + t)
                for e in self.experiments for t in range(self.trials)]

    def record(self) -> dict[str, Any]:
        """The study's parameters as one flat dict (study.json, timing.json)."""
        shared = {k: v for k, v in asdict(self.run).items() if k not in ("experiment", "trial")}
        return {"experiments": list(self.experiments), "trials": self.trials, **shared, "jobs": self.jobs,
                "games": self.games,
                "bus": self.bus, "pin": self.pin, "trial_timeout_s": self.trial_timeout_s, "tls": self.tls}
