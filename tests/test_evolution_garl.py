"""GARL's operators (Eqs. 4.4–4.7, §4.1.4) and loop (§4.1.1, Fig. 4.1)."""

from __future__ import annotations

import numpy as np
import pytest

from amrls.envs import get_task
from amrls.envs.cartpole import DEFAULT_PARAMS, cartpole_step
from amrls.evolution.evaluate import evaluate_population
from amrls.evolution.garl import GARLConfig, TaskLandscape, garl
from amrls.evolution.operators import (
    cbp_crossover, cbp_mutate, crossover_rate, ebp_crossover, ebp_mutate, mutation_rate,
)


def test_crossover_rate_eq_4_6():
    assert crossover_rate(30.0, 10.0) == pytest.approx(0.75)  # f_f / (2 f̄) = 30 / 40
    assert crossover_rate(10.0, 30.0) == pytest.approx(0.25)
    assert crossover_rate(5.0, 5.0) == pytest.approx(0.5)
    # not positive: the fitter parent gives 3/4 (our reading, amrls.evolution.operators)
    assert crossover_rate(-1.0, -3.0) == 0.75 and crossover_rate(0.0, 2.0) == 0.25 and crossover_rate(0.0, 0.0) == 0.5


def test_mutation_rate_eq_4_7_at_its_edges():
    best, mean = 10.0, 6.0
    assert mutation_rate(10.0, best, mean) == 0.0  # the family's best child is protected
    assert mutation_rate(8.0, best, mean) == pytest.approx(0.1 * 2 / 4)
    assert mutation_rate(6.0, best, mean) == pytest.approx(0.1)  # f*−f = f*−f̄: the "otherwise" branch
    assert mutation_rate(1.0, best, mean) == pytest.approx(0.1)  # below the mean
    assert mutation_rate(4.0, 4.0, 4.0) == pytest.approx(0.1)  # f* = f̄: converged family
    assert mutation_rate(8.0, best, mean, base=0.3) == pytest.approx(0.3 * 2 / 4)


def test_cbp_crossover_takes_positions_at_rate_r_c():
    rng = np.random.default_rng(0)
    father, mother = np.ones(20_000), np.zeros(20_000)
    child = cbp_crossover(father, mother, 0.7, rng)
    assert set(np.unique(child)) == {0.0, 1.0}
    assert child.mean() == pytest.approx(0.7, abs=0.015)
    positions = np.arange(6.0)
    mixed = cbp_crossover(positions, -positions, 0.5, rng)
    assert (np.abs(mixed) == positions).all()  # gene i comes from position i of one parent


def _exemplars(rng, n, d=4):
    rows = np.empty((n, d + 1))
    rows[:, :d] = rng.uniform(-1, 1, (n, d))
    rows[:, d] = rng.integers(2, size=n)
    return rows


def test_ebp_crossover_rate_and_no_duplicates():
    rng = np.random.default_rng(1)
    father, mother = _exemplars(rng, 400), _exemplars(rng, 400)
    fresh_calls = []
    child = ebp_crossover(father.ravel(), mother.ravel(), 0.8, 5, rng, lambda r: fresh_calls.append(1))
    rows = child.reshape(-1, 5)
    keys = {r.tobytes() for r in rows}
    assert len(keys) == 400  # no exemplar twice
    from_father = sum(r.tobytes() in {f.tobytes() for f in father} for r in rows)
    assert not fresh_calls and from_father / 400 == pytest.approx(0.8, abs=0.06)
    assert keys <= {r.tobytes() for r in np.concatenate([father, mother])}


def test_ebp_crossover_of_identical_or_degenerate_parents():
    rng = np.random.default_rng(2)
    parent = _exemplars(rng, 30)
    child = ebp_crossover(parent.ravel(), parent.ravel(), 0.5, 5, rng, lambda r: None).reshape(-1, 5)
    assert {r.tobytes() for r in child} == {r.tobytes() for r in parent}  # a reordering: every exemplar once
    two = np.repeat(_exemplars(rng, 2), 5, axis=0)  # ten genes, two distinct exemplars
    fresh = lambda r: _exemplars(r, 1)[0]  # noqa: E731
    child = ebp_crossover(two.ravel(), two.ravel(), 0.5, 5, rng, fresh).reshape(-1, 5)
    assert len({r.tobytes() for r in child}) == 10  # the two, then eight fresh ones


