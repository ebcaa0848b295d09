"""Aggregation rules of §2.3.2 and §3.4.3–3.4.5 as compiled pure functions.

Every rule reads the four information types of §3.4.1 for ``m`` learners and
``n`` actions — a decision per learner (``votes``), ranks derived from the
value matrix, a probability matrix and the value matrix itself — plus a weight
per learner, and writes a score per action. The rule's winner is the argmax of
the scores (ties uniformly at random); the agent's exploration rule then acts
on the scores (§3.4.4: "make a decision based on the aggregation algorithms
such as WMV and an exploration strategy").

An unweighted rule (MV, BC, ...) is its weighted form with all weights 1, so
one kernel serves both. The integer codes below are the kernels' names for
the rules; the rules' names, properties and kernels are registered in
:mod:`amrls.aggregation.registry` (one row per rule), which fills
:data:`RULE_KERNELS`, the table :func:`aggregate_in` dispatches on.
"""

from __future__ import annotations

import math

from amrls.utils.jit import CodeTable, kernel

from amrls.exploration.rules import TIE_TOLERANCE
from amrls.utils.rng import randint

AVERAGE_PROBABILITY = 0
MAXIMAL_PROBABILITY = 1
MAJORITY = 2
PLURALITY = 3
BORDA = 4
INSTANT_RUNOFF = 5
IMPROVED_MAJORITY = 6
Q_VALUE = 7
BOLTZMANN_MULTIPLICATION = 8
BOLTZMANN_ADDITION = 9
NORMALISED_Q_VALUE = 10

# The smallest probability the Boltzmann rules take the log of: a learner that gives an
# action probability 0 (greedy, ε = 0) vetoes it, unless every action is vetoed (then the
# scores tie, ≈ −690 per veto, instead of −inf, which the exploration rules cannot weigh).
PROB_FLOOR = 1e-300


@kernel
def weighted_average(matrix, weights, m, n, scores):
    """``scores_j = Σ_i w_i M_ij / Σ_i w_i`` over the learners' rows of ``matrix``.

    On probabilities this is the (weighted) average probability rule, Eqs.
    (2.14), (2.18), (3.12); on Q-values it is the Q-value aggregation of
    homogeneous learners (§3.4.4, AggFunctionQvalue).
    """
    total = 0.0
    for i in range(m):
        total += weights[i]
    for j in range(n):
        acc = 0.0
        for i in range(m):
            acc += weights[i] * matrix[i, j]
        scores[j] = acc / total if total > 0.0 else acc


@kernel
def maximal_probability(probs, weights, m, n, scores):
    """Eq. (2.15) on the weighted probabilities of Eq. (3.9): D_j = max_i w_i P_ij."""
    for j in range(n):
        best = weights[0] * probs[0, j]
        for i in range(1, m):
            best = max(best, weights[i] * probs[i, j])
        scores[j] = best


@kernel(inline='always')
def vote_tally(votes, weights, m, n, scores):
    """Plurality voting (§2.3.2 item 4): the weighted number of learners choosing each action."""
    for j in range(n):
        scores[j] = 0.0
    for i in range(m):
        scores[votes[i]] += weights[i]


@kernel(inline='always')
def majority(votes, weights, m, n, scores):
    """Majority voting (§2.3.2 item 3, Eq. 2.16).

    An action chosen by more than half of the total weight wins outright
    (``scores`` one-hot). Without a majority the vote is undecided and the
    winner is drawn uniformly among the actions that received votes (every
    voted action scores 1) — that is what separates majority from plurality
    voting, which always takes the most-voted action.
    """
    vote_tally(votes, weights, m, n, scores)
    total = 0.0
    for j in range(n):
        total += scores[j]
    winner = -1
    for j in range(n):
        if scores[j] > 0.5 * total:
            winner = j
    for j in range(n):
        if winner >= 0:
            scores[j] = 1.0 if j == winner else 0.0
        else:
            scores[j] = 1.0 if scores[j] > 0.0 else 0.0


