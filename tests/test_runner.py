"""Tests of the maze in the compiled control loop (``amrls.runner.control.run_maze``): determinism, learning, every rule and weight method, noise.

The learning thresholds were chosen from what the loop produces over many seeds
(see the comments at each threshold) and keep a wide margin: a failure means
the learning broke, not that a seed was unlucky.
"""

from __future__ import annotations


import numba
import numpy as np
import pytest

from amrls.runner.records import concatenate_records
from amrls.aggregation import RULES
from amrls.ensemble import EnsembleSpec
from amrls.envs.maze import MazeLayout
from amrls.experiments.maze import (
    ALPHA,
    EXPLORATION,
    GAMMA,
    algorithm_conditions,
    ensemble,
    lambda_conditions,
    maze,
    sarsa,
)
from amrls.learners import LearnerSpec
from amrls.runner.control import MazeRecords, run_maze
from amrls.weights import WeightSpec

SHORTEST = 20  # BFS shortest path of amrls10x10, start cell 1 -> goal cell 100
RECORD_FIELDS = ("steps", "returns", "success", "greedy_steps", "run_index")


@pytest.fixture(scope="module")
def layout() -> MazeLayout:
    return maze()


@pytest.fixture(scope="module")
def amrls_wbc() -> EnsembleSpec:
    return lambda_conditions("wbc")["AMRLS"]


def assert_same_records(a: MazeRecords, b: MazeRecords) -> None:
    for name in RECORD_FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def three_sarsa(rule: str, weights: WeightSpec = WeightSpec("accumulative")) -> EnsembleSpec:
    return EnsembleSpec((sarsa(0.01), sarsa(0.5), sarsa(0.8)), rule=rule, weights=weights, exploration=EXPLORATION)


def test_shortest_path_is_twenty(layout):
    assert layout.shortest_path_length() == SHORTEST


# --------------------------------------------------------------------------- records


def test_records_have_the_documented_shapes_and_types(layout, amrls_wbc):
    rec = run_maze(amrls_wbc, layout, runs=3, episodes=7, seed=0)
    assert rec.steps.shape == rec.returns.shape == rec.success.shape == (3, 7)
    assert rec.greedy_steps.shape == rec.cpu_seconds.shape == rec.run_index.shape == (3,)
    assert rec.steps.dtype.kind == "i" and rec.success.dtype == np.bool_
    np.testing.assert_array_equal(rec.run_index, [0, 1, 2])
    assert rec.state is None
    # Every step pays -1 (the step into the goal too): the return is -steps.
    np.testing.assert_array_equal(rec.returns, -rec.steps.astype(float))
    assert rec.success.all()  # 10,000 steps are never reached
    # No episode from the fixed start can beat the BFS shortest path.
    assert (rec.steps >= SHORTEST).all()
    rows = list(rec.episode_rows())
    assert len(rows) == 3 * 7
    assert rows[0][:5] == (0, 1, int(rec.steps[0, 0]), float(rec.returns[0, 0]), True)
    assert rows[-1][:2] == (2, 7)


def test_cpu_seconds_are_positive_and_finite(layout, amrls_wbc):
    rec = run_maze(amrls_wbc, layout, runs=3, episodes=20, seed=0)
    assert np.isfinite(rec.cpu_seconds).all()
    assert (rec.cpu_seconds > 0).all()
    assert (rec.cpu_seconds < 60).all()


@pytest.mark.parametrize("kwargs", [dict(runs=0, episodes=5), dict(runs=2, episodes=0), dict(runs=-1, episodes=5),
                                    dict(runs=2, episodes=5, max_steps=0)])
def test_invalid_sizes_raise(layout, amrls_wbc, kwargs):
    with pytest.raises(ValueError):
        run_maze(amrls_wbc, layout, **kwargs)


def test_max_steps_cuts_episodes(layout, amrls_wbc):
    rec = run_maze(amrls_wbc, layout, runs=2, episodes=3, seed=0, max_steps=5)
    # The goal is 20 steps away, so every episode is cut at 5 steps and fails.
    assert (rec.steps == 5).all()
    assert not rec.success.any()
    np.testing.assert_array_equal(rec.returns, -5.0)


