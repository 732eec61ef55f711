"""The paper's learning method, once, shared by the kicker and the receiver (no bus here)."""

from .cells import (
    CELL_BOUNDS,
    CELL_CENTRES,
    GOAL_CELLS,
    N_CELLS,
    cell_centre,
    cell_of,
    is_goal_cell,
    is_offside,
    offside_line,
    onside_cells,
)
from .codec import WeightDecoder, decode_message, encode_weights
from .experiments import DEFAULT_CONFIG, EXPERIMENTS, Experiment, LearningConfig, get_experiment
from .heuristics import Situation, base_matrix, u1, u2, u3, u4, u5
from .learner import Decision, Learner
from .policy import boltzmann, update
from .teammate import TeammateModel

__all__ = [
    "CELL_BOUNDS", "CELL_CENTRES", "GOAL_CELLS", "N_CELLS", "cell_centre", "cell_of", "is_goal_cell",
    "is_offside", "offside_line", "onside_cells", "WeightDecoder", "decode_message", "encode_weights",
    "DEFAULT_CONFIG", "EXPERIMENTS", "Experiment", "LearningConfig", "get_experiment", "Situation",
    "base_matrix", "u1", "u2", "u3", "u4", "u5", "Decision", "Learner", "boltzmann", "update",
    "TeammateModel",
]
