"""Names of the aggregation rules, what information each uses, and a NumPy-facing entry point."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from amrls.aggregation import rules as _r
from amrls.exploration.rules import argmax_random
from amrls.utils.rng import make_states


@dataclass(frozen=True)
class RuleInfo:
    """One aggregation rule: its kernel code, whether it uses the learned weights, and its input."""

    code: int
    weighted: bool
    information: str  # "decision", "rank", "probability" or "value" (§3.4.1)
    description: str


RULES: dict[str, RuleInfo] = {
    "ap": RuleInfo(_r.AVERAGE_PROBABILITY, False, "probability", "average probability, Eq. (2.14)"),
    "wap": RuleInfo(_r.AVERAGE_PROBABILITY, True, "probability", "weighted average probability, Eqs. (2.18)/(3.12)"),
    "mp": RuleInfo(_r.MAXIMAL_PROBABILITY, False, "probability", "maximal probability, Eq. (2.15)"),
    "wmp": RuleInfo(_r.MAXIMAL_PROBABILITY, True, "probability", "weighted maximal probability, Eqs. (2.15)/(3.9)"),
    "mv": RuleInfo(_r.MAJORITY, False, "decision", "majority voting, §2.3.2"),
    "wmv": RuleInfo(_r.MAJORITY, True, "decision", "weighted majority voting (WMV), §2.3.2"),
    "pv": RuleInfo(_r.PLURALITY, False, "decision", "plurality voting, §2.3.2"),
    "wpv": RuleInfo(_r.PLURALITY, True, "decision", "weighted plurality voting"),
    "bc": RuleInfo(_r.BORDA, False, "rank", "Borda count, Eq. (2.17)"),
    "wbc": RuleInfo(_r.BORDA, True, "rank", "weighted Borda count (WBC), §2.3.2"),
    "irv": RuleInfo(_r.INSTANT_RUNOFF, False, "rank", "instant runoff voting, §2.3.2"),
    "wirv": RuleInfo(_r.INSTANT_RUNOFF, True, "rank", "weighted instant runoff voting"),
    "imv": RuleInfo(_r.IMPROVED_MAJORITY, False, "decision", "improved majority vote for > 2 actions, §3.4.3"),
    "wimv": RuleInfo(_r.IMPROVED_MAJORITY, True, "decision", "weighted improved majority vote, §3.4.3"),
    "qv": RuleInfo(_r.Q_VALUE, False, "value", "Q-value aggregation (homogeneous learners), §3.4.4"),
    "wqv": RuleInfo(_r.Q_VALUE, True, "value", "weighted Q-value aggregation (homogeneous learners), §3.4.4"),
}

ALIASES = {
    "average_probability": "ap",
    "weighted_average_probability": "wap",
    "maximal_probability": "mp",
    "weighted_maximal_probability": "wmp",
    "majority": "mv",
    "weighted_majority": "wmv",
    "plurality": "pv",
    "weighted_plurality": "wpv",
    "borda": "bc",
    "weighted_borda": "wbc",
    "instant_runoff": "irv",
    "weighted_instant_runoff": "wirv",
    "improved_majority": "imv",
    "weighted_improved_majority": "wimv",
    "q_value": "qv",
    "weighted_q_value": "wqv",
}


def resolve_rule(name: str) -> str:
    """The canonical short name of rule ``name`` (short name or long alias, any case)."""
    key = name.strip().lower().replace("-", "_")
    key = ALIASES.get(key, key)
    if key not in RULES:
        raise ValueError(f"unknown aggregation rule {name!r}; choose one of {', '.join(RULES)}")
    return key


def aggregate_scores(
    rule: str,
    *,
    values=None,
    probs=None,
    weights=None,
    votes=None,
    seed: int = 0,
) -> tuple[int, np.ndarray]:
    """Aggregate the outputs of ``m`` learners over ``n`` actions; return ``(winner, scores)``.

    ``values`` and ``probs`` are ``(m, n)`` arrays; give at least one. When only
    probabilities are given they also serve as the values that rank the
    actions, and each learner's decision is its most probable action (as in
    Table 3.1). ``weights`` defaults to ones and is ignored by unweighted rules.
    Ties — within a learner's decision and in the final choice — are broken
    uniformly at random by a stream seeded with ``seed``.
    """
    info = RULES[resolve_rule(rule)]
    if values is None and probs is None:
        raise ValueError("give values, probs or both")
    values = np.asarray(values if values is not None else probs, dtype=np.float64)
    probs = np.asarray(probs if probs is not None else values, dtype=np.float64)
    if values.ndim != 2 or probs.shape != values.shape:
        raise ValueError(f"values and probs must be (learners, actions) arrays of one shape, got {values.shape} and {probs.shape}")
    m, n = values.shape
    if not (np.isfinite(values).all() and np.isfinite(probs).all()):
        raise ValueError("values and probs must be finite")
    w = np.ones(m) if weights is None or not info.weighted else np.asarray(weights, dtype=np.float64)
    if w.shape != (m,) or (w < 0).any() or not np.isfinite(w).all():
        raise ValueError(f"weights must be {m} finite numbers ≥ 0")
    rng = make_states(seed, 1)[0]
    if votes is None:
        votes = np.array([argmax_random(values[i], n, rng) for i in range(m)], dtype=np.int64)
    votes = np.asarray(votes, dtype=np.int64)
    if votes.shape != (m,) or votes.min() < 0 or votes.max() >= n:
        raise ValueError(f"votes must be {m} action indices in 0..{n - 1}")
    scores = np.zeros(n)
    _r.aggregate(info.code, values, probs, votes, w, m, n, rng, scores, np.zeros((3, n)))
    return int(argmax_random(scores, n, rng)), scores
