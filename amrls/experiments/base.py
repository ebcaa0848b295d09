"""Experiments are data: an id, the studies (sets of seeded runs) it needs, and how it summarises them.

A *study* is an ordered set of *conditions* — one learner or ensemble on one
task, the cells of a dissertation table (Chapters 4 and 5) — each run ``runs`` times
under one seed. Each section module (one per dissertation section, and the league's two:
:data:`amrls.experiments.SECTIONS`) declares each study's conditions once, as a mapping
condition label → :data:`RunBatch`; :func:`run_conditions` runs every study,
and a study's size (its number of conditions, for progress bars) is the
length of that mapping. Experiments that need the same study (Tables 5.1,
5.2 and Figure 5.2 share their runs) get it computed once per ``reproduce``
call.

Random streams
--------------
Run ``r`` of a condition draws from children of ``SeedSequence([seed,
stream])`` that belong to run ``r`` alone (:func:`amrls.utils.rng.make_states`:
child ``r``; in the pursuit domain one child per predator and one for the
environment, :mod:`amrls.runner.pursuit`), where the condition's ``stream``
is :func:`condition_stream` of (study key, condition label): the first 64
bits of the BLAKE2b hash of both. A
condition's runs therefore depend only on the seed, its study, its label and
its own settings — not on which other conditions its study has, nor on their
order, nor on ``jobs`` or how its runs are chunked — and two conditions
(within a study or across studies) never share a stream, unless their 64-bit
hashes collide (``tests/test_experiments.py`` checks that none of the
registered ones do). Renaming a condition or its study changes its runs.

Runs are computed in chunks (:data:`RUN_CHUNK` by default, :mod:`amrls.experiments.chunks`, which also
defines :func:`condition_stream`; both are re-exported here) so that progress can be
reported as they finish; records carry run indices, and
:func:`amrls.runner.records.concatenate_records` joins the chunks, so a study
split over processes or machines recombines unchanged.

The modules import one way: ``store`` (files) ← ``chunks`` (runs) ← ``base`` (studies, experiments, reports)
← the section modules ← :mod:`amrls.experiments`.
"""

from __future__ import annotations

import json
import math
import os
import shutil
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path
from typing import Any, Callable, Collection, Mapping, Protocol

import numpy as np

from amrls import __version__
from amrls.experiments.chunks import RUN_CHUNK, condition_stream, run_chunks
from amrls.experiments.plotting import figure_options
from amrls.experiments.store import (TABLES, atomic_write, atomic_write_text, code_fingerprint, link_file, study_dir,
                                     write_episode_rows, write_run_rows)

__all__ = ["RUN_CHUNK", "Experiment", "Record", "RunBatch", "Study", "condition_stream", "format_number", "mean_std",
           "run_conditions", "trained_agent", "write_episodes_csv", "write_outputs", "write_report"]


class RunBatch(Protocol):
    """Runs ``first_run .. first_run + runs - 1`` of one condition under ``(seed, stream)``; returns its records.

    Every runner fits with its task settings bound (``functools.partial``), e.g.
    :func:`~amrls.runner.control.run_control` or :func:`~amrls.runner.pursuit.run_pursuit`; the section modules
    bind theirs (``maze_batches``, ``cartpole_batches``, …).
    """

    def __call__(self, *, runs: int, seed: int, stream: int, first_run: int, jobs: int | None) -> Any: ...


