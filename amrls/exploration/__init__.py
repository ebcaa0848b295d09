"""Action selection (§2.1.6): value vector -> probability vector -> action."""

from amrls.exploration.rules import (
    BOLTZMANN,
    EPSILON_GREEDY,
    EXPLORATION_KINDS,
    EXPLORATION_RULES,
    PROPORTIONAL,
    SCHEDULE_KINDS,
    SCHEDULES,
    SEMI_UNIFORM,
    ExplorationInfo,
    ExplorationSpec,
    ScheduleInfo,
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
    "EXPLORATION_RULES",
    "PROPORTIONAL",
    "SCHEDULE_KINDS",
    "SCHEDULES",
    "SEMI_UNIFORM",
    "ExplorationInfo",
    "ExplorationSpec",
    "ScheduleInfo",
    "action_probabilities",
    "argmax_random",
    "exploration_parameter",
    "sample_action",
    "schedule_value",
]
