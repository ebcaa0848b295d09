"""Every reproducible table and figure, by id (``amrls list``)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

import numpy as np

from amrls.experiments import (altitude, cartpole, garl, hybrid, league, league_open, maze, mountain_car, pitch, pursuit,
                               store)
from amrls.experiments.base import Experiment, Record, Study, write_outputs
from amrls.experiments.chunks import ChunkReport, LocalBackend, chunk_store_for, make_backend
from amrls.experiments.plotting import figure_options

# One module per dissertation section; each exports EXPERIMENTS and STUDIES. A new section is one more entry here.
SECTIONS = (maze, pursuit, cartpole, mountain_car, pitch, garl, altitude, hybrid, league, league_open)

EXPERIMENTS: dict[str, Experiment] = {exp.id: exp for section in SECTIONS for exp in section.EXPERIMENTS}
STUDIES: dict[str, Study] = {key: study for section in SECTIONS for key, study in section.STUDIES.items()}
# Conditions per study, for progress bars: a study of R runs reports STUDY_SIZES[key] · R runs done.
STUDY_SIZES: dict[str, int] = {key: study.size for key, study in STUDIES.items()}


def resolve_ids(ids: list[str]) -> list[str]:
    """Check experiment ids (``all`` means every one); an unknown id is a ``ValueError`` naming the known ones."""
    if not ids:
        raise ValueError("name at least one experiment id (see `amrls list`)")
    if "all" in ids:  # every table and figure of the dissertation (not the league: `reproduce league`)
        return [i for i, exp in EXPERIMENTS.items() if exp.in_all]
    unknown = [i for i in ids if i not in EXPERIMENTS]
    if unknown:
        raise ValueError(f"unknown experiment {', '.join(unknown)}; known: {', '.join(EXPERIMENTS)}")
    return list(dict.fromkeys(ids))


def check_requirements(ids: list[str], backend=None) -> None:
    """Before anything runs: every optional module that the studies of ``ids`` (and ``backend``) import is installed,
    else one :class:`~amrls.utils.extras.MissingExtra` line naming the ``pip install`` that adds it."""
    from amrls.utils.extras import check_available

    for exp_id in ids:
        for key in EXPERIMENTS[exp_id].studies:
            check_available(STUDIES[key].requires, exp_id)
    if backend == "ray":
        check_available(("ray",), "--backend ray")


def studies_for(ids: list[str]) -> list[str]:
    """The studies the experiments need, each once, in first-needed order."""
    return list(dict.fromkeys(key for i in ids for key in EXPERIMENTS[i].studies))


def run_study(study: Study, *, runs: int, seed: int, jobs: int | None, out: Path | None = None, fresh: bool = False,
              progress: Callable[[int], None] | None = None, backend=None, chunk: int | None = None
              ) -> tuple[dict, str]:
    """``(records, status)`` of ``runs`` runs of ``study``: loaded from ``out/studies/KEY/`` when stored there under
    the same key (:func:`amrls.experiments.store.study_key`) and ``fresh`` is false, else run and stored at once.

    The runs are computed in chunks of ``chunk`` runs (default :func:`~amrls.experiments.chunks.default_chunk`) on
    ``backend`` (``None``/``"local"``: this process; ``"ray"`` or a
    :class:`~amrls.experiments.chunks.RayBackend`: a Ray cluster), each chunk saved under
    ``out/studies/KEY/chunks/`` as it completes, so an interrupted study resumes from its finished chunks
    (:mod:`amrls.experiments.chunks`; a chunk folder of other arguments or code is refused).
    ``status`` is ``"reused"``, ``"ran"``, ``"ran (K of N chunks resumed from the store)"``, or
    ``"ran, not stored: WHY"`` (conditions or records that :mod:`~amrls.experiments.store` cannot
    describe); ``out=None`` neither reads nor writes. A reused study reports all its runs to ``progress`` at once.
    """
    key = None
    if out is not None:
        try:
            key = store.study_key(study.key, study.conditions(), runs=runs, seed=seed)
        except store.Unstorable as exc:
            why = str(exc)
    if key is not None and not fresh:
        results = store.load_study(out, key)
        if results is not None:
            if progress:
                progress(study.size * runs)
            return results, "reused"
    chunks = None if key is None else chunk_store_for(store.study_dir(out, study.key), key, fresh=fresh)
    report = ChunkReport()
    # Only the options that differ from the defaults, so that a Study whose run() is replaced still fits.
    options = {name: value for name, value in (("chunk", chunk), ("backend", backend), ("store", chunks))
               if value is not None}
    if chunks is not None:
        options["report"] = report
    results = study.run(runs, seed, jobs, progress, **options)
    if key is None:
        return results, "ran" if out is None else f"ran, not stored: {why}"
    try:
        store.save_study(out, key, results)
    except store.Unstorable as exc:
        return results, f"ran, not stored: {exc}"
    chunks.remove()  # the whole study is stored: its chunks are not needed any more
    return results, f"ran ({report.resumed} of {report.total} chunks resumed from the store)" if report.resumed else "ran"


def reproduce(ids: list[str], *, runs: int | None = None, seed: int = 0, jobs: int | None = None,
              out: Path = Path("results"), progress: Callable[[str, int], None] | None = None,
              fresh: bool = False, figure_format: str | None = None, dpi: int | None = None,
              on_study: Callable[[str, str, float], None] | None = None,
              on_experiment: Callable[[str, list[Record], list[Path]], None] | None = None,
              backend=None, address: str | None = None, chunk: int | None = None,
              ) -> dict[str, tuple[list[Record], list[Path]]]:
    """Run the studies behind ``ids`` once each and write every experiment's outputs under ``out/ID/``.

    Each study is stored under ``out/studies/KEY/`` as soon as it finishes (and reused by the next call with
    the same arguments unless ``fresh``: :func:`run_study`), and each experiment's outputs are written as
    soon as its last study is done, so an interruption keeps everything finished before it.
    ``progress(study_key, n_runs_done)`` is called as runs finish, ``on_study(study_key, status, seconds)``
    after each study, ``on_experiment(id, records, figures)`` after each experiment's outputs.
    ``figure_format`` (png, pdf, svg) and ``dpi`` go to :func:`~amrls.experiments.base.write_outputs`.
    ``backend`` (``"local"``, the default, or ``"ray"``), ``address`` (a Ray cluster: ``auto`` or
    ``HOST:PORT``; none starts a local instance) and ``chunk`` (runs per chunk) go to :func:`run_study`;
    the records do not depend on them (:mod:`amrls.experiments.chunks`).
    """
    ids = resolve_ids(ids)
    check_requirements(ids, backend)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"--seed must be a whole number ≥ 0, got {seed!r}")  # before any study starts
    if runs is not None and runs < 1:
        raise ValueError(f"--runs must be ≥ 1, got {runs}")
    with figure_options(figure_format, dpi):  # a bad format or dpi fails here, before any run
        pass
    if chunk is not None and chunk < 1:
        raise ValueError(f"--chunk must be ≥ 1, got {chunk}")
    backend = make_backend(backend, address, jobs)
    backend = None if isinstance(backend, LocalBackend) else backend  # None: run_study's own default
    results, stored, written = {}, set(), {}

    def write_ready():  # every experiment whose studies are all done (one of no study at once)
        for exp_id in ids:
            if exp_id not in written and all(k in results for k in EXPERIMENTS[exp_id].studies):
                n_runs = runs or max((STUDIES[k].default_runs for k in EXPERIMENTS[exp_id].studies), default=1)
                written[exp_id] = write_outputs(Path(out) / exp_id, EXPERIMENTS[exp_id], results, n_runs, seed,
                                                stored=stored, figure_format=figure_format, dpi=dpi)
                if on_experiment:
                    on_experiment(exp_id, *written[exp_id])

    write_ready()
    for key in studies_for(ids):
        study = STUDIES[key]
        started = time.perf_counter()
        results[key], status = run_study(study, runs=runs or study.default_runs, seed=seed, jobs=jobs, out=Path(out),
                                         fresh=fresh, progress=(lambda n, key=key: progress(key, n)) if progress else None,
                                         backend=backend, chunk=chunk)
        if not status.startswith("ran, not stored"):
            stored.add(key)
        if on_study:
            on_study(key, status, time.perf_counter() - started)
        write_ready()
    return {exp_id: written[exp_id] for exp_id in ids}


__all__ = ["EXPERIMENTS", "STUDIES", "Experiment", "Record", "reproduce", "resolve_ids", "run_study", "studies_for"]
