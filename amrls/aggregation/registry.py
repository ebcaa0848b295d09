"""The aggregation rules of §2.3.2 and §3.4.3–3.4.4 by name: what each reads and how it behaves.

:data:`RULES` is the one table of the rules. Everything the rest of the
library asks about a rule — its kernel code, whether it weights the learners
(Eq. 3.9), which information type of §3.4.1 it reads, whether it needs the
learners' probability vectors, whether it needs homogeneous learners, whether
a lone voter's decision decides it — is an attribute of its :class:`RuleInfo`,
so no caller spells rule names or codes out. Each rule's row also registers
its kernel (:data:`amrls.aggregation.rules.RULE_KERNELS`): adding a rule is
its kernel plus one row here. The compiled kernels, which take a rule as its
integer code, ask :func:`lone_vote_decides_in` and :func:`needs_probabilities_in`
(compile-time answers for the rules of the ensemble's kernel set); the arrays
:data:`LONE_VOTE_DECIDES` and :data:`NEEDS_PROBABILITIES` (indexed by code)
hold the same for other code.

:func:`aggregate_scores` applies a rule to NumPy arrays, outside the compiled loops.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from amrls.aggregation import rules as _r
from amrls.exploration.rules import argmax_random
from amrls.utils.jit import KernelSet, kernel
from amrls.utils.rng import make_states

INFORMATION_TYPES = ("decision", "rank", "probability", "value")  # Types 1–4 of §3.4.1


@dataclass(frozen=True)
class RuleInfo:
    """One aggregation rule.

    Attributes
    ----------
    code:
        Its kernel code in :mod:`amrls.aggregation.rules`; a rule and its
        weighted form share one kernel (an unweighted rule is the weighted one
        with all weights 1).
    weighted:
        Whether each learner's contribution is multiplied by its learned weight
        (Eq. 3.9; the weights are learned on-line, §3.4.2).
    information:
        The information type of §3.4.1 the rule reads: ``decision`` (type 1),
        ``rank`` (type 2), ``probability`` (type 3) or ``value`` (type 4).
    lone_vote_decides:
        With one learner of positive weight, the rule's winner is that
        learner's decision, even where the learner's values tie (its decision
        then broke the tie), and the rule draws no random number of its own.
        Then aggregating and exploring ε-greedily on the scores makes the same
        draws as exploring on the decision itself (``amrls.ensemble.ensemble_select``).
    description:
        One line: the rule and where the dissertation defines it.
    scale_free:
        A value rule that normalises each learner's values first (per-state
        z-scores), so that it does not need homogeneous learners.
    """

    code: int
    weighted: bool
    information: str
    lone_vote_decides: bool
    description: str
    scale_free: bool = False

    @property
    def needs_probabilities(self) -> bool:
        """Whether the rule reads each learner's probability vector (type 3 of §3.4.1: AP, MP, Eqs. 2.14–2.15)."""
        return self.information == "probability"

    @property
    def needs_homogeneous_learners(self) -> bool:
        """Whether the rule averages Q-values, which needs one algorithm for every learner (type 4 of §3.4.1, §3.4.4)."""
        return self.information == "value" and not self.scale_free


def _rule_pair(code, short, long, information, lone_vote_decides, plain, weighted, scale_free=False):
    """A rule and its weighted form (``w`` + short name): ``[(name, RuleInfo), ...]`` and their long aliases."""
    entries = {short: RuleInfo(code, False, information, lone_vote_decides, plain, scale_free),
               f"w{short}": RuleInfo(code, True, information, lone_vote_decides, weighted, scale_free)}
    return entries, {long: short, f"weighted_{long}": f"w{short}"}


