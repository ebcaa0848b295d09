"""The benchmark's summary over processes (``benchmarks/spread.py``)."""

from __future__ import annotations

from amrls.bench import PER_CORE_TARGETS, spread
from amrls.utils.clock import Rates


def test_spread_summarises_the_fastest_repeats_over_processes():
    single, amrls = PER_CORE_TARGETS  # the two per-core lines, targets 10 M and 3 M
    processes = [{single: Rates(rate, rate / 2), amrls: Rates(4e6, 1.0)} for rate in (9.0e6, 10.5e6, 10.0e6)]
    rows = {name: rest for name, *rest in spread(processes)}
    assert rows[single] == [9.0e6, 10.0e6, 10.5e6, 2]  # lowest, median, highest, processes at ≥ 10 M
    assert rows[amrls] == [4e6, 4e6, 4e6, 3]


def test_specialised_loop_makes_the_ensembles_records():
    # The specialised reference line measures line (a)'s learner only if it runs the same learner: same steps,
    # episode by episode, for each kind of spec it accepts.
    from dataclasses import replace

    import numpy as np

    from amrls.bench import SINGLE, specialised_sarsa_lambda
    from amrls.envs.maze import load_maze
    from amrls.learners import LearnerSpec
    from amrls.exploration import ExplorationSpec
    from amrls.runner.maze import run_maze
    from amrls.weights import WeightSpec

    maze = load_maze("amrls10x10")
    cases = {
        "the benchmark's spec": (SINGLE, 10_000),
        "replacing traces, PV": (replace(SINGLE, rule="pv", learners=(
            LearnerSpec("sarsa_lambda", alpha=0.2, lam=0.5, traces="replacing"),)), 10_000),
        "one-step SARSA, hill climber": (replace(SINGLE, learners=(LearnerSpec("sarsa", alpha=0.5),),
                                                 weights=WeightSpec("hill_climber")), 10_000),
        "no exploration (ties only)": (replace(SINGLE, exploration=ExplorationSpec(start=0.0)), 10_000),
        "episodes cut at 200 steps": (SINGLE, 200),
    }
    for name, (spec, max_steps) in cases.items():
        expected = run_maze(spec, maze, runs=3, episodes=40, seed=5, max_steps=max_steps).steps
        got = specialised_sarsa_lambda(spec, maze, runs=3, episodes=40, seed=5, max_steps=max_steps)
        assert np.array_equal(got, expected), name
        if max_steps == 10_000:  # they learned: the first episodes are the long ones
            assert got[:, :5].mean() > 2 * got[:, -5:].mean(), name
    assert (got == 200).sum() > 40  # the cut was reached, so the last case tested it


def test_specialised_loop_refuses_what_it_does_not_cover():
    from dataclasses import replace

    import pytest

    from amrls.bench import AMRLS_WBC, SINGLE, specialised_sarsa_lambda
    from amrls.envs.maze import load_maze
    from amrls.weights import WeightSpec

    maze = load_maze("amrls10x10")
    silent_voter = replace(SINGLE, weights=WeightSpec("fixed", initial=(0.0,)))  # WMV with weight 0: not a vote
    for spec in (AMRLS_WBC, silent_voter, replace(SINGLE, rule="bc")):
        with pytest.raises(ValueError, match="the specialised loop covers"):
            specialised_sarsa_lambda(spec, maze, runs=1, episodes=1)
    with pytest.raises(ValueError, match="must be ≥ 1"):
        specialised_sarsa_lambda(SINGLE, maze, runs=1, episodes=1, max_steps=0)