@kernel
def borda_count(values, weights, m, n, scores):
    """Eq. (2.17): B(a) = Σ_i w_i B_i(a), B_i(a) the number of actions learner i values strictly below a."""
    for j in range(n):
        total = 0.0  # accumulated in a register: one store per action
        for i in range(m):
            threshold = values[i, j] - TIE_TOLERANCE
            below = 0
            for k in range(n):
                below += values[i, k] < threshold
            total += weights[i] * below
        scores[j] = total


@kernel
def _random_extreme(scores, mask, n, rng, lowest):
    """A uniformly chosen index among the masked entries with the lowest (or highest) score."""
    best = 0.0
    found = False
    for j in range(n):
        if mask[j] > 0.0 and (not found or (scores[j] < best if lowest else scores[j] > best)):
            best = scores[j]
            found = True
    chosen = -1
    n_ties = 0
    for j in range(n):
        if mask[j] > 0.0 and abs(scores[j] - best) <= TIE_TOLERANCE:
            n_ties += 1
            if n_ties == 1 or randint(rng, n_ties) == 0:
                chosen = j
    return chosen


@kernel
def instant_runoff(values, votes, weights, m, n, rng, scores, work):  # noqa: C901  (one compiled kernel: the rounds of §2.3.2's runoff)
    """Instant runoff voting (§2.3.2 item 6).

    Each learner votes for its preferred action still in the race (its own
    decision while that remains). If one action holds more than half of the
    weight it wins; otherwise, as the dissertation specifies, the remaining
    action with the lowest Borda count (over the remaining actions) is
    eliminated and the learners whose choice it was move to their next
    preference. ``scores`` comes out one-hot on the winner. ``work`` is a
    ``(3, n)`` scratch array (no allocation inside the per-step loop).
    """
    remaining = work[0]
    tally = work[1]
    borda = work[2]
    for j in range(n):
        remaining[j] = 1.0
    total_weight = 0.0
    for i in range(m):
        total_weight += weights[i]
    winner = -1
    for _ in range(n):
        for j in range(n):
            tally[j] = 0.0
            borda[j] = 0.0
        for i in range(m):
            if remaining[votes[i]] > 0.0:
                choice = votes[i]
            else:
                choice = _random_extreme(values[i], remaining, n, rng, False)
            tally[choice] += weights[i]
            for j in range(n):
                if remaining[j] > 0.0:
                    for k in range(n):
                        if remaining[k] > 0.0 and values[i, k] < values[i, j] - TIE_TOLERANCE:
                            borda[j] += weights[i]
        n_left = 0
        for j in range(n):
            if remaining[j] > 0.0:
                n_left += 1
                if tally[j] > 0.5 * total_weight:
                    winner = j
        if winner >= 0:
            break
        if n_left == 1:
            for j in range(n):
                if remaining[j] > 0.0:
                    winner = j
            break
        remaining[_random_extreme(borda, remaining, n, rng, True)] = 0.0
    for j in range(n):
        scores[j] = 1.0 if j == winner else 0.0


@kernel
def improved_majority(votes, weights, m, n, rng, scores):
    """The improved majority vote for more than two actions (§3.4.3).

    The actions, in index order (for the flight tasks: ordered elevator
    angles), are split into a lower and an upper half; the half holding more
    vote weight is kept (ties at random) and split again, until one action is
    left — so every decision is a two-way majority. ``scores`` is one-hot.
    """
    lo, hi = 0, n
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lower = 0.0
        upper = 0.0
        for i in range(m):
            if lo <= votes[i] < mid:
                lower += weights[i]
            elif mid <= votes[i] < hi:
                upper += weights[i]
        if lower > upper or (lower == upper and randint(rng, 2) == 0):
            hi = mid
        else:
            lo = mid
    for j in range(n):
        scores[j] = 1.0 if j == lo else 0.0


