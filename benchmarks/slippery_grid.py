"""Env-steps per second of a user's stochastic tabular task (amrls.envs.slippery_grid) in the compiled ``train()``.

``python benchmarks/slippery_grid.py [--quick]`` prints, beside the reference line of ``amrls bench`` (plain
NumPy SARSA(λ) on the maze, :func:`amrls.bench.numpy_sarsa_lambda`), one SARSA(λ) learner on the slippery grid
on one core: through ``amrls.training.train`` (a tabular ``AMRLSAgent`` on ``TaskEnv("slippery_grid")``, which
runs the compiled control loop) and through ``run_control`` itself. The target (issue 26): ≥ 1 M env-steps/s.
Compilation happens before timing (a warm-up call), as the on-disk cache makes it for every later process.
"""

from __future__ import annotations

import argparse

from amrls.bench import SINGLE, PrintedLines, numpy_sarsa_lambda
from amrls.envs import TaskEnv
from amrls.envs.maze import load_maze
from amrls.runner.control import run_control
from amrls.training import make_agent, train
from amrls.utils.clock import measure_rates

TARGET = 1e6
EPISODE_CAP = 200


def train_steps(episodes: int) -> int:
    """Env steps of ``train()`` for ``episodes`` episodes of a fresh agent (the bench's one SARSA(λ) learner)."""
    env = TaskEnv("slippery_grid", random_start=1.0)
    agent = make_agent(SINGLE, env, seed=0)
    return sum(h.steps for h in train(agent, env, episodes=episodes, max_steps=EPISODE_CAP, compiled=True))


def control_steps(episodes: int) -> int:
    records = run_control(SINGLE, "slippery_grid", runs=1, max_episodes=episodes, episode_cap=EPISODE_CAP, jobs=1,
                          random_start=True)
    return int(records.total_steps.sum())


def main(quick: bool = False) -> None:
    episodes = 2_000 if quick else 20_000
    train_steps(10), control_steps(10)  # compile (or load) first
    reference = measure_rates(lambda: numpy_sarsa_lambda(load_maze("amrls10x10"), 5 if quick else 30),
                              repeats=1 if quick else 3)
    lines = PrintedLines(reference)
    lines.append(("reference: plain NumPy SARSA(λ), 1 run, 1 core", reference))
    repeats = 2 if quick else 5
    lines.append(("slippery grid SARSA(λ), train(), 1 core", measure_rates(lambda: train_steps(episodes), repeats)))
    lines.append(("slippery grid SARSA(λ), run_control, 1 core",
                  measure_rates(lambda: control_steps(episodes), repeats)))
    print(f"target: ≥ {TARGET:,.0f} env-steps/s in train()")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true")
    main(parser.parse_args().quick)
