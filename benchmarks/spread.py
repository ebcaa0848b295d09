"""How much the one-core maze lines move between processes: ``python benchmarks/spread.py [--processes N]``.

``amrls bench`` times each line in one process, as the fastest of five
repeats. Between processes the same build, loaded from the same numba cache,
moves by several per cent: address-space randomisation places its machine
code and arrays differently, and the rest of the machine does the rest. This
script times the one-core maze lines (a) and (b) in ``N`` fresh processes, exactly as ``amrls bench`` does, and prints the
lowest, median and highest of their fastest repeats, and how many processes
reached the project's target where a line has one.
"""

import argparse
import json
import subprocess
import sys

from amrls.bench import PER_CORE_TARGETS, Rates, spread

CHILD = ("import json; from amrls.bench import per_core_rates; "
         "print(json.dumps({k: list(v) for k, v in per_core_rates().items()}))")

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--processes", type=int, default=8)
    args = parser.parse_args()
    if args.processes < 1:
        parser.error(f"--processes must be ≥ 1, got {args.processes}")
    # Each child loads (or compiles) the kernels before timing; the parent runs nothing compiled, so no
    # idle worker threads of its own compete with the children for the cores.
    processes = []
    for i in range(args.processes):
        child = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True)
        if child.returncode != 0:
            last = child.stderr.strip().splitlines()[-1:] or ["no output"]
            sys.exit(f"spread.py: process {i + 1} failed: {last[0]}")
        processes.append({name: Rates(*rates) for name, rates in json.loads(child.stdout).items()})
        print(f"process {i + 1}/{args.processes}: " + "; ".join(f"{name} {rates.best:,.0f}"
                                                                  for name, rates in processes[-1].items()))
    print(f"\n{'line':<36} {'lowest':>12} {'median':>12} {'highest':>12}  at target")
    for name, low, median, high, at_target in spread(processes):
        target = "—" if at_target < 0 else f"{at_target}/{len(processes)} (≥ {PER_CORE_TARGETS[name] / 1e6:g} M)"
        print(f"{name:<36} {low:12,.0f} {median:12,.0f} {high:12,.0f}  {target}")