def test_cbp_mutation_changes_one_coefficient_by_at_most_5_percent():
    rng = np.random.default_rng(3)
    for _ in range(50):
        genome = rng.uniform(-1, 1, 15)
        before = genome.copy()
        cbp_mutate(genome, rng)
        changed = np.flatnonzero(genome != before)
        assert len(changed) == 1
        j = changed[0]
        assert abs(genome[j] / before[j] - 1) <= 0.05


def test_td_like_ebp_mutation_takes_the_action_of_the_exemplar_nearest_to_the_next_state():
    landscape = TaskLandscape("cartpole", exemplar_ranges=((-2.4, -2, -0.21, -2), (2.4, 2, 0.21, 2)))
    step = landscape.step_function()
    s0 = np.zeros(4)
    s1 = np.array(cartpole_step(DEFAULT_PARAMS, *s0, 1)[:4]) + 1e-6  # just past s0 pushed right
    genome = np.array([[*s0, 1.0], [*s1, 0.0], [1.5, 1.0, 0.1, 1.0, 1.0]]).ravel()

    def predicted(m):  # by hand: one step from exemplar m with its action, the nearest exemplar's action
        rows = genome.reshape(-1, 5)
        nxt = np.array(cartpole_step(DEFAULT_PARAMS, *rows[m, :4], int(rows[m, 4]))[:4])
        nearest = np.argmin((((rows[:, :4] - nxt) * landscape.scale) ** 2).sum(axis=1))
        out = genome.copy()
        out[5 * m + 4] = rows[nearest, 4]
        return out

    assert predicted(0)[4] == 0.0  # exemplar 0: s0 pushed right lands next to exemplar 1, which pushes left
    outcomes = set()
    for seed in range(30):
        trial = genome.copy()
        ebp_mutate(trial, 5, landscape.scale, np.random.default_rng(seed), step, 2)
        m = next(m for m in range(3) if np.array_equal(trial, predicted(m)))  # only a_m may change, to a_n
        outcomes.add(m)
    assert outcomes == {0, 1, 2}


def test_bad_settings_are_one_clear_error():
    for settings, message in (({"population": 7}, "even"), ({"n_exemplars": 0}, "N_g"),
                              ({"mutation_base": -0.1}, "mutation_base"), ({"mutation_size": -1.0}, "mutation_size"),
                              ({"children": 0}, "children"), ({"time_limit": -5.0}, "time_limit"),
                              ({"nonlinear_scale": 0.0}, "nonlinear_scale")):
        with pytest.raises(ValueError, match=message) as info:
            GARLConfig(**settings)
        assert "\n" not in str(info.value)


def test_pcbp_starts_nearly_linear():
    from amrls.evolution.garl import initial_population
    from amrls.evolution.policies import linear_terms

    landscape = TaskLandscape("cartpole")
    config = GARLConfig(population=200, init_scale=2.0, nonlinear_scale=0.01)
    pop = initial_population("pcbp", landscape, config, np.random.default_rng(0))
    linear = np.zeros(15, dtype=bool)
    linear[linear_terms(4, 2)] = True
    assert linear.nonzero()[0].tolist() == [1, 3, 8, 10]  # x, ẋ, θ, θ̇ in Eq. (4.3)'s order
    assert 1.9 < np.abs(pop[:, linear]).max() <= 2.0
    assert 0.019 < np.abs(pop[:, ~linear]).max() <= 0.02
    lcbp = initial_population("lcbp", landscape, config, np.random.default_rng(0))
    assert 1.9 < np.abs(lcbp).max() <= 2.0  # the linear policy is not shrunk


