"""The GARL lines of ``amrls bench``: the benchmark's policies balance (so its rates are of long episodes) and the
plain-Python references step the same policies through Gymnasium."""

from __future__ import annotations

import numpy as np

from amrls.bench import EBP_BOX, garl_policies, gymnasium_policy_loop, python_policy
from amrls.envs import get_task
from amrls.evolution.evaluate import evaluate_population
from amrls.evolution.policies import kind_code, policy_action


def test_benchmark_policies_balance():
    task = get_task("cartpole").make()
    for kind, genomes in garl_policies(n_policies=3).items():
        _, steps = evaluate_population(task, kind, genomes, np.zeros((1, 4)), max_steps=20_000,
                                       scale=1.0 / (2 * EBP_BOX))
        assert (steps == 20_000).all(), kind


def test_the_python_references_are_the_same_policies():
    """Each plain-Python twin takes the compiled policy's action (what the bench's "× Python" compares)."""
    rng = np.random.default_rng(3)
    scale = 1.0 / (2 * EBP_BOX)
    work = np.empty(100)
    for kind, genomes in garl_policies(n_policies=2).items():
        twin = python_policy(kind, genomes[0], scale)
        for obs in rng.uniform(-1, 1, (200, 4)) * EBP_BOX * 2:
            assert twin(obs) == policy_action(kind_code(kind), genomes[0], obs, scale, 2, work), kind
        assert gymnasium_policy_loop(twin, 300) == 300


def test_altitude_garl_line_measures_long_episodes():
    from amrls.bench import altitude_garl_line

    name, wall, cpu = altitude_garl_line(quick=True, n_policies=2)  # asserts inside: no episode failed
    assert "altitude" in name and wall.best > 0 and cpu.best > 0
