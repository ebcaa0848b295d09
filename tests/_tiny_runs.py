"""A few tiny runs of every runner, for comparing the pure-Python kernels with the compiled ones.

``tests/test_jit.py`` calls :func:`records` in its own (compiled) process and
runs this file with ``NUMBA_DISABLE_JIT=1``; the records must agree bit for
bit (the CPU times, which are measurements, are left out). Not a test module
itself: pytest does not collect it.
"""

from __future__ import annotations

import sys

import numpy as np

from amrls import EnsembleSpec, ExplorationSpec, LearnerSpec
from amrls.envs.maze import load_maze
from amrls.features.maps import FeatureMap
from amrls.runner.control import run_control
from amrls.runner.control import run_maze
from amrls.runner.pursuit import run_pursuit, run_random_pursuit


def records() -> dict[str, np.ndarray]:
    """Every array field of the records of the tiny runs, as ``{"runner.field": array}``."""
    three = EnsembleSpec(tuple(LearnerSpec(a, alpha=0.5, lam=0.5) for a in ("sarsa_lambda", "q_lambda", "ac_lambda")),
                         rule="wbc", exploration=ExplorationSpec(start=0.1, rate=0.95, schedule="exponential"))
    runs = {
        "maze": run_maze(three, load_maze("amrls10x10"), runs=2, episodes=3, seed=1),
        "cartpole": run_control(EnsembleSpec((LearnerSpec("q_lambda", alpha=0.1, lam=0.7),), rule="wmv"),
                                "cartpole", FeatureMap.boxes(), runs=2, max_episodes=5, episode_cap=300, seed=2),
        "mountain_car": run_control(
            EnsembleSpec((LearnerSpec("sarsa_lambda", alpha=0.05, lam=0.8, gamma=1.0),
                          LearnerSpec("q_lambda", alpha=0.05, lam=0.8, gamma=1.0)), rule="wbc",
                         exploration=ExplorationSpec(start=0.0)),
            "mountain_car", (FeatureMap.tiles([-1.2, -0.07], [0.6, 0.07], 9, 10),
                             FeatureMap.hashed_tiles([8 / 1.8, 8 / 0.14], 8, 4096)),
            runs=1, max_episodes=2, episode_cap=400, seed=3),
        "pursuit": run_pursuit(EnsembleSpec((LearnerSpec("q_lambda", alpha=0.5, lam=0.5),) * 2, rule="mv"),
                               runs=2, episodes=2, max_steps=300, seed=4),
        "random_pursuit": run_random_pursuit(runs=2, episodes=2, max_steps=300, seed=5),
    }
    return {f"{name}.{field}": value for name, rec in runs.items() for field, value in vars(rec).items()
            if isinstance(value, np.ndarray) and field != "cpu_seconds"}


if __name__ == "__main__":
    np.savez(sys.argv[1], **records())
