"""GARL's policies (§4.1.2): the nearest-exemplar lookup, Eq. (4.2)'s sign, Eq. (4.3)'s 15 terms."""

from __future__ import annotations

import numpy as np
import pytest

from amrls.evolution.policies import (
    BOXES, EBP, LCBP, PCBP, genome_size, kind_code, n_terms, nearest_exemplar, policy_action, polynomial_terms,
)

WORK = np.empty(16)


def test_polynomial_terms_of_eq_4_3_by_hand():
    x, x_dot, theta, theta_dot = 2.0, 3.0, 5.0, 7.0
    # Eq. (4.3) in the order written: 1, x, x², ẋ, ẋ², xẋ, x²ẋ, xẋ², θ, θ², θ̇, θ̇², θθ̇, θ²θ̇, θθ̇²
    expected = [1, 2, 4, 3, 9, 6, 12, 18, 5, 25, 7, 49, 35, 175, 245]
    out = np.zeros(15)
    assert polynomial_terms(np.array([x, x_dot, theta, theta_dot]), out) == 15
    assert out.tolist() == expected
    assert n_terms(4) == 15 and genome_size("pcbp", 4, 2) == 15


def test_polynomial_terms_for_odd_and_short_observations():
    out = np.zeros(10)
    assert polynomial_terms(np.array([2.0, 3.0, -1.5]), out) == n_terms(3) == 10
    assert out.tolist() == [1, 2, 4, 3, 9, 6, 12, 18, -1.5, 2.25]
    assert polynomial_terms(np.array([0.5, -2.0]), out) == n_terms(2) == 8


def test_pcbp_decision_is_the_sign_of_the_polynomial():
    obs = np.array([2.0, 3.0, 5.0, 7.0])
    genome = np.zeros(15)
    genome[12] = 1.0  # k12·θθ̇ = 35 > 0 → push right
    genome[0] = -34.0
    assert policy_action(PCBP, genome, obs, np.ones(4), 2, WORK) == 1
    genome[0] = -35.0  # exactly 0: sign(0) reads as push left
    assert policy_action(PCBP, genome, obs, np.ones(4), 2, WORK) == 0


def test_lcbp_sign_and_more_actions():
    k = np.array([1.0, 0.0, -2.0, 0.5])
    assert policy_action(LCBP, k, np.array([1.0, 9.0, 0.25, 0.5]), np.ones(4), 2, WORK) == 1  # 1 - 0.5 + 0.25 > 0
    assert policy_action(LCBP, k, np.array([1.0, 9.0, 0.75, 0.0]), np.ones(4), 2, WORK) == 0  # 1 - 1.5 < 0
    rows = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]).reshape(-1)  # three actions, one row each
    assert genome_size("lcbp", 2, 3) == 6
    assert policy_action(LCBP, rows, np.array([2.0, -1.0]), np.ones(2), 3, WORK) == 0
    assert policy_action(LCBP, rows, np.array([-1.0, 2.0]), np.ones(2), 3, WORK) == 1
    assert policy_action(LCBP, rows, np.array([1.0, 1.0]), np.ones(2), 3, WORK) == 2


def test_nearest_exemplar_with_the_range_scaling():
    # exemplars (s, a) with s = (x, θ); ranges: x over 4.8 m, θ over 0.42 rad
    exemplars = np.array([[1.0, 0.0, 0.0],
                          [0.0, 0.1, 1.0],
                          [-1.0, 0.0, 0.0]]).reshape(-1)
    obs = np.array([0.5, 0.05])
    unscaled = np.ones(2)
    scaled = 1.0 / np.array([4.8, 0.42])
    assert nearest_exemplar(exemplars, 3, obs, unscaled) == 0  # 0.25 + 0.0025 twice: the tie goes to the first
    obs = np.array([0.5, 0.06])
    assert nearest_exemplar(exemplars, 3, obs, unscaled) == 1  # 0.25 + 0.0016 < 0.25 + 0.0036
    # (0.9, 0.09): unscaled, exemplar 0 is nearer (0.01 + 0.0081 < 0.81 + 0.0001); scaled by the ranges,
    # θ's 0.09 rad is a fifth of its range and x's 0.1 m a fiftieth, so exemplar 1 is nearer
    assert nearest_exemplar(exemplars, 3, np.array([0.9, 0.09]), unscaled) == 0
    assert nearest_exemplar(exemplars, 3, np.array([0.9, 0.09]), scaled) == 1  # θ's 0.09 is far, x's 0.1 is near
    assert policy_action(EBP, exemplars, np.array([0.9, 0.09]), scaled, 2, WORK) == 1
    assert policy_action(EBP, exemplars, np.array([-2.0, 0.0]), scaled, 2, WORK) == 0


