"""Exploration rules of §2.1.6 (Eqs. 2.5, 2.6), their sampling, and their schedules.

Expected probabilities are worked by hand in the comments.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from amrls.exploration import (
    BOLTZMANN,
    EPSILON_GREEDY,
    SCHEDULE_KINDS,
    SEMI_UNIFORM,
    ExplorationSpec,
    action_probabilities,
    argmax_random,
    sample_action,
    schedule_value,
)
from amrls.utils.rng import make_states

CONSTANT, EXPONENTIAL, LINEAR = SCHEDULE_KINDS["constant"], SCHEDULE_KINDS["exponential"], SCHEDULE_KINDS["linear"]


def probabilities(kind, param, values):
    values = np.asarray(values, dtype=np.float64)
    out = np.zeros(len(values))
    action_probabilities(kind, float(param), values, len(values), out)
    return out


# ---------------------------------------------------------------------------------------------
# ε-greedy
# ---------------------------------------------------------------------------------------------


def test_epsilon_greedy_probabilities():
    # ε = 0.2, n = 4, single maximum at index 1: ε/n = 0.05 everywhere, plus 1 − ε = 0.8 on the max.
    assert probabilities(EPSILON_GREEDY, 0.2, [1, 3, 2, 0]) == pytest.approx([0.05, 0.85, 0.05, 0.05])


def test_epsilon_greedy_splits_ties():
    # Two maxima share 1 − ε = 0.8: 0.05 + 0.4 = 0.45 each.
    assert probabilities(EPSILON_GREEDY, 0.2, [1, 3, 3, 0]) == pytest.approx([0.05, 0.45, 0.45, 0.05])


def test_epsilon_greedy_limits():
    assert probabilities(EPSILON_GREEDY, 0.0, [0, 1, 0]) == pytest.approx([0, 1, 0])
    assert probabilities(EPSILON_GREEDY, 1.0, [0, 1, 0]) == pytest.approx([1 / 3] * 3)


# ---------------------------------------------------------------------------------------------
# Boltzmann, Eq. (2.5)
# ---------------------------------------------------------------------------------------------


def test_boltzmann_temperature_one():
    # Q = (0, ln 2, ln 3): e^Q = (1, 2, 3), sum 6.
    assert probabilities(BOLTZMANN, 1.0, [0, math.log(2), math.log(3)]) == pytest.approx([1 / 6, 2 / 6, 3 / 6])
    # Q = (1, 2): P(a0) = e / (e + e²) = 1 / (1 + e) = 0.2689414...
    assert probabilities(BOLTZMANN, 1.0, [1, 2]) == pytest.approx([0.26894142, 0.73105858])


def test_boltzmann_temperature_scales():
    # T = 2, Q = (0, 2 ln 2): e^{Q/T} = (1, 2) -> (1/3, 2/3).
    assert probabilities(BOLTZMANN, 2.0, [0, 2 * math.log(2)]) == pytest.approx([1 / 3, 2 / 3])
    # Equal values are uniform at any temperature.
    assert probabilities(BOLTZMANN, 0.01, [5, 5, 5, 5]) == pytest.approx([0.25] * 4)


def test_boltzmann_large_values_do_not_overflow():
    # e^1000 overflows a float; shifting by the max gives e^{-1}, 1, e^{-2}:
    # sum 1 + 0.36787944 + 0.13533528 = 1.50321472 -> (0.24472847, 0.66524096, 0.09003057).
    p = probabilities(BOLTZMANN, 1.0, [1000, 1001, 999])
    assert np.isfinite(p).all()
    assert p == pytest.approx([0.24472847, 0.66524096, 0.09003057])
    # A tiny temperature is (almost) greedy, still finite.
    p = probabilities(BOLTZMANN, 1e-3, [1000, 1001, 999])
    assert np.isfinite(p).all()
    assert p == pytest.approx([0, 1, 0], abs=1e-12)
    # Very negative values too.
    assert probabilities(BOLTZMANN, 1.0, [-1e6, -1e6]) == pytest.approx([0.5, 0.5])


# ---------------------------------------------------------------------------------------------
# Semi-uniform, Eq. (2.6)
# ---------------------------------------------------------------------------------------------


def test_semi_uniform_probabilities():
    # P_best = 0.6, n = 4: (1 − 0.6)/4 = 0.1 everywhere, greedy 0.6 + 0.1 = 0.7.
    assert probabilities(SEMI_UNIFORM, 0.6, [2, 5, 1, 0]) == pytest.approx([0.1, 0.7, 0.1, 0.1])


def test_semi_uniform_ties_and_limits():
    # Two maxima share P_best = 0.6: 0.3 + 0.4/3 = 0.4333... each, the other 0.1333...
    assert probabilities(SEMI_UNIFORM, 0.6, [5, 5, 1]) == pytest.approx([0.3 + 0.4 / 3, 0.3 + 0.4 / 3, 0.4 / 3])
    # P_best = 0: pure random; P_best = 1: pure exploitation.
    assert probabilities(SEMI_UNIFORM, 0.0, [0, 9, 1]) == pytest.approx([1 / 3] * 3)
    assert probabilities(SEMI_UNIFORM, 1.0, [0, 9, 1]) == pytest.approx([0, 1, 0])


@pytest.mark.parametrize("kind, param", [(EPSILON_GREEDY, 0.3), (BOLTZMANN, 0.7), (SEMI_UNIFORM, 0.4)])
def test_probabilities_sum_to_one(kind, param):
    p = probabilities(kind, param, [0.3, -1.0, 2.5, 2.5, 0.0])
    assert p.sum() == pytest.approx(1.0)
    assert (p >= 0).all()


# ---------------------------------------------------------------------------------------------
# Sampling
# ---------------------------------------------------------------------------------------------

N_DRAWS = 20_000


def draw_frequencies(kind, param, values, seed=3):
    values = np.asarray(values, dtype=np.float64)
    n = len(values)
    rng = make_states(seed, 1)[0]
    scratch = np.zeros(n)
    counts = np.zeros(n)
    for _ in range(N_DRAWS):
        counts[sample_action(kind, float(param), values, n, rng, scratch)] += 1
    return counts / N_DRAWS


@pytest.mark.parametrize(
    "kind, param, values, expected",
    [
        # ε-greedy ε = 0.2 with a tie: (0.05, 0.45, 0.45, 0.05).
        (EPSILON_GREEDY, 0.2, [1, 3, 3, 0], [0.05, 0.45, 0.45, 0.05]),
        # Boltzmann T = 1 on (0, ln 2, ln 3): (1/6, 1/3, 1/2).
        (BOLTZMANN, 1.0, [0, math.log(2), math.log(3)], [1 / 6, 1 / 3, 1 / 2]),
        # Semi-uniform P_best = 0.6 on 4 actions: (0.1, 0.7, 0.1, 0.1).
        (SEMI_UNIFORM, 0.6, [2, 5, 1, 0], [0.1, 0.7, 0.1, 0.1]),
    ],
)
def test_sample_action_matches_probabilities(kind, param, values, expected):
    # Standard error at most sqrt(0.25 / 20000) ≈ 0.0035; allow 0.02.
    assert draw_frequencies(kind, param, values) == pytest.approx(expected, abs=0.02)


def test_greedy_sampling_is_deterministic_without_ties():
    values = np.array([0.0, 2.0, 1.0])
    rng = make_states(0, 1)[0]
    scratch = np.zeros(3)
    assert {sample_action(EPSILON_GREEDY, 0.0, values, 3, rng, scratch) for _ in range(200)} == {1}


def test_sampling_is_reproducible_per_seed():
    values = np.array([0.0, 0.5, 1.0])
    scratch = np.zeros(3)
    runs = []
    for _ in range(2):
        rng = make_states(11, 1)[0]
        runs.append([sample_action(BOLTZMANN, 1.0, values, 3, rng, scratch) for _ in range(100)])
    assert runs[0] == runs[1]


def test_argmax_random_splits_ties_evenly():
    values = np.array([1.0, 0.0, 1.0, 1.0])
    rng = make_states(5, 1)[0]
    counts = np.bincount([argmax_random(values, 4, rng) for _ in range(6000)], minlength=4) / 6000
    assert counts == pytest.approx([1 / 3, 0, 1 / 3, 1 / 3], abs=0.03)


# ---------------------------------------------------------------------------------------------
# Schedules
# ---------------------------------------------------------------------------------------------


def test_constant_schedule():
    assert [schedule_value(CONSTANT, 0.3, 0.0, 0.5, e) for e in (0, 1, 100)] == [0.3, 0.3, 0.3]


def test_exponential_schedule():
    # start 1, rate 0.5, floor 0.1: 1, 0.5, 0.25, 0.125, then max(0.1, 0.0625) = 0.1.
    got = [schedule_value(EXPONENTIAL, 1.0, 0.1, 0.5, e) for e in range(6)]
    assert got == pytest.approx([1.0, 0.5, 0.25, 0.125, 0.1, 0.1])


def test_linear_schedule():
    # start 1, decrement 0.25, floor 0.2: 1, 0.75, 0.5, 0.25, then max(0.2, 0) = 0.2.
    got = [schedule_value(LINEAR, 1.0, 0.2, 0.25, e) for e in range(6)]
    assert got == pytest.approx([1.0, 0.75, 0.5, 0.25, 0.2, 0.2])


# ---------------------------------------------------------------------------------------------
# ExplorationSpec
# ---------------------------------------------------------------------------------------------


def test_spec_value_at_epsilon_and_temperature():
    eps = ExplorationSpec("epsilon_greedy", start=0.4, end=0.05, rate=0.5, schedule="exponential")
    # 0.4, 0.2, 0.1, then max(0.05, 0.05) = 0.05, max(0.05, 0.025) = 0.05.
    assert [eps.value_at(e) for e in range(5)] == pytest.approx([0.4, 0.2, 0.1, 0.05, 0.05])
    temp = ExplorationSpec("boltzmann", start=10.0, end=1.0, rate=3.0, schedule="linear")
    # 10, 7, 4, 1, then max(1, −2) = 1.
    assert [temp.value_at(e) for e in range(5)] == pytest.approx([10.0, 7.0, 4.0, 1.0, 1.0])
    assert ExplorationSpec().value_at(50) == pytest.approx(0.1)


def test_spec_semi_uniform_p_best_grows():
    # The schedule decays the exploring share 1 − P_best: 1 − 0.5 = 0.5 with rate 0.5, floor 1 − 0.9 = 0.1:
    # shares 0.5, 0.25, 0.125, then max(0.1, 0.0625) = 0.1 -> P_best 0.5, 0.75, 0.875, 0.9, 0.9.
    spec = ExplorationSpec("semi_uniform", start=0.5, end=0.9, rate=0.5, schedule="exponential")
    assert [spec.value_at(e) for e in range(5)] == pytest.approx([0.5, 0.75, 0.875, 0.9, 0.9])
    # Linear: shares 0.8, 0.6, 0.4, then floor 0.3 -> P_best 0.2, 0.4, 0.6, 0.7, 0.7.
    spec = ExplorationSpec("semi_uniform", start=0.2, end=0.7, rate=0.2, schedule="linear")
    assert [spec.value_at(e) for e in range(5)] == pytest.approx([0.2, 0.4, 0.6, 0.7, 0.7])


def test_spec_as_array():
    spec = ExplorationSpec("boltzmann", start=2.0, end=0.5, rate=0.9, schedule="exponential")
    assert spec.as_array().tolist() == [BOLTZMANN, EXPONENTIAL, 2.0, 0.5, 0.9]


def test_spec_semi_uniform_default_end_starts_at_start():
    # The docstring: "start: ... P_best at the first episode"; end is a *ceiling* on P_best.
    # With end left at its default 0.0 the exploring share is floored at 1 − 0 = 1, so
    # value_at(0) = 1 − max(1, 0.5) = 0. Either this should be rejected (end < start for a
    # growing P_best) or start must hold at episode 0.
    try:
        spec = ExplorationSpec("semi_uniform", start=0.5, rate=0.9, schedule="exponential")
    except ValueError:
        return  # rejecting the inconsistent spec is also a fix
    assert spec.value_at(0) == pytest.approx(0.5)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"kind": "softmax"}, "unknown exploration"),
        ({"schedule": "cosine"}, "unknown schedule"),
        ({"start": -0.1}, "start must be a finite number"),
        ({"start": math.nan}, "start must be a finite number"),
        ({"end": math.inf}, "end must be a finite number"),
        ({"rate": -1.0}, "rate must be a finite number"),
        ({"kind": "boltzmann", "start": 0.0}, "temperature must stay > 0"),
        ({"kind": "boltzmann", "start": 1.0, "end": 0.0, "schedule": "linear", "rate": 0.1}, "temperature"),
        ({"kind": "epsilon_greedy", "start": 1.5}, "probabilities"),
        ({"kind": "semi_uniform", "start": 0.5, "end": 1.2}, "probabilities"),
        ({"schedule": "exponential", "rate": 1.5}, "0 ≤ rate ≤ 1"),
    ],
)
def test_spec_validation(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ExplorationSpec(**kwargs)


def test_boltzmann_temperatures_above_one_are_fine():
    assert ExplorationSpec("boltzmann", start=50.0).value_at(3) == 50.0
