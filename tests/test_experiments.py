"""Tests of the experiment registry and ``reproduce`` (dissertation §5.1: Tables 5.1-5.3, Figures 5.2-5.4)."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from amrls.experiments import EXPERIMENTS, SECTIONS, STUDIES, STUDY_SIZES, reproduce, resolve_ids, studies_for
from amrls.experiments import maze as maze_section
from amrls.experiments.base import RUN_CHUNK, condition_stream, run_conditions
from amrls.runner.control import run_maze

ALL_IDS = ["table-5.1", "table-5.2", "table-5.3", "figure-5.2", "figure-5.3", "figure-5.4"]
EPISODES = {"maze-lambda": 100, "maze-noise": 100, "maze-algorithms": 300}
HEADER = ["condition", "run", "episode", "steps", "return", "success"]  # one file per study; CPU seconds in runs.csv
FIGURES = {
    "figure-5.2": ["figure-5.2a.png", "figure-5.2b.png"],
    "figure-5.3": ["figure-5.3.png"],
    "figure-5.4": ["figure-5.4a.png", "figure-5.4b.png"],
}

# The dissertation's numbers, transcribed independently from /work/shared/dissertation.txt (§5.1.2).
PAPER = {
    "table-5.1": {("WBC", "AMRLS"): (21.9, 2.9), ("WBC", "λ=0.01"): (36.2, 12.1), ("WBC", "λ=0.5"): (25.9, 3.7),
                  ("WBC", "λ=0.8"): (41.0, 13.6), ("WMV", "AMRLS"): (24.6, 1.8), ("WMV", "λ=0.01"): (35.9, 12.6),
                  ("WMV", "λ=0.5"): (27.6, 5.9), ("WMV", "λ=0.8"): (46.4, 9.0)},
    "table-5.2": {("WBC", "AMRLS"): (96, 3.14), ("WBC", "λ=0.01"): (78, 9.44), ("WBC", "λ=0.5"): (92, 3.21),
                  ("WBC", "λ=0.8"): (64, 6.03), ("WMV", "AMRLS"): (95, 2.51), ("WMV", "λ=0.01"): (76, 8.15),
                  ("WMV", "λ=0.5"): (91, 3.18), ("WMV", "λ=0.8"): (62, 5.98)},
    "table-5.3": {("Steps (whole period)", "AMRLS"): (29.4, 7.7), ("Steps (whole period)", "AC(λ)"): (80.2, 14.2),
                  ("Steps (whole period)", "Q(λ)"): (43.8, 14.7), ("Steps (whole period)", "SARSA(λ)"): (39.6, 14.0),
                  ("Steps (stable)", "AMRLS"): (21.4, 0.024), ("Steps (stable)", "AC(λ)"): (20.8, 0.088),
                  ("Steps (stable)", "Q(λ)"): (24.2, 0.0), ("Steps (stable)", "SARSA(λ)"): (21.7, 0.0),
                  ("CPU time (s)", "AMRLS"): (1.9, 0.25), ("CPU time (s)", "AC(λ)"): (1.7, 1.64),
                  ("CPU time (s)", "Q(λ)"): (1.1, 0.14), ("CPU time (s)", "SARSA(λ)"): (0.85, 0.10)},
}


def read_csv(path: Path) -> list[list[str]]:
    with path.open(newline="") as handle:
        return list(csv.reader(handle))


def count_calls(monkeypatch, keys):
    """Wrap ``STUDIES[key].run`` so that each call is counted; returns the counter."""
    calls = {key: 0 for key in keys}
    for key in keys:
        original = STUDIES[key].run

        def wrapped(*args, _key=key, _original=original, **kwargs):
            calls[_key] += 1
            return _original(*args, **kwargs)

        monkeypatch.setattr(STUDIES[key], "run", wrapped)
    return calls


# --------------------------------------------------------------------------- registry


def test_registry_has_every_maze_experiment():
    assert set(ALL_IDS) <= set(EXPERIMENTS)
    for exp_id, exp in EXPERIMENTS.items():
        assert exp.id == exp_id
        assert all(key in STUDIES for key in exp.studies)  # none: a designed controller (figure-5.21)
        assert (exp.figures is not None) == exp_id.startswith("figure")
    assert set(STUDY_SIZES) == set(STUDIES)


def test_resolve_ids():
    # the leagues and garl-settings (not tables of the dissertation) run on their own
    assert resolve_ids(["all"]) == [i for i in EXPERIMENTS if i not in ("league", "league-open", "garl-settings")]
    assert set(ALL_IDS) <= set(resolve_ids(["all"]))
    assert resolve_ids(["table-5.2", "table-5.1", "table-5.2"]) == ["table-5.2", "table-5.1"]
    with pytest.raises(ValueError) as info:
        resolve_ids(["nope"])
    message = str(info.value)
    assert "nope" in message
    for exp_id in ALL_IDS:
        assert exp_id in message
    with pytest.raises(ValueError):
        resolve_ids([])


def test_studies_for_lists_each_study_once():
    assert studies_for(["table-5.1", "table-5.2", "figure-5.2"]) == ["maze-lambda"]
    assert studies_for(ALL_IDS) == ["maze-lambda", "maze-algorithms", "maze-noise"]


def test_reproduce_rejects_bad_arguments(tmp_path):
    with pytest.raises(ValueError):
        reproduce(["table-5.1"], runs=0, out=tmp_path)
    with pytest.raises(ValueError, match="table-5.1"):
        reproduce(["table-9.9"], runs=2, out=tmp_path)
    assert not any(tmp_path.iterdir())


# --------------------------------------------------------------------------- run_conditions and streams


def test_study_sizes_are_the_declared_conditions():
    for key, study in STUDIES.items():
        assert study.key == key
        assert STUDY_SIZES[key] == study.size == len(study.conditions()) > 0
    assert STUDY_SIZES["maze-lambda"] == 2 * len(maze_section.lambda_conditions("wbc")) == 8
    # every section's studies are registered, none shadowed by another section's key
    assert sum(len(section.STUDIES) for section in SECTIONS) == len(STUDIES)


def test_no_two_conditions_anywhere_share_a_stream():
    streams = {(key, label): condition_stream(key, label) for key, study in STUDIES.items()
               for label in study.conditions()}
    assert len(streams) == sum(STUDY_SIZES.values())
    assert len(set(streams.values())) == len(streams)
    assert all(0 <= s < 2**64 for s in streams.values())


def test_condition_stream_is_a_stable_hash():
    """The same in every process and release (Python's salted ``hash`` would not be): the published runs depend on it."""
    assert condition_stream("maze-lambda", "WBC AMRLS") == 14359857503464987782
    assert condition_stream("maze-lambda", "WBC AMRLS") != condition_stream("maze-noise", "WBC AMRLS")
    assert condition_stream("a b", "c") != condition_stream("a", "b c")


def _noise_conditions():
    return STUDIES["maze-noise"].conditions()


def test_run_conditions_chunks_and_reports_progress():
    conditions = _noise_conditions()
    progress = []
    chunked = run_conditions("maze-noise", conditions, runs=5, seed=3, jobs=1, progress=progress.append, chunk=2)
    whole = run_conditions("maze-noise", conditions, runs=5, seed=3, jobs=2, chunk=5)
    assert progress == [2, 2, 1] * len(conditions)
    assert list(chunked) == list(conditions)
    for label in conditions:
        assert np.array_equal(chunked[label].run_index, np.arange(5))
        assert np.array_equal(chunked[label].steps, whole[label].steps)
        assert np.array_equal(chunked[label].greedy_steps, whole[label].greedy_steps)
    with pytest.raises(ValueError):
        run_conditions("maze-noise", conditions, runs=0, seed=3, jobs=1)


@dataclass
class _Runs:
    run_index: np.ndarray
    stream: int


def test_run_conditions_calls_each_batch_in_chunks_of_run_chunk():
    calls = []

    def batch(*, runs, seed, stream, first_run, jobs):
        calls.append((runs, seed, stream, first_run, jobs))
        return _Runs(np.arange(first_run, first_run + runs), stream)

    results = run_conditions("study", {"b": batch, "a": batch}, runs=2 * RUN_CHUNK + 1, seed=8, jobs=3)
    assert list(results) == ["b", "a"]
    for label in ("b", "a"):
        assert np.array_equal(results[label].run_index, np.arange(2 * RUN_CHUNK + 1))
        assert results[label].stream == condition_stream("study", label)
    assert calls == [(n, 8, condition_stream("study", label), first, 3) for label in ("b", "a")
                     for n, first in ((RUN_CHUNK, 0), (RUN_CHUNK, RUN_CHUNK), (1, 2 * RUN_CHUNK))]


def test_the_local_default_chunk_gives_every_thread_a_run(monkeypatch):
    """Chunks of RUN_CHUNK, or of the threads a local chunk runs on when there are more (a compiled loop spreads
    one chunk's runs over them); on Ray, whose workers take chunks side by side, RUN_CHUNK."""
    import numba

    from amrls.experiments.chunks import LocalBackend, RayBackend, default_chunk

    monkeypatch.setattr(numba.config, "NUMBA_NUM_THREADS", 32)
    assert default_chunk(LocalBackend(), None) == 32
    assert default_chunk(LocalBackend(), 4) == RUN_CHUNK
    assert default_chunk(LocalBackend(), 64) == 32  # jobs beyond the cores run on the cores
    assert default_chunk(RayBackend.__new__(RayBackend), None) == RUN_CHUNK
    calls = []

    def batch(*, runs, seed, stream, first_run, jobs):
        calls.append((first_run, runs))
        return _Runs(np.arange(first_run, first_run + runs), stream)

    results = run_conditions("study", {"a": batch}, runs=40, seed=8, jobs=None)
    assert calls == [(0, 32), (32, 8)] and np.array_equal(results["a"].run_index, np.arange(40))


def test_a_conditions_runs_depend_only_on_its_study_and_label():
    """Dropping or reordering the other conditions changes nothing; the stream is the (study, label) hash."""
    conditions = _noise_conditions()
    labels = list(conditions)
    together = run_conditions("maze-noise", conditions, runs=3, seed=3, jobs=1)
    reordered = run_conditions("maze-noise", {label: conditions[label] for label in reversed(labels)},
                               runs=3, seed=3, jobs=1)
    alone = run_conditions("maze-noise", {labels[2]: conditions[labels[2]]}, runs=3, seed=3, jobs=1)
    assert list(reordered) == labels[::-1]
    for label in labels:
        assert np.array_equal(together[label].steps, reordered[label].steps)
    assert np.array_equal(alone[labels[2]].steps, together[labels[2]].steps)
    # ... and is the runner's own run under that stream: a study can be resumed from any run
    spec = maze_section.lambda_conditions("wmv")[labels[2].removeprefix("WMV ")]
    third = run_maze(spec, maze_section.maze(), runs=1, episodes=100, noise=maze_section.NOISE, seed=3,
                     stream=condition_stream("maze-noise", labels[2]), first_run=2)
    assert np.array_equal(third.steps[0], together[labels[2]].steps[2])


def test_the_same_condition_under_two_labels_or_studies_draws_other_runs():
    batch = _noise_conditions()["WMV λ=0.01"]
    twice = run_conditions("maze-noise", {"one": batch, "two": batch}, runs=3, seed=3, jobs=1)
    elsewhere = run_conditions("maze-other", {"one": batch}, runs=3, seed=3, jobs=1)
    assert not np.array_equal(twice["one"].steps, twice["two"].steps)
    assert not np.array_equal(twice["one"].steps, elsewhere["one"].steps)


# --------------------------------------------------------------------------- tables 5.1 and 5.2


@pytest.fixture(scope="module")
def tables(tmp_path_factory):
    """``reproduce(["table-5.1", "table-5.2"], runs=3)``, counting study runs and progress."""
    out = tmp_path_factory.mktemp("tables")
    progress = []
    with pytest.MonkeyPatch.context() as mp:
        calls = count_calls(mp, list(STUDIES))
        written = reproduce(["table-5.1", "table-5.2"], runs=3, seed=0, out=out,
                            progress=lambda key, n: progress.append((key, n)))
    return out, written, calls, progress


def test_tables_write_both_directories(tables):
    out, written, _, _ = tables
    assert set(written) == {"table-5.1", "table-5.2"}
    for exp_id in written:
        for name in ("summary.json", "report.md", "episodes.csv"):
            assert (out / exp_id / name).is_file() and (out / exp_id / name).stat().st_size > 0
    assert sorted(p.name for p in out.iterdir()) == ["studies", "table-5.1", "table-5.2"]
    assert sorted(p.name for p in (out / "studies").iterdir()) == ["maze-lambda"]  # the one study they share


def test_shared_study_runs_once(tables):
    _, _, calls, progress = tables
    assert {k: v for k, v in calls.items() if k.startswith("maze-")} == {"maze-lambda": 1, "maze-noise": 0,
                                                                         "maze-algorithms": 0}
    assert not any(v for k, v in calls.items() if not k.startswith("maze-"))
    assert {key for key, _ in progress} == {"maze-lambda"}
    assert sum(n for _, n in progress) == 3 * STUDY_SIZES["maze-lambda"]


@pytest.mark.parametrize("exp_id", ["table-5.1", "table-5.2"])
def test_table_records_carry_the_paper_numbers(tables, exp_id):
    out, written, _, _ = tables
    records, figures = written[exp_id]
    assert figures == []
    assert {(r.row, r.column) for r in records} == set(PAPER[exp_id])
    for rec in records:
        assert rec.experiment == exp_id
        assert (rec.paper, rec.paper_std) == pytest.approx(PAPER[exp_id][rec.row, rec.column])
        assert math.isfinite(rec.mean) and math.isfinite(rec.std) and rec.std >= 0
        assert rec.runs == 3
    summary = json.loads((out / exp_id / "summary.json").read_text())
    assert summary == [r.to_dict() for r in records]


def test_table_5_1_paper_cell(tables):
    records, _ = tables[1]["table-5.1"]
    cell = next(r for r in records if (r.row, r.column) == ("WBC", "AMRLS"))
    assert cell.paper == 21.9 and cell.paper_std == 2.9
    assert 20 <= cell.mean <= 30  # steps after convergence can never beat the 20-step shortest path


def test_table_5_1_means_match_the_episode_records(tables):
    """Each cell is the mean over runs of a run's mean steps in episodes 91-100, from the same episodes.csv."""
    out, written, _, _ = tables
    rows = read_csv(out / "table-5.1" / "episodes.csv")[1:]
    for rec in written["table-5.1"][0]:
        condition = f"{rec.row} {rec.column}"
        steps = np.zeros((3, 100))
        for cond, run, episode, s, *_ in rows:
            if cond == condition:
                steps[int(run), int(episode) - 1] = int(s)
        per_run = steps[:, 90:].mean(axis=1)
        assert rec.mean == pytest.approx(per_run.mean())
        assert rec.std == pytest.approx(per_run.std())


def test_table_5_2_rates_are_shares_of_runs(tables):
    for rec in tables[1]["table-5.2"][0]:
        assert any(rec.mean == pytest.approx(100 * k / 3) for k in range(4))
        p = rec.mean / 100
        assert rec.std == pytest.approx(100 * math.sqrt(p * (1 - p) / 3))


@pytest.mark.parametrize("exp_id", ["table-5.1", "table-5.2"])
def test_episodes_csv(tables, exp_id):
    out = tables[0]
    rows = read_csv(out / exp_id / "episodes.csv")
    assert rows[0] == HEADER
    body = rows[1:]
    assert len(body) == 3 * 100 * STUDY_SIZES["maze-lambda"]
    assert len({r[0] for r in body}) == STUDY_SIZES["maze-lambda"]
    assert {int(r[1]) for r in body} == {0, 1, 2}
    assert {int(r[2]) for r in body} == set(range(1, 101))
    for r in body[:200]:
        assert int(r[3]) >= 20
        assert float(r[4]) == -int(r[3])
        assert r[5] == "True"
    runs = read_csv(out / exp_id / "runs.csv")  # each run's CPU time, once
    assert runs[0] == ["condition", "run", "cpu_seconds"] and len(runs) - 1 == 3 * STUDY_SIZES["maze-lambda"]
    assert all(float(r[2]) > 0 for r in runs[1:])


@pytest.mark.parametrize("exp_id", ["table-5.1", "table-5.2"])
def test_report_has_measured_and_paper_columns(tables, exp_id):
    out, written, _, _ = tables
    report = (out / exp_id / "report.md").read_text()
    assert report.startswith(f"# {exp_id}:")
    assert "measured mean" in report and "paper mean" in report and "paper std" in report
    assert "3 runs, seed 0" in report
    for rec in written[exp_id][0]:
        line = next(line for line in report.splitlines() if line.startswith(f"| {rec.row} | {rec.column} |"))
        assert f"{rec.mean:.4g}" in line
        assert f"{rec.paper:.4g}" in line
    if exp_id == "table-5.1":
        assert "| WBC | AMRLS |" in report and "21.9" in report


# --------------------------------------------------------------------------- all experiments


@pytest.fixture(scope="module")
def everything(tmp_path_factory):
    """Every maze experiment at 2 runs, twice with the same seed (the other sections have their own tests)."""
    outs = []
    for name in ("a", "b"):
        out = tmp_path_factory.mktemp(f"all-{name}")
        with pytest.MonkeyPatch.context() as mp:
            calls = count_calls(mp, list(STUDIES))
            written = reproduce(ALL_IDS, runs=2, seed=0, out=out)
        outs.append((out, written, calls))
    return outs


def test_all_runs_each_study_once(everything):
    for _, written, calls in everything:
        assert set(written) == set(ALL_IDS)
        assert calls == {key: int(key.startswith("maze-")) for key in STUDIES}


@pytest.mark.parametrize("exp_id", ALL_IDS)
def test_every_experiment_writes_its_outputs(everything, exp_id):
    out, written, _ = everything[0]
    records, figures = written[exp_id]
    assert records
    for rec in records:
        assert rec.runs == 2
        assert math.isfinite(rec.mean) and math.isfinite(rec.std)
    assert {f.name for f in figures} == set(FIGURES.get(exp_id, []))
    for name in FIGURES.get(exp_id, []):
        png = out / exp_id / name
        assert png.is_file() and png.stat().st_size > 1000
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"({name})" in (out / exp_id / "report.md").read_text()
    rows = read_csv(out / exp_id / "episodes.csv")
    assert rows[0] == HEADER
    expected = sum(2 * EPISODES[key] * STUDY_SIZES[key] for key in EXPERIMENTS[exp_id].studies)
    assert len(rows) - 1 == expected


def test_table_5_3_records(everything):
    records, _ = everything[0][1]["table-5.3"]
    assert {(r.row, r.column) for r in records} == set(PAPER["table-5.3"])
    for rec in records:
        assert (rec.paper, rec.paper_std) == pytest.approx(PAPER["table-5.3"][rec.row, rec.column])
        if rec.row.startswith("Steps"):
            assert rec.mean >= 20
        else:
            assert 0 < rec.mean < 60


def test_figure_records_are_window_means(everything):
    written = everything[0][1]
    windows = {"figure-5.2": {"episodes 1-10", "episodes 11-50", "episodes 91-100"},
               "figure-5.3": {"episodes 31-40", "episodes 41-60", "episodes 61-70", "episodes 91-100"},
               "figure-5.4": {"episodes 1-20", "episodes 21-200", "episodes 201-300"}}
    for exp_id, expected in windows.items():
        records, _ = written[exp_id]
        assert {r.column for r in records} == expected
        assert all(r.paper is None for r in records)
    early = {r.row: r.mean for r in written["figure-5.2"][0] if r.column == "episodes 1-10"}
    late = {r.row: r.mean for r in written["figure-5.2"][0] if r.column == "episodes 91-100"}
    assert all(early[k] > 2 * late[k] for k in early)


def _without_cpu(summary: list[dict]) -> list[dict]:
    return [r for r in summary if not r["metric"].startswith("CPU")]


@pytest.mark.parametrize("exp_id", ALL_IDS)
def test_same_seed_gives_identical_summaries(everything, exp_id):
    (a, _, _), (b, _, _) = everything
    sa = json.loads((a / exp_id / "summary.json").read_text())
    sb = json.loads((b / exp_id / "summary.json").read_text())
    if exp_id == "table-5.3":
        # The CPU-time row is a measurement of this machine, not a function of the seed.
        assert _without_cpu(sa) == _without_cpu(sb)
        assert len(_without_cpu(sa)) == len(sa) - 4
    else:
        assert (a / exp_id / "summary.json").read_bytes() == (b / exp_id / "summary.json").read_bytes()
    # episodes.csv too (the CPU seconds, a measurement, are in runs.csv).
    ra = read_csv(a / exp_id / "episodes.csv")
    rb = read_csv(b / exp_id / "episodes.csv")
    assert ra == rb


def test_different_seed_changes_the_summary(tmp_path, everything):
    out_a = everything[0][0]
    reproduce(["table-5.1"], runs=2, seed=1, out=tmp_path)
    assert (tmp_path / "table-5.1" / "summary.json").read_text() != (out_a / "table-5.1" / "summary.json").read_text()
