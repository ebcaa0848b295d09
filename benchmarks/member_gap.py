"""How much of the ensemble's gap is its members learning from actions they did not choose (issue #24).

``python benchmarks/member_gap.py [--runs 20] [--seed 0] [--jobs 2] [--all | --settings "cliff lambda" ...]``

For each open-league setting (:mod:`amrls.experiments.league_open`), the default ensemble
(:data:`~amrls.ensemble.DEFAULT_RULE` + :data:`~amrls.ensemble.DEFAULT_WEIGHTS`) is trained for the task's budget
on the league's own stream of that condition, then three final greedy policies are scored, each on the league's
greedy stream (costs: the task's largest return minus the mean greedy return, lower is better):

* **ensemble**: the ensemble's own greedy policy (the league's "final greedy policy" of the default);
* **inside**: each member's own greedy policy from the ensemble-trained state
  (:func:`amrls.runner.budget.member_view`: the member's slice of the state as a one-learner agent), which learned
  from the transitions of the actions the ensemble chose;
* **alone**: the same member trained alone for the same budget (the league's member conditions, their streams).

``inside`` worse than ``alone``: the members learned worse from the ensemble's actions. ``ensemble`` worse than the
best ``inside``: the vote is worse than its best member. The numbers are the league's: with the same seed and runs
the ``ensemble`` and ``alone`` columns are the committed league page's (docs/league-runs/open-league-seed0.md).
"""

import argparse
import math
import time

import numpy as np

from amrls.ensemble import DEFAULT_RULE, DEFAULT_WEIGHTS
from amrls.experiments import league
from amrls.experiments import league_open as lo
from amrls.experiments.base import condition_stream

DEFAULT_SETTINGS = ("cliff lambda", "taxi algorithms", "frozenlake8 lambda", "frozenlake4 lambda")


def measure(setting: lo.OpenSetting, runs: int, seed: int, jobs: int) -> dict:
    """Mean greedy costs of the ensemble, each member inside it, and each member alone."""
    task, study = setting.task, lo.study_key(setting.id)
    spec = setting.ensemble(DEFAULT_RULE, DEFAULT_WEIGHTS)
    stream = condition_stream(study, league.pair_label(DEFAULT_RULE, DEFAULT_WEIGHTS))
    rec = lo._compiled(spec, task, setting.maps, runs=runs, seed=seed, stream=stream, jobs=jobs,
                       greedy_episodes=task.greedy_episodes, keep_state=True)
    inside = task.bound - lo.member_greedy(setting, spec, rec.state, seed=seed, stream=stream, jobs=jobs)
    alone = []
    for k in range(spec.m):
        maps = setting.member_maps((k,))
        solo = lo.train(setting.ensemble("wmv", "accumulative", (k,)), task, None if maps is None else maps[0],
                        runs=runs, seed=seed, stream=condition_stream(study, league.member_label(setting, k)),
                        jobs=jobs)
        alone.append(float(np.mean(task.bound - solo.greedy)))
    return {"ensemble": float(np.mean(task.bound - rec.greedy)), "inside": inside.mean(axis=0).tolist(),
            "alone": alone}


def row(setting: lo.OpenSetting, result: dict) -> list[str]:
    floor = setting.floor
    members = [f"{label} {inside:.4g} / {alone:.4g}"
               for label, inside, alone in zip(setting.labels, result["inside"], result["alone"])]
    best_inside, best_alone = min(result["inside"]), min(result["alone"])
    return ([setting.id, f"{result['ensemble']:.4g}"] + members
            + [f"{league.ratio(best_inside, best_alone, floor):.2f}",
               f"{league.ratio(result['ensemble'], best_inside, floor):.2f}",
               f"{league.ratio(result['ensemble'], best_alone, floor):.2f}"])


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=lo.DEFAULT_RUNS)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--settings", nargs="+", default=list(DEFAULT_SETTINGS),
                        help=f"open-league setting ids (default: {', '.join(DEFAULT_SETTINGS)})")
    parser.add_argument("--all", action="store_true", help="every setting of the compiled loops (all but Blackjack)")
    args = parser.parse_args()
    compiled = [s for s, v in lo.SETTINGS.items() if v.task.kind != "gym"]
    if args.all:
        args.settings = compiled
    if args.runs < 1 or args.seed < 0 or args.jobs < 1:
        parser.error(f"--runs and --jobs must be ≥ 1 and --seed ≥ 0; got {args.runs}, {args.jobs}, {args.seed}")
    unknown = [s for s in args.settings if s not in compiled]
    if unknown:
        parser.error(f"unknown or not compiled setting(s) {unknown}; choose from " + ", ".join(compiled))
    rows = []
    for name in args.settings:
        started = time.perf_counter()
        rows.append(row(lo.SETTINGS[name], measure(lo.SETTINGS[name], args.runs, args.seed, args.jobs)))
        print(f"# {name}: {time.perf_counter() - started:.0f} s", flush=True)
    header = (["setting", "ensemble"] + [f"member {k + 1}: inside / alone" for k in range(3)]
              + ["best inside / best alone", "ensemble / best inside", "ensemble / best alone"])
    print(f"\nMean final greedy cost over {args.runs} runs, seed {args.seed} (lower is better; ratios with both "
          "sides raised to the task's floor, as the league's):\n")
    for line in league.markdown_table(header, rows):
        print(line)
    if not all(math.isfinite(float(r[1])) for r in rows):
        raise SystemExit("member_gap.py: a greedy cost is not finite")
