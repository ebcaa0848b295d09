"""Selection that follows return (``esbas``, ``balancing``, ``return_credit``, ``return_overlap`` of
``amrls.weights.online``): bandit updates computed by hand, and a two-learner maze where one learner is
known to be better and the selection must find it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from amrls.weights.online import (
    BALANCING,
    ESBAS,
    M_AGREE,
    RETURN_CREDIT,
    RETURN_OVERLAP,
    WeightSpec,
    begin_episode_weights,
    end_episode_weights,
    memory_size,
    update_weights,
)


def _arrays(method, **settings):
    return WeightSpec(method, **settings).arrays(2)[1]


def _episode(method, p, w, memory, episode_return):
    """One episode of a leader method: the leader begin_episode_weights picks, then its return."""
    begin_episode_weights(method, p, w, memory, 2)
    leader = int(np.argmax(w))
    assert w.tolist() == [1.0 if i == leader else 0.0 for i in range(2)]
    end_episode_weights(method, p, w, memory, episode_return, 2)
    return leader


def test_esbas_restarts_ucb1_at_epochs_of_doubling_length():
    p = _arrays("esbas", ucb_c=1.0, first_epoch=1)
    w, memory = np.ones(2), np.zeros(memory_size(2))
    epoch = M_AGREE + 4 * 2 + 3  # episodes left in the epoch, the epoch's length
    # Epoch 0 (1 episode): learner 0. Epoch 1 (2 episodes): the bandit is reset, each learner once.
    # Epoch 2 (4 episodes): reset again, each learner once, then UCB1.
    leaders = [_episode(ESBAS, p, w, memory, g) for g in (-10.0, -6.0, -8.0, -4.0, -7.0)]
    assert leaders == [0, 0, 1, 0, 1]
    assert memory[epoch:epoch + 2].tolist() == [2.0, 4.0]
    # Returns seen: −10 … −4 (kept across epochs). This epoch: learner 0 −4, learner 1 −7: scaled means
    # 1 and 0.5, equal bonuses sqrt(2 ln 2 / 1): learner 0 leads.
    assert memory[M_AGREE + 2:M_AGREE + 6].tolist() == [-4.0, -7.0, 1.0, 1.0]
    assert _episode(ESBAS, p, w, memory, -5.0) == 0
    # n = 3: learner 0: (−4.5 + 10)/6 + sqrt(2 ln 3 / 2) = 1.965; learner 1: 0.5 + sqrt(2 ln 3) = 1.982.
    assert (-4.5 + 10) / 6 + math.sqrt(math.log(3)) < 0.5 + math.sqrt(2 * math.log(3))
    assert _episode(ESBAS, p, w, memory, -9.0) == 1
    # Epoch 3 (8 episodes) starts: the bandit forgets, learner 0 leads first.
    assert _episode(ESBAS, p, w, memory, -9.0) == 0
    assert memory[M_AGREE + 2:M_AGREE + 6].tolist() == [-9.0, 0.0, 1.0, 0.0]
    assert memory[epoch:epoch + 2].tolist() == [7.0, 8.0]


def test_esbas_first_epoch_sets_the_epoch_lengths():
    p = _arrays("esbas", first_epoch=3)
    w, memory = np.ones(2), np.zeros(memory_size(2))
    leaders = [_episode(ESBAS, p, w, memory, -1.0) for _ in range(4)]
    # Epoch 0 (3 episodes): 0, 1, then UCB1 on equal means: the bonus ties, the lower index; epoch 1 (6): 0.
    assert leaders == [0, 1, 0, 0]
    assert memory[M_AGREE + 11:M_AGREE + 13].tolist() == [5.0, 6.0]


def width(n, delta=0.9, m=2):
    return math.sqrt(math.log(m * max(1.0, math.log(n)) / delta) / (2 * n))


def test_balancing_plays_the_smallest_bound_and_doubles_a_refuted_one():
    p = _arrays("balancing", balance_d=0.1, balance_delta=0.9)
    w, memory = np.ones(2), np.zeros(memory_size(2))
    doublings = M_AGREE + 3 * 2 + 3
    # Learner 0 earns 0 per episode, learner 1 earns 10: scaled means 0 and 1 once both led.
    returns = {0: 0.0, 1: 10.0}
    leaders = []
    for _ in range(4):
        begin_episode_weights(BALANCING, p, w, memory, 2)
        leaders.append(int(np.argmax(w)))
        end_episode_weights(BALANCING, p, w, memory, returns[leaders[-1]], 2)
    # Each leads once, then the bounds 0.1·sqrt(1) tie (lower index: 0), then 0.1·sqrt(2) > 0.1: learner 1.
    assert leaders == [0, 1, 0, 1]
    # After episode 3 (n_0 = 2): 0 + 0.1/sqrt(2) + w(2) = 0.518 ≥ max(0 − w(2), 1 − w(1)) = 0.368: no doubling.
    assert 0.1 / math.sqrt(2) + width(2) > 1 - width(1)
    assert memory[doublings:doublings + 2].tolist() == [0.0, 0.0]
    # Episode 5: bounds tie at 0.1·sqrt(2): learner 0 (n_0 = 3): 0.1/sqrt(3) + w(3) = 0.443 < 1 − w(2) = 0.553.
    assert 0.1 / math.sqrt(3) + width(3) < 1 - width(2)
    begin_episode_weights(BALANCING, p, w, memory, 2)
    assert w.tolist() == [1.0, 0.0]
    end_episode_weights(BALANCING, p, w, memory, 0.0, 2)
    assert memory[doublings:doublings + 2].tolist() == [1.0, 0.0]
    # d̂_0 = 0.2: bounds 0.2·sqrt(3) = 0.35 and 0.1·sqrt(2) = 0.14: learner 1 leads.
    begin_episode_weights(BALANCING, p, w, memory, 2)
    assert w.tolist() == [0.0, 1.0]


def _agreeing_episode(method, p, w, memory, votes_per_step, episode_return):
    """Steps that executed action 0 with the given decisions, then the episode's end."""
    for votes in votes_per_step:
        update_weights(method, p, w, np.asarray(votes, dtype=np.int64), 0, episode_return / len(votes_per_step),
                       memory, 2)
    end_episode_weights(method, p, w, memory, episode_return, 2)