def run_conditions(study: str, conditions: Mapping[str, RunBatch], *, runs: int, seed: int, jobs: int | None,
                   progress: Callable[[int], None] | None = None, chunk: int | None = None, backend=None,
                   store=None, report=None) -> dict[str, Any]:
    """Run every condition of ``study`` ``runs`` times under ``seed``; ``{label: records}`` in the given order.

    Each condition's runs are computed ``chunk`` at a time (default
    :func:`~amrls.experiments.chunks.default_chunk`; on ``backend``: this process by default, or a Ray
    cluster; resumed from and saved to the chunk ``store`` when given: :mod:`amrls.experiments.chunks`),
    ``progress(n)`` called after each chunk of ``n`` runs, and the chunks concatenated; the records do not
    depend on ``chunk``, ``jobs`` or the backend.
    """
    return run_chunks(study, conditions, runs=runs, seed=seed, jobs=jobs, chunk=chunk, backend=backend, store=store,
                      progress=progress, report=report)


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
    """A named set of conditions, each a batch of seeded runs.

    ``conditions()`` builds the ordered mapping label → :data:`RunBatch` afresh
    on each call, so a section's settings are read when the study runs (a test
    can shorten a task by patching them); building it runs and compiles nothing.
    ``requires`` names the optional modules its runs import
    (:data:`amrls.utils.extras.OPTIONAL`), checked before any study of a ``reproduce`` runs.
    """

    key: str
    description: str
    conditions: Callable[[], Mapping[str, RunBatch]]
    default_runs: int = 50
    requires: tuple[str, ...] = ()

    @property
    def size(self) -> int:
        """The number of conditions: a study of R runs calls ``progress`` for ``size · R`` runs in all."""
        return len(self.conditions())

    def run(self, runs: int, seed: int, jobs: int | None, progress: Callable[[int], None] | None = None,
            **options) -> dict[str, Any]:
        """``{condition label: records}`` of ``runs`` runs of every condition (:func:`run_conditions`; ``options``:
        its ``chunk``, ``backend``, ``store``, ``report``)."""
        return run_conditions(self.key, self.conditions(), runs=runs, seed=seed, jobs=jobs, progress=progress,
                              **options)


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
    # Markdown sections computed from the results (tables that are not one row per record), after the records.
    details: Callable[[dict[str, dict[str, Any]]], str] | None = None
    # Whether ``reproduce all`` includes it (the league is not a table of the dissertation, and is long).
    in_all: bool = True


def write_episodes_csv(path: Path, study_results: dict[str, dict[str, Any]]) -> None:
    """The per-episode records of ``{study: {condition: records}}`` (``docs/outputs.md``); a first column
    ``study`` when there are several studies."""
    several = len(study_results) > 1

    def write(handle):
        write_episode_rows(handle, "" if several else None, {})  # the header
        for study_key, conditions in study_results.items():
            write_episode_rows(handle, study_key if several else None, conditions, header=False)

    atomic_write(path, write)


