"""The GARL lines of ``amrls bench``: the benchmark's policies balance (so its rates are of long episodes) and the
Gymnasium reference steps the same LCBP."""

from __future__ import annotations

import numpy as np

from amrls.bench import EBP_BOX, GARL_GAIN, garl_policies, gymnasium_lcbp_loop
from amrls.envs import get_task
from amrls.evolution.evaluate import evaluate_population


def test_benchmark_policies_balance():
    task = get_task("cartpole").make()
    for kind, genomes in garl_policies(n_policies=3).items():
        _, steps = evaluate_population(task, kind, genomes, np.zeros((1, 4)), max_steps=20_000,
                                       scale=1.0 / (2 * EBP_BOX))
        assert (steps == 20_000).all(), kind


def test_gymnasium_reference_loop():
    assert gymnasium_lcbp_loop(GARL_GAIN, 300) == 300


def test_altitude_garl_line_measures_long_episodes():
    from amrls.bench import altitude_garl_line

    name, wall, cpu = altitude_garl_line(quick=True, n_policies=2)  # asserts inside: no episode failed
    assert "altitude" in name and wall.best > 0 and cpu.best > 0
