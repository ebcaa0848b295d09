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
    # The ceiling line is only a ceiling of line (a) if it runs the same learner: same steps, episode by episode.
    from dataclasses import replace

    import numpy as np

    from amrls.bench import SINGLE, specialised_sarsa_lambda
    from amrls.envs.maze import load_maze
    from amrls.learners import LearnerSpec
    from amrls.runner.maze import run_maze

    maze = load_maze("amrls10x10")
    replacing = replace(SINGLE, learners=(LearnerSpec("sarsa_lambda", alpha=0.2, lam=0.5, traces="replacing"),),
                        rule="pv")
    for spec in (SINGLE, replacing):
        expected = run_maze(spec, maze, runs=3, episodes=40, seed=5).steps
        got = specialised_sarsa_lambda(spec, maze, runs=3, episodes=40, seed=5)
        assert np.array_equal(got, expected)
        assert got[:, :5].mean() > 4 * got[:, -5:].mean()  # and they learned (measured: 765 vs 88, 711 vs 97 steps)


def test_specialised_loop_refuses_what_it_does_not_cover():
    import pytest

    from amrls.bench import AMRLS_WBC, specialised_sarsa_lambda
    from amrls.envs.maze import load_maze

    with pytest.raises(ValueError, match="one sarsa_lambda learner"):
        specialised_sarsa_lambda(AMRLS_WBC, load_maze("amrls10x10"), runs=1, episodes=1)
