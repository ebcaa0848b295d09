"""Each weight method against the best member over the whole run, on the maze (Table 5.1's λ set) or the
mountain car (Fig 5.13's λ set), the rule the package's default (WNQV): a quick check, not a league.

Use::

    python benchmarks/selection_check.py maze 10 hedge esbas balancing return_credit return_overlap
    python benchmarks/selection_check.py mc 5 hedge esbas balancing return_credit return_overlap

(task, runs per seed, methods). Prints, per seed 0 and 1, each member's mean steps per episode over the
run, and each method's mean over the run / the best member's (over the last 20 %: / the best member's
there). docs/ensemble-quality.md reports these numbers.
"""

import sys

from amrls import EnsembleSpec
from amrls.ensemble import DEFAULT_RULE
from amrls.envs.maze import load_maze
from amrls.experiments import maze as mz
from amrls.experiments import mountain_car as mc
from amrls.runner.control import run_control
from amrls.runner.control import run_maze
from amrls.weights import WeightSpec

EPISODES = 100


def main(task: str, runs: int, methods: list[str]) -> None:
    if task == "maze":
        learners, exploration, maze = [mz.sarsa(lam) for lam in mz.LAMBDAS], mz.EXPLORATION, load_maze("amrls10x10")

        def steps(spec, seed):
            return run_maze(spec, maze, runs=runs, episodes=EPISODES, seed=seed, jobs=1).steps
    else:
        learners, exploration = [mc.sarsa(lam, mc.ENSEMBLE_ALPHA) for lam in mc.ENSEMBLE_LAMBDAS], mc.EXPLORATION

        def steps(spec, seed):
            return run_control(spec, "mountain_car", mc.tiles(), runs=runs, max_episodes=EPISODES,
                               episode_cap=mc.EPISODE_CAP, seed=seed, jobs=1).steps
    tail = EPISODES * 4 // 5
    for seed in (0, 1):
        members = [steps(EnsembleSpec((learner,), rule=DEFAULT_RULE, weights=WeightSpec("fixed"),
                                      exploration=exploration), seed) for learner in learners]
        best, best_tail = min(m.mean() for m in members), min(m[:, tail:].mean() for m in members)
        line = [f"seed {seed} members " + " ".join(f"{m.mean():.1f}" for m in members)]
        for method in methods:
            s = steps(EnsembleSpec(tuple(learners), rule=DEFAULT_RULE, weights=WeightSpec(method),
                                   exploration=exploration), seed)
            line.append(f"{method} {s.mean() / best:.2f} (last 20%: {s[:, tail:].mean() / best_tail:.2f})")
        print(task, " | ".join(line), flush=True)


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), sys.argv[3:])
