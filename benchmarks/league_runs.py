"""The league runs behind docs/ensemble-default.md: run a league's studies into a store, then summarise them.

    python benchmarks/league_runs.py run dissertation 1 10 OUT   # the choice set (fault studies left out)
    python benchmarks/league_runs.py run open 0 20 OUT           # the report set
    python benchmarks/league_runs.py report dissertation OUT [PAGE.md]   # ranking and the pre-registered choice
    python benchmarks/league_runs.py report open OUT [PAGE.md]

`run` stores each study as `amrls reproduce` does (OUT/studies/KEY/, reused when run again with the same code).
`report` reads the stored records back as they were written (whichever code fingerprint they carry: the records
of a study do not depend on the summary code) and prints the ranking; PAGE.md gets the league's full details.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from amrls.experiments import STUDIES, league, league_open, run_study
from amrls.experiments.store import records_class, study_dir

PREFIX = {"dissertation": "league-", "open": "open-"}


def run(which: str, seed: int, runs: int, out: Path) -> None:
    keys = [k for k in STUDIES if k.startswith(PREFIX[which]) and "faults" not in k]
    t0 = time.time()
    for key in keys:
        t = time.time()
        _, status = run_study(STUDIES[key], runs=runs, seed=seed, jobs=1, out=out)
        print(f"{key}: {status} in {time.time() - t:.0f} s (total {time.time() - t0:.0f} s)", flush=True)


def load(out: Path, which: str) -> dict:
    """``{study key: {condition: records}}`` of the league's studies stored under ``out``."""
    results = {}
    for key in STUDIES:
        folder = study_dir(out, key)
        if not key.startswith(PREFIX[which]) or not (folder / "study.json").is_file():
            continue
        document = json.loads((folder / "study.json").read_text())
        with np.load(folder / "records.npz", allow_pickle=False) as data:
            conditions = {}
            for k, entry in enumerate(document["conditions"]):
                values = {name: data[f"{k}/{name}"] for name in entry["arrays"]}
                values.update({n: tuple(v) if isinstance(v, list) else v for n, v in entry["fields"].items()})
                conditions[entry["label"]] = records_class(entry["type"])(**values)
        results[key] = conditions
    return results


def report(which: str, out: Path, page: Path | None) -> None:
    results = load(out, which)
    if which == "dissertation":
        rows = league.ranking(results)
        print(f"{len(league.present(results))} settings")
        print("\n".join(league.ranking_table(rows)))
        print("pre-registered choice:", league.preregistered_choice(rows))
        details = league._details(results)
    else:
        print(f"{len(league_open.present(results))} settings")
        details = league_open._details(results)
        print(details[details.index("## Ranking"):])
    if page:
        page.write_text(details)


if __name__ == "__main__":
    if sys.argv[1] == "run":
        run(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), Path(sys.argv[5]))
    else:
        report(sys.argv[2], Path(sys.argv[3]), Path(sys.argv[4]) if len(sys.argv) > 4 else None)