def test_rewards_parameter(layout, amrls_wbc):
    rec = run_maze(amrls_wbc, layout, runs=2, episodes=5, seed=0, rewards=(0.0, 1.0))
    np.testing.assert_array_equal(rec.returns, rec.success.astype(float))


def test_keep_state_returns_the_learned_state(layout, amrls_wbc):
    rec = run_maze(amrls_wbc, layout, runs=2, episodes=10, seed=0, keep_state=True)
    assert rec.state is not None
    assert rec.state.W.shape == (2, 3, layout.n_actions + 1, layout.n_states)
    assert np.isfinite(rec.state.W).all() and (rec.state.W != 0).any()
    # Accumulative weights: 1 plus the number of steps the learner agreed with the executed action.
    w = rec.state.weights
    assert (w >= 1).all() and (w == np.round(w)).all()
    assert (w - 1 <= rec.steps.sum(axis=1)[:, None]).all()


# --------------------------------------------------------------------------- determinism


def test_same_seed_gives_identical_records(layout, amrls_wbc):
    a = run_maze(amrls_wbc, layout, runs=6, episodes=30, seed=3)
    b = run_maze(amrls_wbc, layout, runs=6, episodes=30, seed=3)
    assert_same_records(a, b)


def test_jobs_do_not_change_records(layout, amrls_wbc):
    before = numba.get_num_threads()
    one = run_maze(amrls_wbc, layout, runs=6, episodes=30, seed=3, jobs=1)
    two = run_maze(amrls_wbc, layout, runs=6, episodes=30, seed=3, jobs=2)
    assert_same_records(one, two)
    assert numba.get_num_threads() == before  # the thread count is restored


def test_runs_do_not_depend_on_batching(layout, amrls_wbc):
    whole = run_maze(amrls_wbc, layout, runs=6, episodes=30, seed=3)
    first = run_maze(amrls_wbc, layout, runs=3, episodes=30, seed=3, first_run=0)
    second = run_maze(amrls_wbc, layout, runs=3, episodes=30, seed=3, first_run=3)
    np.testing.assert_array_equal(second.run_index, [3, 4, 5])
    assert_same_records(whole, concatenate_records([first, second]))
    single = run_maze(amrls_wbc, layout, runs=1, episodes=30, seed=3, first_run=4)
    np.testing.assert_array_equal(single.steps[0], whole.steps[4])


def test_different_seed_changes_records(layout, amrls_wbc):
    a = run_maze(amrls_wbc, layout, runs=6, episodes=30, seed=3)
    b = run_maze(amrls_wbc, layout, runs=6, episodes=30, seed=4)
    assert not np.array_equal(a.steps, b.steps)
    # ... and within one seed, runs differ from each other.
    assert len({tuple(row) for row in a.steps}) == 6


# --------------------------------------------------------------------------- learning (§5.1 settings)


@pytest.fixture(scope="module")
def converged(layout):
    """20 runs × 100 episodes of every condition of Tables 5.1/5.2 and the 100-episode part of Table 5.3."""
    conditions = {f"WBC {k}": v for k, v in lambda_conditions("wbc").items()}
    conditions.update({f"WMV {k}": v for k, v in lambda_conditions("wmv").items()})
    conditions.update({f"ALG {k}": v for k, v in algorithm_conditions().items()})
    return {label: run_maze(spec, layout, runs=20, episodes=100, seed=11) for label, spec in conditions.items()}


AMRLS_CONDITIONS = ["WBC AMRLS", "WMV AMRLS", "ALG AMRLS"]
GOOD_SINGLE = ["WBC λ=0.5", "WMV λ=0.5", "ALG Q(λ)", "ALG SARSA(λ)"]


@pytest.mark.parametrize("label", AMRLS_CONDITIONS + GOOD_SINGLE)
def test_converges_to_the_shortest_path(converged, label):
    rec = converged[label]
    # Observed over 20 seeds × 20 runs: AMRLS 90-100% (mean 98-99%), SARSA(0.5) and Q(0.5) 100%.
    assert np.mean(rec.greedy_steps == SHORTEST) >= 0.8
    # Observed: 20.0-21.0.
    assert rec.steps[:, -10:].mean() <= SHORTEST + 3


