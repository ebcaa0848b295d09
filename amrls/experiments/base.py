"""Experiments are data: an id, the studies (sets of seeded runs) it needs, and how it summarises them.

A *study* is a pure function ``(runs, seed, jobs, progress) -> {condition: records}``;
experiments that need the same study (Tables 5.1, 5.2 and Figure 5.2 share
their runs) get it computed once per ``reproduce`` call. Records carry run
indices, so a study split over processes or machines recombines unchanged.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np


@dataclass(frozen=True)
class Record:
    """One measured number of a table or figure, beside the dissertation's."""

    experiment: str
    row: str
    column: str
    metric: str
    mean: float
    std: float
    runs: int
    paper: float | None = None
    paper_std: float | None = None

    def to_dict(self) -> dict:
        d = asdict(self)
        for key in ("mean", "std", "paper", "paper_std"):
            if d[key] is not None and not math.isfinite(d[key]):
                d[key] = None
        return d


@dataclass
class Study:
    """A named set of conditions, each a batch of seeded runs; ``run`` computes them."""

    key: str
    description: str
    run: Callable[..., dict[str, Any]]
    default_runs: int = 50


@dataclass
class Experiment:
    """One table or figure of the dissertation."""

    id: str
    title: str
    section: str
    studies: tuple[str, ...]
    summarize: Callable[[dict[str, dict[str, Any]], "Experiment"], list[Record]]
    figures: Callable[[dict[str, dict[str, Any]], Path], list[Path]] | None = None
    notes: str = ""
    comparison: str = ""
    extra: dict = field(default_factory=dict)


def write_episodes_csv(path: Path, study_results: dict[str, dict[str, Any]]) -> None:
    """One row per (study, condition, run, episode): the tidy per-episode records."""
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["study", "condition", "run", "episode", "steps", "return", "success", "cpu_seconds"])
        for study_key, conditions in study_results.items():
            for condition, records in conditions.items():
                for rows in records.episode_rows():
                    writer.writerow([study_key, condition, *rows])


def format_number(value: float | None) -> str:
    """A measured or published number to four significant digits (CPU times are milliseconds); "—" for none."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    return f"{value:.4g}"


def write_report(path: Path, experiment: Experiment, records: list[Record], figures: list[Path],
                 runs: int, seed: int) -> None:
    """A markdown report: every measured number beside the published one."""
    lines = [f"# {experiment.id}: {experiment.title}", "", f"Dissertation {experiment.section}. "
             f"{runs} runs, seed {seed}.", ""]
    if experiment.notes:
        lines += [experiment.notes, ""]
    lines += ["| row | column | metric | measured mean | measured std | paper mean | paper std | runs |",
              "|---|---|---|---|---|---|---|---|"]
    for rec in records:
        lines.append(f"| {rec.row} | {rec.column} | {rec.metric} | {format_number(rec.mean)} | "
                     f"{format_number(rec.std)} | {format_number(rec.paper)} | {format_number(rec.paper_std)} | "
                     f"{rec.runs} |")
    if experiment.comparison:
        lines += ["", "## Measured against published", "", experiment.comparison]
    for fig in figures:
        lines += ["", f"![{fig.stem}]({fig.name})"]
    path.write_text("\n".join(lines) + "\n")


def write_outputs(out_dir: Path, experiment: Experiment, study_results: dict[str, dict[str, Any]],
                  runs: int, seed: int) -> tuple[list[Record], list[Path]]:
    """Write ``summary.json``, ``report.md``, ``episodes.csv`` and the figures of one experiment."""
    out_dir.mkdir(parents=True, exist_ok=True)
    needed = {key: study_results[key] for key in experiment.studies}
    records = experiment.summarize(needed, experiment)
    figures = experiment.figures(needed, out_dir) if experiment.figures else []
    (out_dir / "summary.json").write_text(json.dumps([r.to_dict() for r in records], indent=2, ensure_ascii=False))
    write_episodes_csv(out_dir / "episodes.csv", needed)
    write_report(out_dir / "report.md", experiment, records, figures, runs, seed)
    return records, figures


def mean_std(values) -> tuple[float, float]:
    """Mean and (population) standard deviation across runs."""
    values = np.asarray(values, dtype=np.float64)
    return float(values.mean()), float(values.std())
