"""The registries say what the code does: every property a registry entry claims is checked against behaviour.

Aggregation rules (``amrls.aggregation.RULES``), learning algorithms
(``amrls.learners.ALGORITHMS``), weight methods, exploration rules and feature
map kinds are each described in one table; the rest of the library, the
command line's help and its error messages read them from there.
"""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from amrls.aggregation import INFORMATION_TYPES, LONE_VOTE_DECIDES, NEEDS_PROBABILITIES, RULES
from amrls.aggregation.rules import aggregate
from amrls.exploration.rules import action_probabilities, argmax_random, BOLTZMANN
from amrls.utils.rng import make_states

PROFILES = 300


def _profile(rng, m, n):
    """Values drawn from few levels (so that ties are common), each learner's Boltzmann probabilities."""
    values = rng.integers(0, 3, size=(m, n)).astype(np.float64)
    probs = np.zeros((m, n))
    for i in range(m):
        action_probabilities(BOLTZMANN, 1.0, values[i], n, probs[i])
    return values, probs


def _scores(info, values, probs, votes, weights, seed):
    """The rule's scores and the random stream after aggregating (to see whether it drew)."""
    m, n = values.shape
    rng = make_states(seed, 1)[0]
    scores = np.zeros(n)
    aggregate(info.code, values, probs, votes, weights if info.weighted else np.ones(m), m, n, rng, scores,
              np.zeros((3, n)))
    return scores, rng


# -- aggregation rules --------------------------------------------------------------------------------------

def test_every_rule_has_a_known_information_type_and_a_one_line_description():
    for name, info in RULES.items():
        assert info.information in INFORMATION_TYPES, name
        assert info.description and "\n" not in info.description, name
        assert info.weighted == name.startswith("w"), name  # the weighted forms are w + the short name


@pytest.mark.parametrize("name", list(RULES))
def test_lone_vote_decides_agrees_with_the_rule(name):
    # Flagged: with one learner of positive weight the scores' unique maximum is that learner's decision
    # (its tie-break included) and the rule draws nothing. Not flagged: some profile breaks that.
    info = RULES[name]
    gen = np.random.default_rng(1)
    held = []
    for seed in range(PROFILES):
        n = int(gen.integers(2, 6))
        values, probs = _profile(gen, 1, n)
        votes = np.array([argmax_random(values[0], n, make_states(seed, 1, stream=1)[0])])
        weight = np.array([gen.uniform(0.01, 5.0)])
        scores, rng = _scores(info, values, probs, votes, weight, seed)
        unique_max = np.flatnonzero(scores == scores.max()).tolist() == [votes[0]]
        held.append(unique_max and (rng == make_states(seed, 1)[0]).all())
    assert all(held) if info.lone_vote_decides else not all(held), (name, sum(held))


@pytest.mark.parametrize("name", list(RULES))
def test_needs_probabilities_agrees_with_the_rule(name):
    # Flagged: other probabilities (same values, same decisions) give other scores. Not flagged: never.
    info = RULES[name]
    gen = np.random.default_rng(2)
    changed = []
    for seed in range(PROFILES // 3):
        values, probs = _profile(gen, 3, 4)
        votes = np.array([argmax_random(values[i], 4, make_states(seed, 1)[0]) for i in range(3)])
        weights = gen.uniform(0.1, 3.0, size=3)
        other = gen.dirichlet(np.ones(4), size=3)
        first, _ = _scores(info, values, probs, votes, weights, seed)
        second, _ = _scores(info, values, other, votes, weights, seed)
        changed.append(not np.array_equal(first, second))
    assert any(changed) if info.needs_probabilities else not any(changed), name


@pytest.mark.parametrize("name", list(RULES))
def test_information_type_is_what_the_rule_reads(name):
    # decision: only the votes matter; rank: the values up to a monotone map of each learner's row;
    # probability: the probabilities; value: the values themselves (a monotone map changes the scores).
    info = RULES[name]
    gen = np.random.default_rng(3)
    monotone_changes, value_changes = [], []
    for seed in range(PROFILES // 3):
        values, probs = _profile(gen, 3, 4)
        values += gen.uniform(0, 0.5, size=values.shape)  # distinct values: the ranks are strict
        votes = np.array([int(np.argmax(v)) for v in values])
        weights = gen.uniform(0.1, 3.0, size=3)
        base, _ = _scores(info, values, probs, votes, weights, seed)
        monotone = np.exp(2 * values) - 5  # the same order in each row, other numbers
        reordered = gen.permuted(values, axis=1)  # other preferences (the votes stay the same)
        monotone_changes.append(not np.array_equal(base, _scores(info, monotone, probs, votes, weights, seed)[0]))
        value_changes.append(not np.array_equal(base, _scores(info, reordered, probs, votes, weights, seed)[0]))
    if info.information in ("decision", "probability"):
        assert not any(monotone_changes) and not any(value_changes), name
    elif info.information == "rank":
        assert not any(monotone_changes) and any(value_changes), name
    else:
        assert any(monotone_changes), name


@pytest.mark.parametrize("name", list(RULES))
def test_needs_homogeneous_learners_agrees_with_the_ensemble(name):
    from amrls.ensemble import EnsembleSpec
    from amrls.learners import LearnerSpec

    mixed = (LearnerSpec("sarsa_lambda", lam=0.5), LearnerSpec("q_lambda", lam=0.5))
    if RULES[name].needs_homogeneous_learners:
        with pytest.raises(ValueError, match="homogeneous"):
            EnsembleSpec(mixed, rule=name)
    else:
        assert EnsembleSpec(mixed, rule=name).rule == name


@njit(cache=True)
def _flags_in_a_kernel(code):
    return LONE_VOTE_DECIDES[code], NEEDS_PROBABILITIES[code]


def test_kernel_constants_are_the_registry_by_code():
    for name, info in RULES.items():
        assert LONE_VOTE_DECIDES[info.code] == info.lone_vote_decides, name
        assert NEEDS_PROBABILITIES[info.code] == info.needs_probabilities, name
        assert _flags_in_a_kernel(info.code) == (info.lone_vote_decides, info.needs_probabilities), name
    assert not LONE_VOTE_DECIDES.flags.writeable and not NEEDS_PROBABILITIES.flags.writeable