@pytest.mark.parametrize("label", ["WBC AMRLS", "WBC λ=0.01", "WBC λ=0.5", "WBC λ=0.8", "WMV AMRLS", "WMV λ=0.01",
                                   "WMV λ=0.5", "WMV λ=0.8", "ALG AMRLS", "ALG AC(λ)", "ALG Q(λ)", "ALG SARSA(λ)"])
def test_every_condition_learns(converged, label):
    rec = converged[label]
    last = rec.steps[:, -10:].mean()
    # Observed: first episode 500-800 steps on average, last ten 20-26.5; ratio ≥ 20.
    assert rec.steps[:, 0].mean() >= 5 * last
    assert last <= 1.5 * SHORTEST
    assert rec.success[:, -10:].all()
    # A greedy path can fail (-1) but never beat BFS.
    assert ((rec.greedy_steps == -1) | (rec.greedy_steps >= SHORTEST)).all()
    assert (rec.steps >= SHORTEST).all()


@pytest.mark.parametrize("rule", ["WBC", "WMV"])
def test_amrls_beats_its_weak_learners(converged, rule):
    """§5.1.2 (Table 5.2): AMRLS finds the shortest path more often than SARSA(λ) with λ = 0.01 or 0.8."""
    rate = {k: np.mean(converged[f"{rule} {k}"].greedy_steps == SHORTEST) for k in ("AMRLS", "λ=0.01", "λ=0.8")}
    # Observed: AMRLS ≈ 0.99, λ=0.01 ≈ 0.46, λ=0.8 ≈ 0.62.
    assert rate["AMRLS"] > rate["λ=0.01"] + 0.2
    assert rate["AMRLS"] > rate["λ=0.8"] + 0.1


# --------------------------------------------------------------------------- every rule × every weight method

WEIGHT_METHODS = {
    "fixed": WeightSpec("fixed"),
    "accumulative": WeightSpec("accumulative"),
    "hill_climber": WeightSpec("hill_climber", delta=0.1),
    "performance": WeightSpec("performance"),
    "staged": WeightSpec("staged", stages=((0, (1.0, 1.0, 1.0)), (20, (1.0, 2.0, 1.0)))),
}


@pytest.mark.parametrize("method", list(WEIGHT_METHODS))
@pytest.mark.parametrize("rule", list(RULES))
def test_every_rule_and_weight_method_learns(layout, rule, method):
    rec = run_maze(three_sarsa(rule, WEIGHT_METHODS[method]), layout, runs=4, episodes=40, seed=0, keep_state=True)
    first, last = rec.steps[:, 0].mean(), rec.steps[:, -10:].mean()
    assert rec.success[:, -10:].all()
    # Observed over 5 seeds: first/last ≥ 6 for every combination (most ≥ 10).
    assert first >= 3 * last, (first, last)
    w = rec.state.weights
    assert np.isfinite(w).all() and (w >= 0).all()
    if method == "fixed":
        np.testing.assert_array_equal(w, 1.0)
    elif method == "accumulative":
        assert (w >= 1).all() and (w == np.round(w)).all()
    elif method == "performance":
        assert (w >= WEIGHT_METHODS[method].min_weight).all()
    elif method == "staged":
        np.testing.assert_array_equal(w, np.tile([1.0, 2.0, 1.0], (4, 1)))  # the stage of episode 20 on


UNWEIGHTED = [name for name, info in RULES.items() if not info.weighted]


@pytest.mark.parametrize("rule", UNWEIGHTED)
def test_unweighted_rule_is_weighted_rule_with_unit_weights(layout, rule):
    """An unweighted rule ignores the weights, and equals its weighted form under fixed unit weights."""
    base = run_maze(three_sarsa(rule, WeightSpec("fixed")), layout, runs=3, episodes=20, seed=5)
    learned = run_maze(three_sarsa(rule, WeightSpec("accumulative")), layout, runs=3, episodes=20, seed=5)
    weighted = run_maze(three_sarsa("w" + rule, WeightSpec("fixed")), layout, runs=3, episodes=20, seed=5)
    assert_same_records(base, learned)
    assert_same_records(base, weighted)