def test_boxes_policy_reads_the_box_weight():
    weights = np.zeros(162)
    # box of the zero state: i_x = 1, i_ẋ = 1, i_θ = 3 (θ = 0 is the first positive box), i_θ̇ = 1
    box = 1 + 3 * 1 + 9 * 3 + 54 * 1
    weights[box] = 0.5
    assert policy_action(BOXES, weights, np.zeros(4), np.ones(4), 2, WORK) == 1
    weights[box] = -0.5
    assert policy_action(BOXES, weights, np.zeros(4), np.ones(4), 2, WORK) == 0


def test_bad_policy_settings_are_one_clear_error():
    with pytest.raises(ValueError, match="N_g ≥ 1"):
        genome_size("ebp", 4, 2, 0)
    with pytest.raises(ValueError, match="unknown policy kind"):
        kind_code("mlp")
    assert genome_size("ebp", 4, 2, 100) == 500 and genome_size("lcbp", 4, 2) == 4


@pytest.mark.parametrize("d", [4, 3])
def test_the_evaluator_ebp_step_finds_the_nearest_exemplar(d):
    from amrls.evolution.policies import ebp_action, prepare_ebp

    rng = np.random.default_rng(d)
    n = 60
    genome = np.concatenate([rng.uniform(-1, 1, (n, d)), rng.integers(2, size=(n, 1))], axis=1).ravel()
    scale = rng.uniform(0.5, 2.0, d)
    prep = np.empty((d + 1, n))
    prepare_ebp(genome, scale, prep)
    work = np.empty(n)
    for _ in range(200):
        obs = rng.uniform(-1, 1, d)
        i = nearest_exemplar(genome, n, obs, scale)
        brute = np.argmin((((genome.reshape(n, -1)[:, :d] - obs) * scale) ** 2).sum(axis=1))
        assert i == brute
        assert ebp_action(genome, obs, scale, prep, 2, work) == genome[i * (d + 1) + d]


@pytest.mark.parametrize("d", [4, 3, 5])
def test_polynomial_value_is_the_ordered_sum_over_the_terms(d):
    """The evaluator's PCBP sums (no stored terms; Eq. 4.3 written out for four variables) are bit for bit the
    terms' products added in order from 0.0, so every kind of step takes the same action."""
    from amrls.evolution.policies import pcbp4_action, pcbp_action, polynomial_value, polynomial_value4

    rng = np.random.default_rng(d)
    width = n_terms(d)
    terms = np.empty(width)
    for _ in range(100):
        obs = rng.normal(0, 2, d)
        genome = rng.normal(0, 1, 3 * width)
        polynomial_terms(obs, terms)
        for row in range(3):
            ordered = 0.0
            for j in range(width):
                ordered += genome[row * width + j] * terms[j]
            assert polynomial_value(genome, row * width, obs) == ordered
            if d == 4:
                assert polynomial_value4(genome, row * width, obs) == ordered
        for n_actions, size in ((2, width), (3, 3 * width)):
            action = pcbp_action(genome[:size], obs, None, None, n_actions, None)
            assert action == policy_action(PCBP, genome[:size], obs, np.ones(d), n_actions, WORK)
            if d == 4:
                assert pcbp4_action(genome[:size], obs, None, None, n_actions, None) == action


def test_the_evaluator_ebp_step_breaks_ties_to_the_first_exemplar():
    """Equal distances go to the lowest index, as in nearest_exemplar (actions here name their exemplar)."""
    from amrls.evolution.policies import ebp_action, prepare_ebp

    for d in (4, 3):
        n = 40
        states = np.zeros((n, d))
        states[:, 0] = np.repeat(np.arange(n // 4), 4)  # four copies of each state
        genome = np.concatenate([states, np.arange(n)[:, None]], axis=1).ravel()
        prep = np.empty((d + 1, n))
        prepare_ebp(genome, np.ones(d), prep)
        for k in range(n // 4):
            obs = np.zeros(d)
            obs[0] = k + 0.25
            assert ebp_action(genome, obs, np.ones(d), prep, n, np.empty(n)) == 4 * k
            assert nearest_exemplar(genome, n, obs, np.ones(d)) == 4 * k
        obs = np.full(d, np.nan)  # every distance NaN: exemplar 0, as the scalar search takes
        assert ebp_action(genome, obs, np.ones(d), prep, n, np.empty(n)) == 0 == nearest_exemplar(genome, n, obs,
                                                                                                  np.ones(d))
