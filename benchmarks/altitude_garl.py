"""GARL (EBP) on the 747 altitude task: how many of its frozen policies hold the altitude from +100 ft.

``python benchmarks/altitude_garl.py [--plant bare|damped] [--population 40] [--generations 100]
[--starts fixed|uniform] [--steps 3000] [--runs 10] [--seed 1]``

Run r is the search of study ``altitude-hgatdrl``'s run r (:mod:`amrls.experiments.hybrid`: its landscape, its
GARL stream, Eq. 4.1's fitness), with the settings given instead of the module's; its best policy then flies the
study's 100-s flight from +100 ft. ``--starts fixed``: the start altitudes ``START_ALTITUDES`` (+100, −100, +50,
−50 ft); ``uniform``: 4 drawn uniform in ±100 ft once a run (the reading before). Prints one line per run (fitness;
holds, or when it breaks a rule; overshoot %, 2 % settling s to the target, steady-state error %) and the count.
With the study's settings and seed the flights are the study's GARL flights. docs/hybrid.md's screens are these.
"""

import argparse
import math
import time

from amrls.envs import altitude_lqr as lqr
from amrls.experiments import hybrid as hy


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--plant", choices=tuple(hy.PLANTS), default="bare")
    parser.add_argument("--population", type=int, default=hy.POPULATION)
    parser.add_argument("--generations", type=int, default=None, help="default: the study's for the plant")
    parser.add_argument("--starts", choices=("fixed", "uniform"), default="fixed")
    parser.add_argument("--steps", type=int, default=hy.GARL_STEPS)
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    hy.POPULATION, hy.GARL_STEPS = args.population, args.steps
    if args.generations is not None:
        hy.GENERATIONS = hy.DAMPED_GENERATIONS = args.generations
    if args.starts == "uniform":
        hy.START_ALTITUDES = None
    params = hy.plant_params(args.plant)
    clock, holds = time.perf_counter(), 0
    for run in range(args.runs):
        result = hy._search(args.seed, run, None, args.plant)
        flight = hy._garl_flight(params, result.best, hy.landscape(None, args.plant).scale)
        held = math.isnan(flight.failed_at)
        holds += held
        m = lqr.rollout_metrics(flight, params)
        print(f"run {run}: fitness {result.best_fitness:,.1f}, " + ("holds" if held else
              f"breaks a rule at {flight.failed_at:.1f} s") + f"; overshoot {m.overshoot:.1f} %, settling "
              f"{m.settling_time:.1f} s, error {m.steady_state_error:.2f} %", flush=True)
    print(f"{args.plant}, N_c = {args.population} × {hy.garl_config(args.plant).generations} generations, "
          f"{args.starts} starts, {args.steps} steps: {holds} of {args.runs} hold "
          f"({time.perf_counter() - clock:.0f} s)")


if __name__ == "__main__":
    main()
