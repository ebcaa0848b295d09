"""The per-step shortcuts must not change a single draw or decision.

``ensemble_select`` skips the vote tally for a lone voter under ε-greedy
exploration (for every rule whose ``RuleInfo.lone_vote_decides`` says a lone
vote decides it), and the TD kernel indexes ``W`` through :func:`flat_view`.
Both are pure speed-ups; these tests compare them against the general path from
identical random-number states.
"""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from amrls.aggregation import RULES
from amrls.aggregation.rules import aggregate
from amrls.ensemble import AgentState, EnsembleSpec, allocate_buffers, select_action
from amrls.learners import LearnerSpec
from amrls.exploration import ExplorationSpec
from amrls.exploration.rules import EPSILON_GREEDY, argmax_random, sample_action
from amrls.utils.jit import flat_view
from amrls.utils.rng import make_states
from amrls.weights import WeightSpec

N_ACTIONS = 4


@njit(cache=True)
def _general_path(rule, weights, values, rng, epsilon, probs, votes, scores, work):
    """§3.2.2 step (1) for one learner without any shortcut: vote, aggregate, explore."""
    votes[0] = argmax_random(values[0], N_ACTIONS, rng)
    aggregate(rule, values, probs, votes, weights, 1, N_ACTIONS, rng, scores, work)
    return sample_action(EPSILON_GREEDY, epsilon, scores, N_ACTIONS, rng, work[0])


def _buffers():
    return (np.zeros((1, N_ACTIONS)), np.zeros(1, dtype=np.int64), np.zeros(N_ACTIONS), np.zeros((3, N_ACTIONS)))


@pytest.mark.parametrize("rule", [name for name, info in RULES.items() if info.lone_vote_decides])
@pytest.mark.parametrize("weight", [1.0, 0.0])
def test_lone_voter_shortcut_makes_the_general_paths_draws(rule, weight):
    spec = EnsembleSpec((LearnerSpec("sarsa"),), rule=rule, weights=WeightSpec("fixed"),
                        exploration=ExplorationSpec(start=0.3))
    c = spec.compile()
    weights = np.array([weight])
    rng_fast, rng_general = make_states(7, 1)[0], make_states(7, 1)[0]
    W = np.zeros((1, N_ACTIONS + 1, 6))
    # Values with ties (zeros, repeated maxima) and without, so both tie-break branches run.
    W[0, :N_ACTIONS, 1:] = np.random.default_rng(0).integers(0, 3, size=(N_ACTIONS, 5))
    state = AgentState(W=W, rho=np.zeros(1), trace_slot=np.zeros((1, 1), dtype=np.uint32),
                       trace_value=np.zeros((1, 1)), trace_count=np.zeros(1, dtype=np.int64),
                       pos=np.full(W.shape, -1, dtype=np.int32), weights=weights, weight_memory=np.zeros(4),
                       rng=rng_fast)
    chosen_fast, chosen_general = [], []
    for step in range(400):
        buffers = allocate_buffers(1, N_ACTIONS, 1)
        buffers.features[0, 0, 0] = step % 6
        buffers.counts[0] = 1
        chosen_fast.append(select_action(c, state, buffers, 0, EPSILON_GREEDY, 0.3, N_ACTIONS))
        general_values = W[0][:, step % 6][None, :].copy()
        probs, votes, scores, work = _buffers()
        chosen_general.append(_general_path(c.rule, weights if c.weighted else np.ones(1), general_values,
                                            rng_general, 0.3, probs, votes, scores, work))
    assert chosen_fast == chosen_general
    assert (rng_fast == rng_general).all()  # the same number of draws
    assert len(set(chosen_fast)) == N_ACTIONS  # exploration and tie-breaking both happened


@njit(cache=True)
def _write_through_flat(a, index, value):
    flat = flat_view(a)
    flat[index] = value
    return flat.shape[0]


def test_flat_view_is_the_row_major_view_of_the_same_memory():
    a = np.zeros((3, 5))
    assert _write_through_flat(a, 7, 2.5) == 15
    assert a[1, 2] == 2.5  # slot 7 = row 1 · 5 + column 2
    assert a.sum() == 2.5