@kernel
def boltzmann_multiplication(probs, weights, m, n, scores):
    """Wiering & van Hasselt's (2008) Boltzmann multiplication, weighted: ``scores_j = Σ_i w_i log P_ij``.

    Their rule is ``p(a) ∝ Π_i π_i(a)``, then ``p(a)^(1/τ)``; the scores are the
    log of the (weighted, Eq. 3.9 as an exponent) product, so that the agent's
    Boltzmann exploration on them, ``exp(score/τ)``, is exactly ``p^(1/τ)``; the
    greedy choice is the product's argmax. Probabilities below
    :data:`PROB_FLOOR` count as :data:`PROB_FLOOR`.
    """
    for j in range(n):
        acc = 0.0
        for i in range(m):
            acc += weights[i] * math.log(max(probs[i, j], PROB_FLOOR))
        scores[j] = acc


@kernel
def boltzmann_addition(probs, weights, m, n, scores):
    """Wiering & van Hasselt's (2008) Boltzmann addition, weighted: ``scores_j = log Σ_i w_i P_ij``.

    Their rule is ``p(a) ∝ Σ_i π_i(a)``, then ``p(a)^(1/τ)``: the greedy choice is
    that of the (weighted) average probability rule, Eq. (2.18); the log makes the
    agent's Boltzmann exploration on the scores ``p^(1/τ)``.
    """
    for j in range(n):
        acc = 0.0
        for i in range(m):
            acc += weights[i] * probs[i, j]
        scores[j] = math.log(max(acc, PROB_FLOOR))


@kernel
def normalised_q_value(values, weights, m, n, scores):
    """Q-value aggregation of §3.4.4 on per-state z-scores: ``scores_j = Σ_i w_i z_ij / Σ_i w_i``.

    ``z_ij = (Q_i(s, a_j) − mean_a Q_i(s, a)) / sd_a Q_i(s, a)`` (population sd; 0 when
    learner i's values are all equal): each learner's preferences in its own units,
    so that learners with different scales, step sizes or algorithms (AC's actor
    preferences beside Q-values) are combined without one scale dominating.
    """
    total = 0.0
    for j in range(n):
        scores[j] = 0.0
    for i in range(m):
        total += weights[i]
        mean = 0.0
        for j in range(n):
            mean += values[i, j]
        mean /= n
        var = 0.0
        for j in range(n):
            var += (values[i, j] - mean) ** 2
        sd = math.sqrt(var / n)
        if sd > TIE_TOLERANCE:
            for j in range(n):
                scores[j] += weights[i] * (values[i, j] - mean) / sd
    if total > 0.0:
        for j in range(n):
            scores[j] /= total


#: The rules' kernels by code, filled by the rules' registration (:data:`amrls.aggregation.registry.RULES`).
RULE_KERNELS = CodeTable("rule", "aggregation rule")
#: The arguments a rule's kernel may read (each rule's registration names the ones it reads).
RULE_ARGUMENTS = "values, probs, votes, weights, m, n, rng, scores, work"
aggregate_in = RULE_KERNELS.dispatcher("aggregate_in", RULE_ARGUMENTS)
"""``aggregate_in(kernels, rule, values, probs, votes, weights, m, n, rng, scores, work)``: rule ``rule``'s
scores, compiled for the rule codes of ``kernels`` (a :class:`~amrls.utils.jit.KernelSet`) only."""
#: Every registered rule (set by the registry): what :func:`aggregate` compiles.
ALL_RULES = None


@kernel(inline='always')
def aggregate(rule, values, probs, votes, weights, m, n, rng, scores, work):
    """Dispatch to rule ``rule`` (one of the module's integer codes) and write ``scores[:n]``.

    Every registered rule is compiled in; an unregistered code raises ``ValueError``. The ensemble's
    kernels use :func:`aggregate_in`, which compiles only the rules of its ensemble.
    ``work`` is a ``(3, n)`` float scratch array for instant runoff.
    """
    aggregate_in(ALL_RULES, rule, values, probs, votes, weights, m, n, rng, scores, work)