def test_return_credit_weights_the_agreement_weighted_discounted_mean_return():
    p = _arrays("return_credit", credit_discount=0.5, min_weight=1e-3)
    w, memory = np.ones(2), np.zeros(memory_size(2))
    s, q = M_AGREE + 2, M_AGREE + 2 * 3 + 3
    # Episode 1: 4 steps, learner 0 agrees on 4 (f = 1), learner 1 on 1 (f = 1/4); G = −4.
    _agreeing_episode(RETURN_CREDIT, p, w, memory, [[0, 0], [0, 1], [0, 1], [0, 1]], -4.0)
    assert memory[s:s + 4].tolist() == [-4.0, -1.0, 1.0, 0.25] and memory[q:q + 2].tolist() == [16.0, 4.0]
    assert w.tolist() == [1.0, 1.0]  # both means are −4
    # Episode 2: 2 steps, only learner 1 agrees; G = −2. S = (−2, −0.5 − 2), N = (0.5, 0.125 + 1):
    # means −4 and −2.22: learner 1 at 1 + w_min, learner 0 at w_min.
    _agreeing_episode(RETURN_CREDIT, p, w, memory, [[1, 0], [1, 0]], -2.0)
    assert memory[s:s + 4].tolist() == [-2.0, -2.5, 0.5, 1.125] and memory[q:q + 2].tolist() == [8.0, 6.0]
    assert w.tolist() == pytest.approx([1e-3, 1.001])
    assert memory[:M_AGREE + 2].tolist() == [0.0, 2.0, 0.0, 0.0, 0.0]  # agreement counts cleared per episode


@pytest.mark.parametrize("z, weights", [(1.0, [1.001, 0.001]), (0.0, [1.001, 0.0])])
def test_return_overlap_keeps_the_learners_whose_interval_reaches_the_leaders(z, weights):
    p = _arrays("return_overlap", credit_discount=1.0, credit_z=z, min_weight=1e-3)
    w, memory = np.ones(2), np.zeros(memory_size(2))
    # Episodes 1, 2: both agree throughout (f = 1), G = −10, −6: means −8, s² = (136 − 2·64)/1 = 8.
    _agreeing_episode(RETURN_OVERLAP, p, w, memory, [[0, 0]], -10.0)
    assert w.tolist() == [1.0, 1.0]  # equal estimates (and N = 1: no variance estimate yet)
    _agreeing_episode(RETURN_OVERLAP, p, w, memory, [[0, 0]], -6.0)
    assert w.tolist() == [1.0, 1.0]
    # Episode 3: only learner 0 agrees, G = −2: learner 0: mean −6, s² = (140 − 3·36)/2 = 16,
    # s/sqrt(N) = 2.31; learner 1: mean −8, s/sqrt(N) = 2. Min-max weights 1 + w_min and w_min; z = 1:
    # −8 + 2 ≥ −6 − 2.31, learner 1 kept; z = 0: −8 < −6, its weight is 0.
    _agreeing_episode(RETURN_OVERLAP, p, w, memory, [[0, 1]], -2.0)
    assert w.tolist() == pytest.approx(weights)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"first_epoch": 0}, "first_epoch"),
        ({"first_epoch": 1.5}, "first_epoch"),
        ({"first_epoch": True}, "first_epoch"),
        ({"balance_d": 0.0}, "balance_d must be"),
        ({"balance_delta": 1.0}, "balance_delta must lie in"),
        ({"credit_discount": 0.0}, "credit_discount must lie in"),
        ({"credit_z": -1.0}, "credit_z must be a finite number"),
    ],
)
def test_spec_validation(kwargs, message):
    with pytest.raises(ValueError, match=message):
        WeightSpec(**kwargs)


@pytest.mark.parametrize("method", ["esbas", "balancing", "return_credit", "return_overlap"])
def test_selection_finds_the_better_of_two_learners_on_the_maze(method):
    """A learner that votes at random (``fault="random"``; it still learns, as a healthy one would) beside a
    healthy SARSA(λ): by the last third of 150 episodes the healthy learner holds > 80 % of the weight
    (leads > 80 % of the episodes, for the leader methods), and the agent walks a near-shortest path."""
    from amrls import EnsembleSpec, LearnerSpec
    from amrls.bench import EXPLORATION
    from amrls.training import make_agent, make_env, train

    env = make_env("amrls/Maze-v0")
    good = LearnerSpec("sarsa_lambda", alpha=0.3, lam=0.8)
    bad = LearnerSpec("sarsa_lambda", alpha=0.3, lam=0.8, fault="random")
    agent = make_agent(EnsembleSpec((bad, good), rule="wmv", weights=WeightSpec(method), exploration=EXPLORATION),
                       env, seed=0)
    shares, steps = [], []
    for k in range(150):
        steps.append(train(agent, env, 1, seed=k, max_steps=300)[0].steps)
        shares.append(agent.weights[1] / agent.weights.sum())  # the leader methods' weights: the episode's leader
    assert np.mean(shares[100:]) > 0.8, method
    assert np.mean(steps[100:]) < 60 < np.mean(steps[:10]), method  # the shortest path is 20 steps
