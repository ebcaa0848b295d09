"""Where HGATDRL loses GARL's altitude policy: the cloned table's greedy action against GARL's, before any TD update.

``python benchmarks/altitude_cloning.py [--plant damped] [--runs 10] [--seed 0]``

Run r's GARL search is study ``altitude-hgatdrl``'s (:mod:`amrls.experiments.hybrid`, its settings); its best
policy is cloned as the study clones it, into Table 5.16's sections and into prototype cells. Along GARL's own
100-s flight from +100 ft, every state is shown to the cloned table's greedy policy (ties from its stream, as the
study's "cloned table, before TD" flight breaks them): the share of the 5,000 states where it takes GARL's action,
and the share of the states in sections no recorded pair reached (all-zero Q: a tie among the 15 angles).
"""

import argparse
import math

import numpy as np

from amrls.evolution.cloning import clone_policy, clone_prototypes, initial_state
from amrls.experiments import hybrid as hy


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--plant", choices=tuple(hy.PLANTS), default="damped")
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    params, land = hy.plant_params(args.plant), hy.landscape(None, args.plant)
    spec = hy.conditions()[hy.SINGLE]
    shares = {"sections": [], "prototype cells": []}
    for run in range(args.runs):
        result = hy._search(args.seed, run, None, args.plant)
        flight = hy._garl_flight(params, result.best, land.scale)
        garl = hy.garl_controller(result.best, land.scale)
        states = flight.states[:-1]
        actions = np.array([garl(x) for x in states])
        tables = {
            "sections": (clone_policy(land.task, result.best, hy.FEATURES, starts=result.starts,
                                      max_steps=hy.GARL_STEPS, scale=land.scale, value=hy.CLONE_VALUE), hy.FEATURES),
        }
        proto = clone_prototypes(land.task, result.best, starts=result.starts, max_steps=hy.GARL_STEPS,
                                 scale=land.scale, value=hy.CLONE_VALUE, max_records=hy.MAX_RECORDS)
        tables["prototype cells"] = (proto, proto.feature_map)
        line = [f"run {run}: GARL {'holds' if math.isnan(flight.failed_at) else 'breaks'}"]
        for name, (cloned, fmap) in tables.items():
            greedy = hy.greedy_controller(spec, initial_state(spec, cloned.W, runs=1, n_actions=hy.altitude.N_ACTIONS),
                                          0, fmap)
            same = float(np.mean([greedy(x) == a for x, a in zip(states, actions)]))
            empty = float(np.mean([not cloned.W[:hy.altitude.N_ACTIONS, fmap.encode(x)[0]].any() for x in states]))
            shares[name].append((same, empty))
            line.append(f"{name}: {100 * same:.0f} % GARL's action, {100 * empty:.0f} % in unvalued cells")
        print("; ".join(line), flush=True)
    for name, values in shares.items():
        same, empty = np.mean(values, axis=0)
        print(f"{name}: mean {100 * same:.1f} % of GARL's flight with GARL's action, {100 * empty:.1f} % in cells "
              "the cloning gave no value")


if __name__ == "__main__":
    main()