def test_cmaes_starts_from_garls_initial_distribution():
    """Table 4.1's CMA-ES begins where GARL does: x0 the centre of GARL's initial population, σ0·stds its
    per-coordinate standard deviation (measured on a large draw of it), for both CBP kinds."""
    pytest.importorskip("cma")
    from amrls.evolution.garl import initial_distribution, initial_population
    from amrls.experiments import garl as G

    config = G.garl_config()
    landscape = TaskLandscape("cartpole")
    for kind in ("lcbp", "pcbp"):
        centre, scale = initial_distribution(kind, 4, 2, config)
        drawn = initial_population(kind, landscape, G.garl_config(population=20_000), np.random.default_rng(0))
        np.testing.assert_allclose(drawn.mean(axis=0), centre, atol=0.02 * scale.max())
        np.testing.assert_allclose(drawn.std(axis=0), scale, rtol=0.03)
        es = G.cmaes_strategy(kind, seed=1)
        np.testing.assert_array_equal(es.mean, centre)
        np.testing.assert_allclose(es.sigma * es.sigma_vec.scaling, scale, rtol=1e-12)
    _, pcbp = initial_distribution("pcbp", 4, 2, config)
    assert sorted(set(np.round(pcbp * np.sqrt(3), 12))) == [0.01, 1.0]  # PCBP's non-linear terms in ±0.01
    with pytest.raises(ValueError, match="only CBP genomes"):
        initial_distribution("ebp", 4, 2, config)


def test_garl_learns_to_balance_the_cartpole_from_the_zero_state():
    # A random cubic start (all 15 terms in ±1): nothing balances at first, so what balances is learned.
    config = GARLConfig(population=10, children=4, generations=12, max_steps=5000, nonlinear_scale=1.0)
    history = []
    result = garl("cartpole", "pcbp", config, seed=4, progress=lambda *row: history.append(row))
    assert history[0][1] < 100  # no random initial PCBP lasts 1,000 steps (fitness 0.1 a step)
    assert result.best_fitness > 500  # 5,000 steps balanced (+ the Eq. 4.9 bonus)
    fitness, steps = evaluate_population(get_task("cartpole").make(), "pcbp", result.best, np.zeros((1, 4)),
                                         max_steps=100_000)
    assert steps[0, 0] == 100_000  # the learned policy keeps the pole up for the dissertation's 100,000 steps
    assert [h[0] for h in history] == list(range(result.generations + 1))
    assert all(a[1] <= b[1] for a, b in zip(history, history[1:]))  # the best two of a family survive


def test_garl_runs_do_not_depend_on_jobs():
    config = GARLConfig(population=8, children=2, generations=4, max_steps=500, n_exemplars=20, n_starts=3,
                        resample_starts=True)
    ranges = ((-0.5, -0.5, -0.1, -0.5), (0.5, 0.5, 0.1, 0.5))
    runs = [garl(TaskLandscape("cartpole", start_ranges=ranges, jobs=jobs), "ebp", config, seed=9, stream=2)
            for jobs in (1, 2)]
    assert np.array_equal(runs[0].population, runs[1].population)
    assert runs[0].history == runs[1].history
    other = garl(TaskLandscape("cartpole", start_ranges=ranges), "ebp", config, seed=10, stream=2)
    assert not np.array_equal(other.population, runs[0].population)


def test_cbp_mutation_larger_than_100_percent_can_flip_a_sign():
    # garl-settings' ±200 %: the factor 1 + u, u uniform in ±2, is negative with probability 1/4; ±50 % never flips
    rng = np.random.default_rng(5)
    flips = {}
    for size in (0.5, 2.0):
        signs = []
        for _ in range(4000):
            genome = np.array([1.0])
            cbp_mutate(genome, rng, size)
            signs.append(genome[0] < 0)
        flips[size] = np.mean(signs)
    assert flips[0.5] == 0.0
    assert flips[2.0] == pytest.approx(0.25, abs=0.03)