# One row per kernel, the one place a rule is registered: (code, short name, long name, information type,
# lone vote decides, the plain form's meaning, the weighted form's), then its kernel and the arguments of
# amrls.aggregation.rules.RULE_ARGUMENTS it reads, and whether the ensemble's default kernels compile it
# (``base``: see amrls.ensemble.core.kernel_set; the others compile when a spec uses one). A lone vote
# decides the voting rules: majority and plurality count it alone; instant runoff finds it a majority in
# its first round; the improved majority keeps the half holding it at every split. It does not decide the
# rules that read ranks, probabilities or values, whose own tie-breaking may pick another of the learner's
# tied maxima.
_KERNELS = (
    (_r.AVERAGE_PROBABILITY, "ap", "average_probability", "probability", False,
     "average probability, Eq. (2.14)", "weighted average probability, Eqs. (2.18)/(3.12)",
     dict(kernel=_r.weighted_average, reads="probs, weights, m, n, scores", base=True)),
    (_r.MAXIMAL_PROBABILITY, "mp", "maximal_probability", "probability", False,
     "maximal probability, Eq. (2.15)", "weighted maximal probability, Eqs. (2.15)/(3.9)",
     dict(kernel=_r.maximal_probability, reads="probs, weights, m, n, scores", base=True)),
    (_r.MAJORITY, "mv", "majority", "decision", True,
     "majority voting, §2.3.2 item 3", "weighted majority voting (WMV), §2.3.2 item 8",
     dict(kernel=_r.majority, reads="votes, weights, m, n, scores", base=True)),
    (_r.PLURALITY, "pv", "plurality", "decision", True,
     "plurality voting, §2.3.2 item 4", "weighted plurality voting, §2.3.2 item 4 with Eq. (3.9)",
     dict(kernel=_r.vote_tally, reads="votes, weights, m, n, scores", base=True)),
    (_r.BORDA, "bc", "borda", "rank", False,
     "Borda count, Eq. (2.17)", "weighted Borda count (WBC), §2.3.2 item 9",
     dict(kernel=_r.borda_count, reads="values, weights, m, n, scores", base=True)),
    (_r.INSTANT_RUNOFF, "irv", "instant_runoff", "rank", True,
     "instant runoff voting, §2.3.2 item 6", "weighted instant runoff voting, §2.3.2 item 6 with Eq. (3.9)",
     dict(kernel=_r.instant_runoff, reads="values, votes, weights, m, n, rng, scores, work")),
    (_r.IMPROVED_MAJORITY, "imv", "improved_majority", "decision", True,
     "improved majority vote for > 2 actions, §3.4.3", "weighted improved majority vote, §3.4.3",
     dict(kernel=_r.improved_majority, reads="votes, weights, m, n, rng, scores")),
    (_r.Q_VALUE, "qv", "q_value", "value", False,
     "Q-value aggregation (homogeneous learners), §3.4.4",
     "weighted Q-value aggregation (homogeneous learners), §3.4.4",
     dict(kernel=_r.weighted_average, reads="values, weights, m, n, scores", base=True)),
    # Beside the dissertation's rules (docs/ensemble-quality.md).
    (_r.BOLTZMANN_MULTIPLICATION, "bm", "boltzmann_multiplication", "probability", False,
     "Boltzmann multiplication, Wiering & van Hasselt 2008", "weighted Boltzmann multiplication (weights as exponents)",
     dict(kernel=_r.boltzmann_multiplication, reads="probs, weights, m, n, scores")),
    (_r.BOLTZMANN_ADDITION, "ba", "boltzmann_addition", "probability", False,
     "Boltzmann addition, Wiering & van Hasselt 2008", "weighted Boltzmann addition",
     dict(kernel=_r.boltzmann_addition, reads="probs, weights, m, n, scores")),
    (_r.NORMALISED_Q_VALUE, "nqv", "normalised_q_value", "value", False,
     "Q-value aggregation of per-state z-scores (any learners), after §3.4.4",
     "weighted Q-value aggregation of per-state z-scores (any learners)",
     dict(kernel=_r.normalised_q_value, reads="values, weights, m, n, scores", scale_free=True)),
)

RULES: dict[str, RuleInfo] = {}
ALIASES: dict[str, str] = {}
#: The codes the ensemble's default kernels compile (amrls.ensemble.core.kernel_set).
BASE_RULE_CODES: set[int] = set()
for _row in _KERNELS:
    *_info, _kernel = _row
    _entries, _aliases = _rule_pair(*_info, scale_free=_kernel.get("scale_free", False))
    RULES.update(_entries)
    ALIASES.update(_aliases)
    _r.RULE_KERNELS.register(_row[0], kernel=(_kernel["kernel"], _kernel["reads"]))
    if _kernel.get("base"):
        BASE_RULE_CODES.add(_row[0])
del _row, _info, _kernel, _entries, _aliases
_r.ALL_RULES = KernelSet({"rule": _r.RULE_KERNELS.codes()}, "every rule")


def _by_code(attribute: str) -> np.ndarray:
    """``attribute`` of every rule as a read-only boolean array indexed by kernel code."""
    table = np.zeros(1 + max(info.code for info in RULES.values()), dtype=np.bool_)
    for info in RULES.values():
        table[info.code] = getattr(info, attribute)
    table.setflags(write=False)
    return table


# The properties by code, as arrays: ``LONE_VOTE_DECIDES[rule]``, ``NEEDS_PROBABILITIES[rule]``. The
# ensemble's kernels do not read them (numba would freeze a global array into its machine code, and its
# cache checks only the kernel's own file): they ask :func:`lone_vote_decides_in` and
# :func:`needs_probabilities_in`, which are built from RULES for the codes of the ensemble's KernelSet, whose
# fingerprint covers this module.
LONE_VOTE_DECIDES = _by_code("lone_vote_decides")
NEEDS_PROBABILITIES = _by_code("needs_probabilities")


@kernel(inline="always")
def _yes():
    return True


@kernel(inline="always")
def _no():
    return False


def _predicate(attribute: str) -> dict:
    """A dispatch table that answers ``attribute`` of each rule code as a compile-time constant."""
    return {info.code: ((_yes if getattr(info, attribute) else _no), "") for info in RULES.values()}


lone_vote_decides_in = _r.RULE_KERNELS.dispatcher("lone_vote_decides_in", "", table=_predicate("lone_vote_decides"))
"""``lone_vote_decides_in(kernels, rule)``: :attr:`RuleInfo.lone_vote_decides` of rule code ``rule``, compiled."""
needs_probabilities_in = _r.RULE_KERNELS.dispatcher("needs_probabilities_in", "",
                                                    table=_predicate("needs_probabilities"))
"""``needs_probabilities_in(kernels, rule)``: :attr:`RuleInfo.needs_probabilities` of rule code ``rule``, compiled."""


def resolve_rule(name: str) -> str:
    """The canonical short name of rule ``name`` (short name or long alias, any case)."""
    if not isinstance(name, str):
        raise ValueError(f"an aggregation rule is a name, got {name!r}; choose one of {', '.join(RULES)}")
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
    """Aggregate the outputs of ``m`` learners over ``n`` actions (§3.4.1); return ``(winner, scores)``.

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
    if m == 0 or n == 0:  # checked before argmax_random reads a row
        raise ValueError(f"values and probs need at least one learner and one action, got shape {values.shape}")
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
