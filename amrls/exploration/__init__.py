"""Action selection (§2.1.6): value vector -> probability vector -> action."""

from amrls.exploration.rules import (
    BOLTZMANN,
    EPSILON_GREEDY,
    EXPLORATION_KINDS,
    PROPORTIONAL,
    SCHEDULE_KINDS,
    SEMI_UNIFORM,
    ExplorationSpec,
    action_probabilities,
    argmax_random,
    exploration_parameter,
    sample_action,
    schedule_value,
)

__all__ = [
    "BOLTZMANN",
    "EPSILON_GREEDY",
    "EXPLORATION_KINDS",
    "PROPORTIONAL",
    "SCHEDULE_KINDS",
    "SEMI_UNIFORM",
    "ExplorationSpec",
    "action_probabilities",
    "argmax_random",
    "exploration_parameter",
    "sample_action",
    "schedule_value",
]