def format_number(value: float | None) -> str:
    """A measured or published number to four significant digits, so a CPU time of milliseconds keeps its digits
    (``0.003812``); "—" for none."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    return f"{value:.4g}"


def write_report(path: Path, experiment: Experiment, records: list[Record], figures: list[Path],
                 runs: int, seed: int, *, data: list[Path] = (), details: str = "") -> None:
    """A markdown report: every measured number beside the published one; ``data`` lists the episode files."""
    lines = [f"# {experiment.id}: {experiment.title}", "", f"Dissertation {experiment.section}. "
             f"{runs} runs, seed {seed}; amrls {__version__}, code {code_fingerprint()[:12]}.", ""]
    if experiment.notes:
        lines += [experiment.notes, ""]
    lines += ["| row | column | metric | measured mean | measured std | paper mean | paper std | runs |",
              "|---|---|---|---|---|---|---|---|"]
    for rec in records:
        lines.append(f"| {rec.row} | {rec.column} | {rec.metric} | {format_number(rec.mean)} | "
                     f"{format_number(rec.std)} | {format_number(rec.paper)} | {format_number(rec.paper_std)} | "
                     f"{rec.runs} |")
    if details:
        lines += ["", details.rstrip("\n")]
    if experiment.comparison:
        lines += ["", "## Measured against published", "", experiment.comparison]
    for fig in figures:
        lines += ["", f"![{fig.stem}]({fig.name})"]
    if data:
        lines += ["", "## Data", "", "Tables (columns in `docs/outputs.md`): "
                  + ", ".join(f"[{p}]({p})" for p in data) + "."]
    atomic_write_text(path, "\n".join(lines) + "\n")


def write_outputs(out_dir: Path, experiment: Experiment, study_results: dict[str, dict[str, Any]],
                  runs: int, seed: int, *, stored: Collection[str] = (), figure_format: str | None = None,
                  dpi: int | None = None) -> tuple[list[Record], list[Path]]:
    """Write ``summary.json``, ``report.md``, the episodes and the figures of one experiment into ``out_dir``.

    The tables of a study in ``stored`` (saved by ``reproduce`` beside ``out_dir``, ``../studies/KEY/``:
    :mod:`amrls.experiments.store`) are linked as ``episodes.csv`` and ``runs.csv`` (``KEY.episodes.csv``,
    ``KEY.runs.csv`` when the experiment reads several studies), not copied; any other study's are written here.
    ``figure_format`` (png, pdf, svg) and ``dpi`` apply to figures saved through
    :func:`amrls.experiments.plotting.save_figure`.
    """
    # Everything is written into a staging folder beside out_dir, which then replaces out_dir whole: a kill
    # or a crash never leaves one run's figures under another run's report (the staging folder has the
    # same parent, so the links into ../studies/ stay valid after the swap).
    staging = out_dir.parent / f".{out_dir.name}.new"
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)
    needed = {key: study_results[key] for key in experiment.studies}
    records = experiment.summarize(needed, experiment)
    with figure_options(figure_format, dpi):
        figures = experiment.figures(needed, staging) if experiment.figures else []
    atomic_write_text(staging / "summary.json",
                      json.dumps([r.to_dict() for r in records], indent=2, ensure_ascii=False))
    data = []
    for key in needed:
        prefix = "" if len(needed) == 1 else f"{key}."
        folder = study_dir(out_dir.parent, key)
        if key in stored and all((folder / name).is_file() for name in TABLES):
            for name in TABLES:  # hard links: the content stays this run's if the study is rerun (link_file)
                link_file(folder / name, staging / f"{prefix}{name}")
                data.append(f"{prefix}{name}")
        else:
            atomic_write(staging / f"{prefix}episodes.csv", partial(write_episode_rows, study=None, results=needed[key]))
            atomic_write(staging / f"{prefix}runs.csv", partial(write_run_rows, results=needed[key]))
            data += [f"{prefix}{name}" for name in TABLES]
    write_report(staging / "report.md", experiment, records, figures, runs, seed, data=data,
                 details=experiment.details(needed) if experiment.details else "")
    _swap_in(staging, out_dir)
    return records, [out_dir / fig.relative_to(staging) for fig in figures]


def _swap_in(staging: Path, target: Path) -> None:
    """Replace the folder ``target`` by ``staging`` (two renames; the old one is kept aside until the second)."""
    old = target.parent / f".{target.name}.old"
    shutil.rmtree(old, ignore_errors=True)
    if target.exists():
        os.replace(target, old)
    os.replace(staging, target)
    shutil.rmtree(old, ignore_errors=True)


def mean_std(values) -> tuple[float, float]:
    """Mean and (population) standard deviation across runs."""
    values = np.asarray(values, dtype=np.float64)
    return float(values.mean()), float(values.std())


def trained_agent(spec, state, run: int, features, n_actions: int):
    """An :class:`~amrls.ensemble.AMRLSAgent` holding run ``run``'s learned state (``run_control(...,
    keep_state=True).state``): its W, ρ, weights, weight memory and random stream (so greedy ties break as that run's
    would). ``features`` is the run's :class:`~amrls.features.FeatureMap`."""
    from amrls.ensemble import AMRLSAgent

    agent = AMRLSAgent(spec, features.n_features, n_actions, featurize=features.encode, n_active=features.n_active)
    for name in ("W", "rho", "weights", "weight_memory", "rng"):
        value = getattr(state, name)[run]
        # W of a batch whose runs had maps of different sizes is as wide as the largest; the rest is unused
        getattr(agent.state, name)[0] = value[..., :features.n_features] if name == "W" else value
    return agent