@pytest.mark.parametrize("rule", ["wmv", "wbc", "wap", "wirv"])
def test_learned_weights_change_a_weighted_rule(layout, rule):
    fixed = run_maze(three_sarsa(rule, WeightSpec("fixed")), layout, runs=4, episodes=20, seed=5)
    learned = run_maze(three_sarsa(rule, WeightSpec("accumulative")), layout, runs=4, episodes=20, seed=5)
    assert not np.array_equal(fixed.steps, learned.steps)


# --------------------------------------------------------------------------- heterogeneous ensembles

HETEROGENEOUS = (
    LearnerSpec("ac_lambda", alpha=ALPHA, beta=ALPHA, gamma=GAMMA, lam=0.5),
    LearnerSpec("q_lambda", alpha=ALPHA, gamma=GAMMA, lam=0.5),
    sarsa(0.5),
    LearnerSpec("r_learning", alpha=ALPHA, beta=0.1, lam=0.5),
)


@pytest.mark.parametrize("rule", ["wmv", "mv", "wbc"])
def test_heterogeneous_ensemble_learns(layout, rule):
    rec = run_maze(ensemble(HETEROGENEOUS, rule), layout, runs=4, episodes=40, seed=0)
    first, last = rec.steps[:, 0].mean(), rec.steps[:, -10:].mean()
    assert rec.success[:, -10:].all()
    # Observed over 10 seeds: first/last ≥ 14 (wmv), ≥ 9 (wbc), ≥ 6 (mv).
    assert first >= 4 * last, (first, last)


@pytest.mark.parametrize("rule", ["qv", "wqv"])
def test_q_value_rules_refuse_heterogeneous_learners(rule):
    with pytest.raises(ValueError, match="homogeneous"):
        ensemble(HETEROGENEOUS, rule)


# --------------------------------------------------------------------------- noise (Fig. 5.3)


def test_noise_changes_records_only_from_its_first_episode(layout):
    spec = lambda_conditions("wmv")["AMRLS"]
    clean = run_maze(spec, layout, runs=6, episodes=30, seed=2)
    noisy = run_maze(spec, layout, runs=6, episodes=30, seed=2, noise=(5, 3))
    np.testing.assert_array_equal(noisy.steps[:, :5], clean.steps[:, :5])
    np.testing.assert_array_equal(noisy.returns[:, :5], clean.returns[:, :5])
    assert (noisy.steps[:, 5] != clean.steps[:, 5]).any()
    assert noisy.success.all()  # one blocked cell never cuts the goal off (map comment)


def test_noise_obstacle_lasts_exactly_its_duration(layout):
    spec = lambda_conditions("wmv")["AMRLS"]
    three = run_maze(spec, layout, runs=6, episodes=30, seed=2, noise=(5, 3))
    four = run_maze(spec, layout, runs=6, episodes=30, seed=2, noise=(5, 4))
    # Same obstacle (same draw at episode 5) through episode 7; only the 4-episode obstacle is there in episode 8.
    np.testing.assert_array_equal(three.steps[:, :8], four.steps[:, :8])
    assert not np.array_equal(three.steps[:, 8:], four.steps[:, 8:])


CORRIDOR = """\
+-+-+-+
|S . G|
+-+-+-+
"""


def test_noise_blocks_the_maze_only_during_its_episodes():
    """In a 1×3 corridor the only possible obstacle cell cuts the goal off: exactly the noise episodes fail."""
    corridor = MazeLayout.from_text(CORRIDOR, name="corridor")
    spec = ensemble([sarsa(0.5)], "wmv")
    rec = run_maze(spec, corridor, runs=3, episodes=8, seed=0, noise=(2, 3), max_steps=50)
    noisy = np.zeros(8, dtype=bool)
    noisy[2:5] = True
    np.testing.assert_array_equal(rec.success, np.tile(~noisy, (3, 1)))
    assert (rec.steps[:, noisy] == 50).all()
    assert (rec.steps[:, ~noisy] < 50).all()


