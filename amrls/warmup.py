"""``amrls compile``: build every loop's kernels once, ahead of use, each loop in its own process, side by side.

numba compiles a loop the first time it runs and keeps the machine code in its on-disk cache; a loop is compiled
once for each kernel set of the ensembles it runs (``amrls.ensemble.core.kernel_set``: the base rules, learners
and weight methods, or all of them; the rule and the learners are numbers the loop reads), and separately for
each task of the control loop (the task's functions are part of the compiled type). This builds the base kernel
set, which the dissertation's maze and the package's defaults use; an ensemble with another rule, learner or
weight method compiles the full set at its first run. A tiny run of each loop here compiles
exactly what a real run of it would load later. Several processes compile at once — numba compiles in one thread
— so on two cores the warm-up takes about half its CPU time.
"""

from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context


def _spec():
    from amrls.ensemble import EnsembleSpec
    from amrls.learners import LearnerSpec

    return EnsembleSpec((LearnerSpec("q"),))


def _maze():
    from amrls.envs.maze import load_maze
    from amrls.runner.control import run_maze

    run_maze(_spec(), load_maze("amrls10x10"), runs=1, episodes=1, max_steps=5, jobs=1)


def _control(task: str):
    from amrls.runner.control import run_control

    run_control(_spec(), task, runs=1, max_episodes=1, episode_cap=5, jobs=1)


def _agent():
    import gymnasium as gym

    from amrls.ensemble import AMRLSAgent
    from amrls.training import evaluate, train

    env = gym.make("amrls/Maze-v0")
    agent = AMRLSAgent(_spec(), n_features=env.observation_space.n, n_actions=env.action_space.n, seed=0)
    train(agent, env, episodes=1, max_steps=5)
    evaluate(agent, env, episodes=1, max_steps=5)


def _pursuit():
    from amrls.runner.pursuit import run_pursuit

    run_pursuit(_spec(), runs=1, episodes=1, max_steps=5, jobs=1)


def _garl():
    import numpy as np

    from amrls.bench import garl_policies
    from amrls.envs import get_task
    from amrls.evolution.evaluate import evaluate_population

    task = get_task("cartpole").make()
    for kind, genomes in garl_policies(n_policies=2, n_exemplars=3).items():
        evaluate_population(task, kind, genomes, np.zeros((1, 4)), max_steps=5, jobs=1)


LOOPS = {
    "maze": (_maze, ()),
    "cartpole": (_control, ("cartpole",)),
    "mountain_car": (_control, ("mountain_car",)),
    "pitch": (_control, ("pitch",)),
    "altitude": (_control, ("altitude",)),
    "slippery_grid": (_control, ("slippery_grid",)),
    "agent": (_agent, ()),
    "pursuit": (_pursuit, ()),
    "garl": (_garl, ()),
}
"""Every loop ``amrls compile`` builds: the control loop for each of the package's tasks (the maze's through
``run_maze``, which also runs its greedy path), the
step-at-a-time agent (``amrls train`` / ``evaluate``, ``AMRLS.learn``), the pursuit runner, GARL's evaluator."""


def _build(name: str) -> tuple[str, float, int]:
    """Run loop ``name`` once in this process; ``(name, CPU seconds, functions numba compiled)``."""
    from numba.core import event

    from amrls.utils import jit

    jit.compile_notice.enabled = False
    compiled = []

    class Count(event.Listener):
        def on_start(self, ev):
            compiled.append(ev)

        def on_end(self, ev):
            pass

    event.register("numba:compile", Count())
    start = time.process_time()
    fn, args = LOOPS[name]
    fn(*args)
    return name, time.process_time() - start, len(compiled)


def compile_all(names=None, jobs: int | None = None, echo=print) -> list[tuple[str, float, int]]:
    """Build the loops ``names`` (default: every one of :data:`LOOPS`) in ``jobs`` processes (default: the cores);
    ``echo`` gets a line per loop as it finishes. Returns ``(name, CPU seconds, functions compiled)`` per loop."""
    import os

    names = list(LOOPS) if not names else list(names)
    unknown = [n for n in names if n not in LOOPS]
    if unknown:
        raise ValueError(f"unknown loop(s) {', '.join(unknown)}; choose from {', '.join(LOOPS)}")
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(names)))
    done = []
    with ProcessPoolExecutor(jobs, mp_context=get_context("spawn")) as pool:
        for future in as_completed([pool.submit(_build, n) for n in names]):
            name, cpu, count = future.result()
            done.append((name, cpu, count))
            echo(f"{name:<13} {cpu:6.1f} s CPU  " + (f"{count} functions compiled" if count else "cached already"))
    return done
