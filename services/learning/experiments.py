"""Experiments 1-4 of the paper and the fixed learning constants, in one place.

| exp | kicker heuristics | receiver heuristics |
| --- | --- | --- |
| 1 | U1 U2 U3 U4 | U1 U2 U3 U4 |
| 2 | U1 U2 U3 U4 U5 | U1 U2 U3 U4 U5 |
| 3 | U1 U2 U3 | U2 U3 U4 |
| 4 | U1 U2 U3 U5 | U2 U3 U4 U5 |
"""

from __future__ import annotations

from dataclasses import dataclass

ROLES = ("kicker", "receiver")
#: player ids of the two learners in training (docs/services.md, "Roles and ids in training")
DEFAULT_IDS = {"kicker": "l1", "receiver": "l2"}


def other_role(role: str) -> str:
    check_role(role)
    return "receiver" if role == "kicker" else "kicker"


def check_role(role: str) -> str:
    if role not in ROLES:
        raise ValueError(f"role must be one of {ROLES}, got {role!r}")
    return role


@dataclass(frozen=True)
class Experiment:
    """Which heuristics (numbers 1..5) each learner uses."""

    number: int
    kicker: tuple[int, ...]
    receiver: tuple[int, ...]

    def heuristics(self, role: str) -> tuple[int, ...]:
        return self.kicker if check_role(role) == "kicker" else self.receiver

    def uses_u5(self, role: str) -> bool:
        return 5 in self.heuristics(role)

    def base_heuristics(self, role: str) -> tuple[int, ...]:
        """The heuristics among U1..U4 (the ones a teammate model predicts with)."""
        return tuple(j for j in self.heuristics(role) if j <= 4)


EXPERIMENTS: dict[int, Experiment] = {
    1: Experiment(1, (1, 2, 3, 4), (1, 2, 3, 4)),
    2: Experiment(2, (1, 2, 3, 4, 5), (1, 2, 3, 4, 5)),
    3: Experiment(3, (1, 2, 3), (2, 3, 4)),
    4: Experiment(4, (1, 2, 3, 5), (2, 3, 4, 5)),
}


def get_experiment(n) -> Experiment:
    """EXPERIMENTS[n] with a one-line ValueError for anything else."""
    try:
        return EXPERIMENTS[int(n)]
    except (KeyError, TypeError, ValueError):
        raise ValueError(f"experiment must be one of {sorted(EXPERIMENTS)}, got {n!r}") from None


@dataclass(frozen=True)
class LearningConfig:
    """The paper's constants (defaults) for a run; every learner and the trainer share one."""

    eps: float = 0.1  # learning rate
    temperature: float = 10.0  # Boltzmann temperature T, fixed
    episodes: int = 2000
    trials: int = 10
    max_cycles: int = 50  # 5 s at 100 ms a cycle
    say_period: int = 10  # weights are said every 10 episodes
    reward_pass_failed: float = -30.0
    reward_pass_only: float = 5.0
    reward_goal: float = 100.0
    init_low: float = 10.0  # initial weights ~ U[init_low, init_high]
    init_high: float = 30.0
    block: int = 50  # episodes per plotted block
    teammate_prior: float = 20.0  # modelled teammate weight before the first message (mean of init)

    def __post_init__(self):
        if not self.temperature > 0:
            raise ValueError(f"temperature must be > 0, got {self.temperature}")
        if self.say_period < 1:
            raise ValueError(f"say_period must be >= 1, got {self.say_period}")
        if not self.init_low <= self.init_high:
            raise ValueError("init_low must be <= init_high")

    def reward(self, passed, scored) -> float:
        """Common reward: -30 if the pass failed, 5 if passed but not scored, 100 if scored."""
        if not passed:
            return self.reward_pass_failed
        return self.reward_goal if scored else self.reward_pass_only

    def should_say(self, episode: int) -> bool:
        """True on the episodes at whose start a learner says its weights: 0, 10, 20, ..."""
        return int(episode) % self.say_period == 0


DEFAULT_CONFIG = LearningConfig()
