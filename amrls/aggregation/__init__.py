"""Aggregation of the learners' outputs into one action (§2.3.2, §3.4)."""

from amrls.aggregation.registry import (
    ALIASES,
    INFORMATION_TYPES,
    LONE_VOTE_DECIDES,
    NEEDS_PROBABILITIES,
    RULES,
    RuleInfo,
    aggregate_scores,
    resolve_rule,
)

__all__ = ["ALIASES", "INFORMATION_TYPES", "LONE_VOTE_DECIDES", "NEEDS_PROBABILITIES", "RULES", "RuleInfo",
           "aggregate_scores", "resolve_rule"]