def test_noise_longer_than_the_run_stays_to_the_end():
    corridor = MazeLayout.from_text(CORRIDOR, name="corridor")
    rec = run_maze(ensemble([sarsa(0.5)], "wmv"), corridor, runs=2, episodes=10, seed=0, noise=(3, 100), max_steps=30)
    assert rec.success[:, :3].all() and not rec.success[:, 3:].any()
    # The obstacle of one run never leaks into the next call: a clean run reaches the goal every episode.
    clean = run_maze(ensemble([sarsa(0.5)], "wmv"), corridor, runs=2, episodes=10, seed=0, max_steps=30)
    assert clean.success.all()


def test_learning_recovers_after_the_obstacle_is_removed(layout):
    spec = lambda_conditions("wmv")["AMRLS"]
    noisy = run_maze(spec, layout, runs=6, episodes=60, seed=2, noise=(5, 3))
    # Observed over 8 seeds: last-ten mean 20.1-22.6; 5-6 of 6 greedy paths shortest.
    assert noisy.steps[:, -10:].mean() <= SHORTEST + 5
    assert np.mean(noisy.greedy_steps == SHORTEST) >= 0.5


def test_figure_5_3_noise_recovers(layout):
    """The experiment's own setting: an obstacle in episodes 41-60 of 100."""
    spec = lambda_conditions("wmv")["AMRLS"]
    noisy = run_maze(spec, layout, runs=6, episodes=100, seed=0, noise=(40, 20))
    clean = run_maze(spec, layout, runs=6, episodes=100, seed=0)
    np.testing.assert_array_equal(noisy.steps[:, :40], clean.steps[:, :40])
    # Observed over 5 seeds: last-ten mean 20.0-21.0.
    assert noisy.steps[:, -10:].mean() <= SHORTEST + 3


# --------------------------------------------------------------------------- random start


def test_random_start(layout):
    spec = lambda_conditions("wmv")["AMRLS"]
    fixed = run_maze(spec, layout, runs=4, episodes=60, seed=0)
    rand = run_maze(spec, layout, runs=4, episodes=60, seed=0, random_start=True)
    assert not np.array_equal(fixed.steps, rand.steps)
    assert rand.success.all()
    # From the fixed start no episode is shorter than 20 steps; from random starts many are.
    assert (fixed.steps >= SHORTEST).all()
    assert (rand.steps < SHORTEST).any()
    assert rand.steps.min() >= 1
    # Learns: observed first ≈ 190-450 steps, last ten ≈ 19-27 (mean BFS distance 11.7) at 60 episodes.
    assert rand.steps[:, 0].mean() >= 5 * rand.steps[:, -10:].mean()
    again = run_maze(spec, layout, runs=4, episodes=60, seed=0, random_start=True)
    assert_same_records(rand, again)



# --------------------------------------------------------------------------- bad input and weight credit


def test_performance_weights_separate_learners_on_the_maze(layout):
    # The performance method credits episodes better than the running mean return to the learners that
    # steered them, so on the maze (−1 every step) the weights still move apart and stay above the floor.
    rec = run_maze(three_sarsa("wmv", WeightSpec("performance")), layout, runs=4, episodes=40, seed=0, keep_state=True)
    assert not np.allclose(rec.state.weights, WeightSpec().min_weight)
    assert (rec.state.weights.max(axis=1) - rec.state.weights.min(axis=1) > 1e-3).all()


def test_negative_first_run_raises(layout, amrls_wbc):
    with pytest.raises(ValueError):
        run_maze(amrls_wbc, layout, runs=3, episodes=2, first_run=-1)


@pytest.mark.parametrize("noise", [(-3, 2), (5, -1)])
def test_invalid_noise_raises(layout, amrls_wbc, noise):
    with pytest.raises(ValueError):
        run_maze(amrls_wbc, layout, runs=2, episodes=10, noise=noise)
