"""Bench line (a) of two source trees, in alternating fresh processes: is a change slower or faster?

The shared machine's speed drifts by tens of per cent between minutes, so two trees are compared only side by
side: process 1 runs tree A, process 2 tree B, process 3 tree A again, and so on. Each process imports
``amrls`` from its tree (``PYTHONPATH``) and measures ``amrls bench``'s line (a), one SARSA(λ) learner on the
maze on one core — the wall-clock rate of ``amrls.bench._compiled_line`` (best of its repeats) and the env-steps
per CPU-second of the records (best of five batches) — then prints one line; at the end, each tree's sorted
rates and median. The first process of a tree with a cold kernel cache compiles first (not timed).

Use::

    git archive OLD_COMMIT | tar -x -C /tmp/old
    python benchmarks/alternate.py /tmp/old .            # 3 pairs
    python benchmarks/alternate.py /tmp/old . --pairs 6
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

CHILD = """
import json, amrls
from amrls.bench import _compiled_line, SINGLE, SINGLE_CORE_RUNS
from amrls.envs.maze import load_maze
try:
    from amrls.runner.control import run_maze
except ImportError:  # trees before the maze moved into the control loop
    from amrls.runner.maze import run_maze
maze = load_maze('amrls10x10')
wall = _compiled_line(SINGLE, maze, SINGLE_CORE_RUNS, 100, 1)
cpu = max(r.steps.sum() / r.cpu_seconds.sum() for r in
          (run_maze(SINGLE, maze, runs=SINGLE_CORE_RUNS, episodes=100, seed=1, jobs=1) for _ in range(5)))
print(json.dumps([amrls.__file__, wall.best, float(cpu)]))
"""


def measure(tree: Path) -> tuple[str, float, float]:
    """One fresh process on ``tree``: (the amrls it imported, wall env-steps/s, env-steps per CPU-second)."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    child = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, env=env, cwd=tree)
    if child.returncode:
        sys.exit(f"alternate: the process on {tree} failed:\n{child.stderr[-2000:]}")
    imported, wall, cpu = json.loads(child.stdout.strip().splitlines()[-1])
    return imported, wall, cpu


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("first", type=Path, help="a source tree (e.g. a git archive of the commit before)")
    parser.add_argument("second", type=Path, help="another source tree (e.g. this checkout)")
    parser.add_argument("--pairs", type=int, default=3, help="processes per tree (default 3)")
    args = parser.parse_args(argv)
    trees = {str(args.first): args.first.resolve(), str(args.second): args.second.resolve()}
    for tree in trees.values():
        if not (tree / "amrls" / "__init__.py").is_file():
            sys.exit(f"alternate: {tree} holds no amrls package")
    rates: dict[str, list[tuple[float, float]]] = {name: [] for name in trees}
    for i in range(args.pairs):
        for name, tree in trees.items():
            imported, wall, cpu = measure(tree)
            rates[name].append((wall, cpu))
            print(f"{i} {name}: {imported}  wall {wall / 1e6:.2f} M/s, cpu {cpu / 1e6:.2f} M/CPU-s", flush=True)
    for name, values in rates.items():
        for column, label in ((0, "wall M/s"), (1, "M/CPU-s")):
            sorted_rates = sorted(v[column] for v in values)
            shown = ", ".join(f"{r / 1e6:.2f}" for r in sorted_rates)
            print(f"{name} {label}: {shown}; median {sorted_rates[len(sorted_rates) // 2] / 1e6:.2f}")


if __name__ == "__main__":
    main()