def test_a_settings_cell_reaches_garl():
    from amrls.evolution.garl import generation_rng, initial_population
    from amrls.experiments import garl as G

    config = G.garl_config(population=20, children=1, mutation_base=1.0, mutation_size=2.0)
    assert (config.population, config.children, config.mutation_base, config.mutation_size) == (20, 1, 1.0, 2.0)
    assert (config.max_evaluations, config.n_starts, config.max_steps) == (G.BUDGET, G.TRAIN_STARTS, G.TRAIN_STEPS)
    landscape = G._landscape(1, 7, 0, 1)
    initial = initial_population("lcbp", landscape, config, generation_rng(1, 3, 0))
    genes = []
    for base in (0.0, 1.0):  # with no mutation, every gene stays one of its position's initial values
        result = garl(landscape, "lcbp", G.garl_config(population=20, children=1, mutation_base=base,
                                                       mutation_size=2.0, max_steps=300), seed=1, stream=3)
        # N_c = 20 reach the loop as 10 families of one child; Eq. (4.7) with one child is its base whatever the
        # child's fitness, so every child is evaluated once, after the mutation (mutated at base 1, never at 0)
        assert result.evaluations == 20 * 3 + result.generations * 10 * 3
        genes.append(np.mean([(result.population[:, j, None] == initial[None, :, j]).any(axis=1).mean()
                              for j in range(4)]))
    assert genes[0] == 1.0
    assert genes[1] < 0.8  # Eq. (4.7)'s rate at 1: the mutated coefficients replace many of the initial ones


def test_settings_are_checked_and_the_budget_is_not_one():
    from amrls.experiments import garl as G

    for bad in ({"mutation_rate": 1.0}, {"max_evaluations": 3000}):
        with pytest.raises(ValueError, match="unknown GARL setting") as info:
            G.garl_config(**bad)
        assert "\n" not in str(info.value)
    with pytest.raises(ValueError, match="mutation_size"):
        G.garl_config(mutation_size=-1.0)
    longer = G._landscape(0, 5, 2, 1, n_starts=5).draw_starts(5, None)
    assert np.array_equal(longer[:3], G._landscape(0, 5, 2, 1).draw_starts(3, None))  # nested training states


def test_init_scale_cannot_change_a_cbp_run():
    # sign(k·s) and sign(PCBP) ignore a common factor of k, the ±5 % mutation is relative and crossover moves
    # values: scaling the initial range by 4 (a power of two, so exactly) scales every genome and changes nothing
    landscape = TaskLandscape("cartpole", start_ranges=((-1, -1, -0.1, -1), (1, 1, 0.1, 1)))
    for kind in ("lcbp", "pcbp"):
        runs = [garl(landscape, kind, GARLConfig(population=10, children=2, generations=5, max_steps=400,
                                                 n_starts=2, init_scale=scale), seed=2) for scale in (1.0, 4.0)]
        assert np.array_equal(4.0 * runs[0].population, runs[1].population)
        assert runs[0].history == runs[1].history


def test_children_are_evaluated_before_mutation_only_when_eq_4_7_reads_their_fitness():
    """Two children a family: each child is evaluated for Eq. (4.7), the mutated ones again; one child: once."""
    from amrls.experiments import garl as G

    landscape = G._landscape(2, 7, 0, 1)
    for children, base, per_generation in ((2, 0.0, 8), (1, 0.0, 4), (1, 1.0, 4)):
        config = GARLConfig(population=8, children=children, generations=4, n_starts=3, max_steps=200,
                            mutation_base=base)
        result = garl(landscape, "lcbp", config, seed=2)
        assert result.evaluations == 8 * 3 + 4 * per_generation * 3, (children, base)
    config = GARLConfig(population=8, children=2, generations=4, n_starts=3, max_steps=200, mutation_base=1.0)
    assert garl(landscape, "lcbp", config, seed=2).evaluations > 8 * 3 + 4 * 8 * 3  # some mutated, evaluated again


def test_fixed_start_states_are_every_evaluations_starts():
    starts = np.zeros((2, 6))
    starts[:, 4] = (100.0, -50.0)
    land = TaskLandscape("altitude", starts=starts)
    result = garl(land, "ebp", GARLConfig(population=4, children=1, generations=1, n_exemplars=5, n_starts=2,
                                          max_steps=50))
    np.testing.assert_array_equal(result.starts, starts)
    with pytest.raises(ValueError, match="set n_starts to 2"):
        garl(land, "ebp", GARLConfig(population=4, children=1, generations=1, n_exemplars=5, n_starts=3,
                                     max_steps=50))
    with pytest.raises(ValueError, match="6 numbers each"):
        TaskLandscape("altitude", starts=np.zeros((2, 5)))
