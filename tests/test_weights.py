"""On-line weight learning of §3.4.2 (``amrls.weights.online``), hand-computed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from amrls.weights.online import (
    ACCUMULATIVE,
    FIXED,
    HEDGE,
    HILL_CLIMBER,
    M_AGREE,
    PERFORMANCE,
    REWARD_CREDIT,
    STAGED,
    UCB,
    W_BALANCE_D,
    W_BALANCE_DELTA,
    W_BASELINE_RATE,
    W_CREDIT_DISCOUNT,
    W_CREDIT_Z,
    W_DELTA,
    W_DISCOUNT,
    W_ETA,
    W_FIRST_EPOCH,
    W_HEDGE_RATE,
    W_MIN,
    W_UCB_C,
    W_UCB_DISCOUNT,
    WeightSpec,
    begin_episode_weights,
    end_episode_weights,
    learn_weights,
    memory_size,
    record_td_error,
    staged_weights,
    update_weights,
)
from amrls.aggregation import aggregate_scores


def params(delta=0.1, eta=0.1, baseline_rate=0.01, min_weight=1e-3, discount=0.99, hedge_rate=0.01, ucb_c=1.0,
           ucb_discount=1.0, first_epoch=1, balance_d=1.0, balance_delta=0.05, credit_discount=0.95, credit_z=2.0):
    p = np.zeros(13)
    p[W_UCB_DISCOUNT] = ucb_discount
    p[W_FIRST_EPOCH], p[W_BALANCE_D], p[W_BALANCE_DELTA] = first_epoch, balance_d, balance_delta
    p[W_CREDIT_DISCOUNT], p[W_CREDIT_Z] = credit_discount, credit_z
    p[W_DELTA], p[W_ETA], p[W_BASELINE_RATE], p[W_MIN] = delta, eta, baseline_rate, min_weight
    p[W_DISCOUNT], p[W_HEDGE_RATE], p[W_UCB_C] = discount, hedge_rate, ucb_c
    return p


def step(method, p, weights, votes, action, reward=0.0, memory=None):
    memory = np.zeros(memory_size(len(weights))) if memory is None else memory
    update_weights(method, p, weights, np.asarray(votes, dtype=np.int64), int(action), float(reward), memory,
                   len(weights))
    return memory


def test_accumulative_adds_one_to_agreeing_learners():
    w = np.ones(3)
    step(ACCUMULATIVE, params(), w, [0, 1, 0], 0)
    assert w.tolist() == [2.0, 1.0, 2.0]
    step(ACCUMULATIVE, params(), w, [1, 1, 0], 1)
    assert w.tolist() == [3.0, 2.0, 2.0]


def test_hill_climber_rewards_agreement_and_penalises_the_rest():
    # δ = 0.3, m = 4: selected +0.3, others −0.3/3 = −0.1, floored at 0.
    w = np.array([1.0, 0.05, 1.0, 1.0])
    step(HILL_CLIMBER, params(delta=0.3), w, [2, 1, 2, 0], 2)
    # learner 0: 1.3; learner 1: max(0, 0.05 − 0.1) = 0; learner 2: 1.3; learner 3: 0.9.
    assert w.tolist() == pytest.approx([1.3, 0.0, 1.3, 0.9])
    assert (w >= 0).all()


def test_hill_climber_single_learner_has_no_penalty():
    w = np.array([1.0])
    step(HILL_CLIMBER, params(delta=0.25), w, [0], 0)
    assert w.tolist() == [1.25]
    step(HILL_CLIMBER, params(delta=0.25), w, [1], 0)  # disagreeing: nothing to share the penalty with
    assert w.tolist() == [1.25]


def test_performance_counts_agreement_per_step_and_credits_per_episode():
    p = params(eta=0.5, baseline_rate=0.25, min_weight=0.1)
    w = np.ones(3)
    memory = np.zeros(memory_size(3))
    # Episode 1 (2 steps, return −2) only sets the baseline Ḡ = −2; weights stay.
    step(PERFORMANCE, p, w, [0, 1, 0], 0, -1.0, memory)
    step(PERFORMANCE, p, w, [1, 1, 0], 1, -1.0, memory)
    assert w.tolist() == [1.0, 1.0, 1.0]
    assert memory[:6].tolist() == [0.0, 0.0, 2.0, 2.0, 1.0, 1.0]  # Ḡ, episodes, steps, agreements
    end_episode_weights(PERFORMANCE, p, w, memory, -2.0, 3)
    assert w.tolist() == [1.0, 1.0, 1.0]
    assert memory[:6].tolist() == [-2.0, 1.0, 0.0, 0.0, 0.0, 0.0]
    # Episode 2: 4 steps, return −1 (better than Ḡ = −2): advantage (−1 + 2)/2 = 0.5.
    # Agreement shares: learner 0 4/4, learner 1 2/4, learner 2 0/4.
    for votes in ([0, 0, 1], [0, 1, 1], [0, 0, 1], [0, 1, 1]):
        step(PERFORMANCE, p, w, votes, 0, -0.25, memory)
    end_episode_weights(PERFORMANCE, p, w, memory, -1.0, 3)
    # w_i += 0.5 · share · 0.5: 1.25, 1.125, 1.0. Ḡ = −2 + 0.25·(−1 + 2) = −1.75.
    assert w.tolist() == pytest.approx([1.25, 1.125, 1.0])
    assert memory[0] == pytest.approx(-1.75)
    # Episode 3: 1 step, all agree, return −9: advantage (−9 + 1.75)/1.75 ≈ −4.14: floored at 0.1.
    step(PERFORMANCE, p, w, [0, 0, 0], 0, -9.0, memory)
    end_episode_weights(PERFORMANCE, p, w, memory, -9.0, 3)
    assert w.tolist() == pytest.approx([0.1, 0.1, 0.1])


def test_end_episode_is_a_no_op_for_other_methods():
    for method in (FIXED, ACCUMULATIVE, HILL_CLIMBER, STAGED, REWARD_CREDIT, HEDGE):
        w = np.array([1.0, 2.0])
        memory = np.zeros(memory_size(2))
        end_episode_weights(method, params(), w, memory, -5.0, 2)
        assert w.tolist() == [1.0, 2.0] and not memory.any()


@pytest.mark.parametrize("method", [FIXED, STAGED])
def test_fixed_and_staged_do_not_move_per_step(method):
    w = np.array([1.0, 2.0])
    memory = step(method, params(), w, [0, 1], 0, 5.0)
    assert w.tolist() == [1.0, 2.0]
    assert not memory.any()


def test_staged_weights_pick_the_last_started_stage():
    starts = np.array([0, 10, 50], dtype=np.int64)
    table = np.array([[1.0, 1.0], [2.0, 0.5], [0.0, 3.0]])
    w = np.zeros(2)
    for episode, expected in [(0, [1.0, 1.0]), (9, [1.0, 1.0]), (10, [2.0, 0.5]), (49, [2.0, 0.5]), (100, [0.0, 3.0])]:
        staged_weights(starts, table, episode, w, 2)
        assert w.tolist() == expected, episode


def test_staged_weights_before_the_first_stage_leave_weights():
    w = np.array([7.0, 8.0])
    staged_weights(np.array([5], dtype=np.int64), np.array([[1.0, 1.0]]), 2, w, 2)
    assert w.tolist() == [7.0, 8.0]


# ---------------------------------------------------------------------------------------------
# The methods beside the dissertation's (issue #15): hand-computed, and each can overturn a
# three-voter WMV head count (issue item 8), which the dissertation's methods never did there.
# ---------------------------------------------------------------------------------------------


def wmv_winner(weights, votes):
    """The WMV winner of three voters (values only make the decisions; the votes are given)."""
    return aggregate_scores("wmv", values=np.eye(3)[votes], votes=np.asarray(votes), weights=weights)[0]


def test_reward_credit_is_the_discounted_mean_reward_of_agreeing_steps_min_max_scaled():
    p = params(discount=0.5, min_weight=0.1)
    w = np.ones(3)
    memory = np.zeros(memory_size(3))
    # Step 1: learners 0 and 2 agree with action 0, r = −1: S = [−1, 0, −1], N = [1, 0, 1]. Credits −1, −, −1:
    # equal, so nothing tells the learners apart: all weights 1.
    step(REWARD_CREDIT, p, w, [0, 1, 0], 0, -1.0, memory)
    assert w.tolist() == [1.0, 1.0, 1.0]
    # Step 2: learners 0 and 1 agree with action 1, r = 2: S = [−0.5 + 2, 0 + 2, −0.5] = [1.5, 2, −0.5],
    # N = [0.5 + 1, 1, 0.5]: credits [1, 2, −1]; w = 0.1 + (c + 1)/3.
    step(REWARD_CREDIT, p, w, [1, 1, 0], 1, 2.0, memory)
    assert memory[M_AGREE + 3:M_AGREE + 9].tolist() == [1.5, 2.0, -0.5, 1.5, 1.0, 0.5]
    assert w.tolist() == pytest.approx([0.1 + 2 / 3, 1.1, 0.1])
    # Learner 1 alone holds 1.1 of 1.8667 > half: it outvotes the other two.
    assert wmv_winner(w, [0, 2, 0]) == 2 and wmv_winner(np.ones(3), [0, 2, 0]) == 0


def test_hedge_multiplies_by_exp_of_the_scaled_td_error_and_keeps_the_total():
    p = params(hedge_rate=math.log(2.0), min_weight=0.01)  # exp(−η ℓ) = 2^(−ℓ)
    w = np.ones(3)
    memory = np.zeros(memory_size(3))
    for i, delta in enumerate([0.5, -2.0, 1.0]):  # losses |δ| / 2 = 0.25, 1, 0.5
        record_td_error(HEDGE, memory, i, 3, delta)
    learn_weights(HEDGE, p, w, memory, 3)
    raw = np.array([2 ** -0.25, 0.5, 2 ** -0.5])
    assert w.tolist() == pytest.approx((raw * 3 / raw.sum()).tolist())
    # Learner 0 without error, learners 1 and 2 NaN (loss 1): [1, ½, ½] rescaled to 3 = [1.5, 0.75, 0.75];
    # again: [1.5, 0.375, 0.375] → ×4/3 = [2, 0.5, 0.5]. Learner 0 now outvotes the other two.
    w = np.ones(3)
    for _ in range(2):
        for i, delta in enumerate([0.0, math.nan, math.inf]):
            record_td_error(HEDGE, memory, i, 3, delta)
        learn_weights(HEDGE, p, w, memory, 3)
    assert w.tolist() == pytest.approx([2.0, 0.5, 0.5])
    assert wmv_winner(w, [2, 0, 0]) == 2 and wmv_winner(np.ones(3), [2, 0, 0]) == 0


def test_hedge_floor_and_no_error():
    p = params(hedge_rate=50.0, min_weight=0.2)
    w = np.ones(2)
    memory = np.zeros(memory_size(2))
    for i, delta in enumerate([0.0, 3.0]):
        record_td_error(HEDGE, memory, i, 2, delta)
    learn_weights(HEDGE, p, w, memory, 2)
    # [1, e^−50] floored to [1, 0.2], rescaled to the total 2: [2/1.2, 0.4/1.2]; it can regain weight later.
    assert w.tolist() == pytest.approx([2 / 1.2, 0.4 / 1.2])
    w = np.array([0.5, 1.5])
    for i in range(2):
        record_td_error(HEDGE, memory, i, 2, 0.0)
    learn_weights(HEDGE, p, w, memory, 2)
    assert w.tolist() == [0.5, 1.5]  # every error 0: no loss


def test_ucb_plays_each_learner_once_then_the_upper_confidence_bound():
    p = params(ucb_c=1.0)
    w = np.ones(3)
    memory = np.zeros(memory_size(3))
    for leader, episode_return in enumerate([-10.0, -4.0, -6.0]):
        begin_episode_weights(UCB, p, w, memory, 3)
        assert w.tolist() == [1.0 if i == leader else 0.0 for i in range(3)]
        end_episode_weights(UCB, p, w, memory, episode_return, 3)
    # Scaled means (Ḡ − (−10))/6 = [0, 1, 2/3]; bonuses all sqrt(2 ln 3 / 1): learner 1 leads.
    begin_episode_weights(UCB, p, w, memory, 3)
    assert w.tolist() == [0.0, 1.0, 0.0]
    assert wmv_winner(w, [0, 1, 0]) == 1 and wmv_winner(np.ones(3), [0, 1, 0]) == 0
    end_episode_weights(UCB, p, w, memory, -4.0, 3)
    # n = 4: learner 0: 0 + sqrt(2 ln 4) = 1.665; learner 1: 1 + sqrt(ln 4) = 2.177;
    # learner 2: 2/3 + 1.665 = 2.332: the bonus sends the lead to learner 2.
    begin_episode_weights(UCB, p, w, memory, 3)
    assert w.tolist() == [0.0, 0.0, 1.0]
    # Without the bonus (c = 0) the best mean keeps the lead.
    begin_episode_weights(UCB, params(ucb_c=0.0), w, memory, 3)
    assert w.tolist() == [0.0, 1.0, 0.0]


def test_discounted_ucb_lets_old_episodes_fade():
    # Leaders 0, 1, 2 with returns −10, −6, −4; c = 2. With γ = 0.5 the sums and counts fade by ½ at each
    # episode's end: learner 0: −2.5 over 0.25, learner 1: −3 over 0.5, learner 2: −4 over 1 (means still
    # −10, −6, −4, scaled 0, 2/3, 1); n = 1.75. Indices: 0 + 2 sqrt(2 ln 1.75 / 0.25) = 4.232,
    # 2/3 + 2 sqrt(2 ln 1.75 / 0.5) = 3.659, 1 + 2 sqrt(2 ln 1.75) = 3.116: the long-unplayed learner 0 leads.
    # UCB1 (γ = 1): n = 3, every bonus 2 sqrt(2 ln 3) = 2.965: the best mean, learner 2, leads.
    for gamma, leader, sums in ((0.5, 0, [-2.5, -3.0, -4.0, 0.25, 0.5, 1.0]), (1.0, 2, [-10.0, -6.0, -4.0, 1, 1, 1])):
        p = params(ucb_c=2.0, ucb_discount=gamma)
        w = np.ones(3)
        memory = np.zeros(memory_size(3))
        for episode_return in (-10.0, -6.0, -4.0):
            begin_episode_weights(UCB, p, w, memory, 3)
            end_episode_weights(UCB, p, w, memory, episode_return, 3)
        assert memory[M_AGREE + 3:M_AGREE + 9].tolist() == sums
        begin_episode_weights(UCB, p, w, memory, 3)
        assert w.tolist() == [1.0 if i == leader else 0.0 for i in range(3)], gamma


def test_begin_episode_is_a_no_op_for_other_methods():
    for method in (FIXED, ACCUMULATIVE, HILL_CLIMBER, PERFORMANCE, REWARD_CREDIT, HEDGE):
        w = np.array([1.0, 2.0])
        memory = np.zeros(memory_size(2))
        begin_episode_weights(method, params(), w, memory, 2)
        assert w.tolist() == [1.0, 2.0] and not memory.any()


# ---------------------------------------------------------------------------------------------
# WeightSpec
# ---------------------------------------------------------------------------------------------


def test_spec_arrays():
    spec = WeightSpec("staged", delta=0.2, eta=0.3, baseline_rate=0.05, min_weight=0.01,
                      initial=(1.0, 2.0), stages=((0, (1.0, 1.0)), (20, (0.5, 2.0))))
    method, p, initial, starts, table = spec.arrays(2)
    assert method == STAGED
    assert p.tolist() == [0.2, 0.3, 0.05, 0.01, 0.99, 0.01, 1.0, 1.0, 1, 1.0, 0.05, 0.95, 2.0]
    assert initial.tolist() == [1.0, 2.0]
    assert starts.tolist() == [0, 20] and starts.dtype == np.int64
    assert table.tolist() == [[1.0, 1.0], [0.5, 2.0]]


def test_spec_default_initial_is_ones():
    _, _, initial, starts, table = WeightSpec().arrays(3)
    assert initial.tolist() == [1.0, 1.0, 1.0]
    assert starts.shape == (0,) and table.shape == (0, 3)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"method": "bandit"}, "unknown weight method"),
        ({"delta": 0.0}, "delta must lie in"),
        ({"delta": 1.0}, "delta must lie in"),
        ({"delta": math.nan}, "delta must lie in"),
        ({"eta": -0.1}, "eta must be a finite number"),
        ({"baseline_rate": math.inf}, "baseline_rate must be a finite number"),
        ({"min_weight": math.nan}, "min_weight must be a finite number"),
        ({"method": "staged"}, "staged weights need stages"),
        ({"discount": 1.5}, "discount must lie in"),
        ({"hedge_rate": -1.0}, "hedge_rate must be a finite number"),
        ({"ucb_c": math.nan}, "ucb_c must be a finite number"),
        ({"ucb_discount": 0.0}, "ucb_discount must lie in"),
    ],
)
def test_spec_validation(kwargs, message):
    with pytest.raises(ValueError, match=message):
        WeightSpec(**kwargs)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"initial": (1.0, 1.0)},  # 2 weights for 3 learners
        {"initial": (1.0, -1.0, 1.0)},
        {"initial": (1.0, math.nan, 1.0)},
        {"method": "staged", "stages": ((0, (1.0, 1.0)),)},
        {"method": "staged", "stages": ((0, (1.0, -2.0, 1.0)),)},
    ],
)
def test_spec_arrays_check_against_m(kwargs):
    spec = WeightSpec(**kwargs)
    with pytest.raises(ValueError, match="weights"):
        spec.arrays(3)


@pytest.mark.parametrize("method", ["reward_credit", "hedge", "ucb", "esbas", "balancing", "return_credit",
                                    "return_overlap"])
def test_new_methods_run_in_the_compiled_maze_loop(method):
    # The kernels as the runners call them (ensemble_reward / ensemble_learn / begin_ and end_episode).
    from amrls import EnsembleSpec, LearnerSpec
    from amrls.envs.maze import load_maze
    from amrls.runner.control import run_maze

    learners = tuple(LearnerSpec("q_lambda", alpha=0.5, lam=lam) for lam in (0.0, 0.5, 0.9))
    spec = EnsembleSpec(learners, rule="wmv", weights=WeightSpec(method, hedge_rate=0.05))
    # A goal reward: with −1 at every step (the maze's default) the reward credits of all learners are equal
    # and reward_credit keeps every weight at 1.
    records = run_maze(spec, load_maze("amrls10x10"), runs=2, episodes=6, seed=1, keep_state=True,
                       rewards=(-1.0, 10.0))
    w = records.state.weights
    assert np.isfinite(w).all() and (w >= 0).all()
    if method in ("ucb", "esbas", "balancing"):  # the sixth episode's leader holds all the weight
        assert sorted(w[0].tolist()) == [0.0, 0.0, 1.0] and sorted(w[1].tolist()) == [0.0, 0.0, 1.0]
    elif method == "hedge":  # the total is kept; the learners' errors moved the weights apart
        assert w.sum(axis=1) == pytest.approx([3.0, 3.0]) and np.ptp(w, axis=1).min() > 0.01
    elif method == "return_overlap":  # min-max scaled, or 0 below the leader's interval; the best at 1 + floor
        assert w.max(axis=1) == pytest.approx([1.001, 1.001]) and (w.min(axis=1) <= 1e-3).all()
    else:  # min-max scaled credits: the worst-credited learner is at the floor, the best at 1 + floor
        assert w.min(axis=1) == pytest.approx([1e-3, 1e-3]) and w.max(axis=1) == pytest.approx([1.001, 1.001])


def test_hedge_leaves_a_lone_learners_weight_alone():
    """One learner: Hedge's step is skipped (rescaled to the same total, the weight would only pick up the
    rescaling's rounding), so the weight stays exactly its initial value, and the run is the fixed-weight run."""
    from amrls.bench import EXPLORATION
    from amrls.ensemble import EnsembleSpec
    from amrls.envs.maze import load_maze
    from amrls.learners import LearnerSpec
    from amrls.runner.control import run_maze
    from amrls.weights import WeightSpec

    maze = load_maze("amrls10x10")
    runs = {}
    for method in ("hedge", "fixed"):
        spec = EnsembleSpec((LearnerSpec("sarsa_lambda", alpha=0.3, lam=0.8),), rule="wmv",
                            weights=WeightSpec(method, initial=(1.5,)), exploration=EXPLORATION)
        runs[method] = run_maze(spec, maze, runs=2, episodes=15, seed=4, jobs=1, keep_state=True)
    assert np.array_equal(runs["hedge"].steps, runs["fixed"].steps)
    assert (runs["hedge"].state.weights == 1.5).all()
