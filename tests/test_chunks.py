"""Chunks of runs (``amrls.experiments.chunks``): bit-identical however a study is split, stored as they land,
resumed after a kill -9 with only the missing chunks computed, refused when written under another key."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import subprocess
import sys
from functools import partial
from pathlib import Path

import numpy as np
import pytest

from amrls import EnsembleSpec, ExplorationSpec, LearnerSpec
from amrls.envs.maze import load_maze
from amrls.experiments import reproduce, run_study, store
from amrls.experiments import garl as garl_section
from amrls.experiments.base import Study, run_conditions
from amrls.experiments.chunks import ChunkFailed, ChunkReport, ChunkStore, plan_chunks
from amrls.features.maps import FeatureMap
from amrls.runner.control import run_control
from amrls.runner.control import run_maze
from amrls.runner.pursuit import run_pursuit, run_random_pursuit

ROOT = Path(__file__).resolve().parents[1]
SPEC = EnsembleSpec((LearnerSpec("sarsa_lambda", alpha=0.5, lam=0.5), LearnerSpec("q_lambda", alpha=0.5, lam=0.8)),
                    rule="wbc", exploration=ExplorationSpec(start=0.1, rate=0.95, schedule="exponential"))


def assert_same_records(a: dict, b: dict):
    """Every field equal bit for bit, except ``cpu_seconds`` (a measurement)."""
    assert list(a) == list(b)
    for label in a:
        assert type(a[label]) is type(b[label])
        for f in dataclasses.fields(a[label]):
            x, y = getattr(a[label], f.name), getattr(b[label], f.name)
            if f.name == "cpu_seconds":
                assert x.shape == y.shape
            elif isinstance(x, np.ndarray):
                assert x.dtype == y.dtype and np.array_equal(x, y), f"{label}.{f.name}"
            else:
                assert x == y, f"{label}.{f.name}"


def conditions_of(kind: str) -> dict:
    maze = load_maze("amrls10x10")
    if kind == "maze":
        return {"a": partial(run_maze, SPEC, maze, episodes=6), "noisy": partial(run_maze, SPEC, maze, episodes=6,
                                                                                 noise=(1, 2))}
    if kind == "control":
        one = EnsembleSpec((LearnerSpec("q_lambda", alpha=0.1, lam=0.7),), rule="wmv")
        return {"cartpole": partial(run_control, one, "cartpole", FeatureMap.boxes(), max_episodes=6,
                                    episode_cap=300, success_steps=300)}
    if kind == "pursuit":
        pair = EnsembleSpec((LearnerSpec("q_lambda", alpha=0.5, lam=0.5),) * 2, rule="mv")
        return {"team": partial(run_pursuit, pair, episodes=2, max_steps=200),
                "random": partial(run_random_pursuit, episodes=2, max_steps=200)}
    return {"GARL LCBP": partial(garl_section.run_garl, "lcbp")}


@pytest.mark.parametrize("kind", ["maze", "control", "pursuit", "garl"])
def test_any_chunking_gives_the_records_of_one_call(kind, monkeypatch):
    """Runs 0-4 in one call, in chunks of 2 (the last of 1) and one by one: the same records, bit for bit."""
    if kind == "garl":  # a short search: the chunking, not GARL, is under test
        monkeypatch.setattr(garl_section, "BUDGET", 60)
        monkeypatch.setattr(garl_section, "TRAIN_STEPS", 100)
        monkeypatch.setattr(garl_section, "TEST_STEPS", 100)
    runs = 3 if kind == "garl" else 5
    whole = run_conditions("chunked", conditions_of(kind), runs=runs, seed=3, jobs=1, chunk=runs)
    for chunk in (2, 1):
        report = ChunkReport()
        parts = run_conditions("chunked", conditions_of(kind), runs=runs, seed=3, jobs=2, chunk=chunk, report=report)
        assert report.total == report.computed == len(whole) * -(-runs // chunk)
        assert_same_records(whole, parts)
    assert all(np.array_equal(r.run_index, np.arange(runs)) for r in whole.values())


def test_plan_chunks_covers_every_run_once():
    plan = plan_chunks("s", ["a", "b"], runs=7, chunk=3)
    assert [(c.label, c.first_run, c.n_runs) for c in plan] == [("a", 0, 3), ("a", 3, 3), ("a", 6, 1),
                                                                  ("b", 0, 3), ("b", 3, 3), ("b", 6, 1)]
    assert len({c.stream for c in plan if c.label == "a"}) == 1 and plan[0].stream != plan[3].stream
    with pytest.raises(ValueError, match="≥ 1"):
        plan_chunks("s", ["a"], runs=3, chunk=0)


def tiny_study(key="tiny", episodes=5):
    maze = load_maze("amrls10x10")
    return Study(key, "two tiny maze conditions",
                 lambda: {"a": partial(run_maze, SPEC, maze, episodes=episodes),
                          "b": partial(run_maze, SPEC, maze, episodes=episodes, noise=(1, 2))}, default_runs=4)


def test_the_store_resumes_from_the_chunks_there_and_computes_only_the_missing(tmp_path):
    study = tiny_study()
    key = store.study_key(study.key, study.conditions(), runs=4, seed=0)
    chunks = ChunkStore(store.study_dir(tmp_path, study.key) / "chunks", key)
    plan = plan_chunks(study.key, study.conditions(), runs=4, chunk=1)
    whole = study.run(4, 0, 1)
    # Three chunks "landed" before an interruption: a, runs 0-1 and b, run 3.
    from amrls.experiments.chunks import evaluate_chunk

    landed = [plan[0], plan[1], plan[7]]
    for c in landed:
        chunks.save(c, evaluate_chunk(c, study.conditions()[c.label], 0, 1))
    before = {c: chunks.path(c).stat().st_mtime_ns for c in landed}
    report, progress = ChunkReport(), []
    resumed = study.run(4, 0, 1, progress.append, chunk=1, store=chunks, report=report)
    assert (report.total, report.resumed, report.computed) == (8, 3, 5)
    assert sum(progress) == 8
    assert_same_records(whole, resumed)
    assert all(chunks.path(c).stat().st_mtime_ns == t for c, t in before.items())  # not rewritten
    assert len(list(chunks.folder.glob("*.npz"))) == 8
    # Through run_study: the whole study is stored and its chunk folder removed.
    results, status = run_study(study, runs=4, seed=0, jobs=1, out=tmp_path, chunk=1)
    assert status == "ran (8 of 8 chunks resumed from the store)"
    assert_same_records(whole, results)
    assert not chunks.folder.exists() and (store.study_dir(tmp_path, "tiny") / "study.json").is_file()


def test_a_damaged_chunk_is_computed_again(tmp_path):
    study = tiny_study()
    key = store.study_key(study.key, study.conditions(), runs=2, seed=0)
    chunks = ChunkStore(tmp_path / "chunks", key)
    study.run(2, 0, 1, chunk=1, store=chunks)
    victim = plan_chunks(study.key, ["a"], runs=2, chunk=1)[1]
    chunks.path(victim).write_bytes(b"half a file")
    report = ChunkReport()
    with pytest.warns(store.StoreWarning, match="unreadable"):
        study.run(2, 0, 1, chunk=1, store=chunks, report=report)
    assert (report.resumed, report.computed) == (3, 1)


def test_chunks_of_other_arguments_or_code_are_refused_with_one_line(tmp_path):
    study = tiny_study()
    key = store.study_key(study.key, study.conditions(), runs=2, seed=0)
    folder = tmp_path / "chunks"
    study.run(2, 0, 1, chunk=1, store=ChunkStore(folder, key))
    other_runs = store.study_key(study.key, study.conditions(), runs=3, seed=0)
    with pytest.raises(ValueError, match=r"holds chunks of other runs than this command's; .*--fresh") as caught:
        ChunkStore(folder, other_runs)
    assert "\n" not in str(caught.value)
    other_code = dict(key, code="0" * 64)
    with pytest.raises(ValueError, match="holds chunks of another code version"):
        ChunkStore(folder, other_code)
    other_settings = store.study_key(study.key, tiny_study(episodes=6).conditions(), runs=2, seed=0)
    with pytest.raises(ValueError, match="holds chunks of other conditions"):
        ChunkStore(folder, other_settings)
    fresh = ChunkStore(folder, other_runs, fresh=True)  # --fresh discards them
    assert not list(folder.glob("*.npz")) and fresh.load(plan_chunks("tiny", ["a"], 3, 1)[0]) is None


def _fails_at_run_3(*, runs, seed, stream, first_run, jobs):
    if first_run <= 3 < first_run + runs:
        raise FloatingPointError("value function became NaN")
    return run_maze(SPEC, load_maze("amrls10x10"), runs=runs, episodes=2, seed=seed, stream=stream,
                    first_run=first_run, jobs=jobs)


def test_a_failing_chunk_stops_with_one_line_naming_the_condition_and_run():
    conditions = {"fine": partial(run_maze, SPEC, load_maze("amrls10x10"), episodes=2), "broken": _fails_at_run_3}
    with pytest.raises(ChunkFailed) as caught:
        run_conditions("faulty", conditions, runs=6, seed=0, jobs=1, chunk=4)
    assert str(caught.value) == ("study faulty, condition 'broken', run 3 failed: FloatingPointError: value "
                                 "function became NaN")


# --------------------------------------------------------------------------- kill -9 of the driver

KILLER = """
import os, signal, sys
from amrls.experiments import chunks
from amrls.cli import main

# After the N-th chunk is saved, the driver kills itself with SIGKILL: nothing of Python's shutdown runs.
limit, saved = int(os.environ["KILL_AFTER_CHUNKS"]), [0]
original = chunks.ChunkStore.save
def save(self, chunk, records):
    path = original(self, chunk, records)
    saved[0] += 1
    if saved[0] == limit:
        os.kill(os.getpid(), signal.SIGKILL)
    return path
chunks.ChunkStore.save = save
sys.exit(main(sys.argv[1:]))
"""


def run_driver(args, kill_after=None):
    """``amrls ARGS`` in a subprocess (killed with SIGKILL after ``kill_after`` chunks); the finished process."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "AMRLS_QUIET": "1"}
    if kill_after:
        env["KILL_AFTER_CHUNKS"] = str(kill_after)
    return subprocess.run([sys.executable, "-c", KILLER if kill_after else "from amrls.cli import main; "
                           "import sys; sys.exit(main(sys.argv[1:]))", *args], env=env, capture_output=True,
                          text=True, timeout=600)


def resumed_count(stderr: str, study: str) -> tuple[int, int]:
    """``(resumed, total)`` chunks from ``reproduce``'s line for ``study``."""
    match = re.search(rf"ran \((\d+) of (\d+) chunks resumed from the store\) in [\d.]+ s \(study {study}\)", stderr)
    assert match, stderr
    return int(match[1]), int(match[2])


def assert_same_outputs(a: Path, b: Path, exp_ids, studies):
    for exp_id in exp_ids:
        assert json.loads((a / exp_id / "summary.json").read_text()) == json.loads((b / exp_id / "summary.json")
                                                                                  .read_text())
        assert (a / exp_id / "episodes.csv").read_bytes() == (b / exp_id / "episodes.csv").read_bytes()
    for key in studies:
        with np.load(store.study_dir(a, key) / "records.npz") as x, np.load(store.study_dir(b, key) / "records.npz") as y:
            assert sorted(x.files) == sorted(y.files)
            for name in x.files:
                if not name.endswith("/cpu_seconds"):
                    assert np.array_equal(x[name], y[name]), name


def test_a_killed_local_run_resumes_computing_only_the_missing_chunks(tmp_path):
    """kill -9 of `amrls reproduce` after 5 of 24 chunks; the same command again loads those 5 and computes 19;
    its outputs equal an uninterrupted run's."""
    args = ["reproduce", "table-5.1", "--runs", "3", "--chunk", "1", "--jobs", "1"]
    killed = run_driver([*args, "--out", str(tmp_path / "resumed")], kill_after=5)
    assert killed.returncode == -9, killed.stderr
    assert len(list((tmp_path / "resumed/studies/maze-lambda/chunks").glob("*.npz"))) == 5
    assert not (tmp_path / "resumed/table-5.1").exists()
    again = run_driver([*args, "--out", str(tmp_path / "resumed")])
    assert again.returncode == 0, again.stderr
    assert resumed_count(again.stderr, "maze-lambda") == (5, 24)
    assert not (tmp_path / "resumed/studies/maze-lambda/chunks").exists()
    reproduce(["table-5.1"], runs=3, seed=0, jobs=1, out=tmp_path / "whole")
    assert_same_outputs(tmp_path / "resumed", tmp_path / "whole", ["table-5.1"], ["maze-lambda"])


def test_backend_options_are_checked_in_one_line(capsys, monkeypatch, tmp_path):
    from amrls.cli import main

    assert main(["reproduce", "table-5.1", "--runs", "1", "--address", "auto", "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err == "amrls: error: --address needs --backend ray\n"
    monkeypatch.setitem(sys.modules, "ray", None)  # as if Ray were not installed
    assert main(["reproduce", "table-5.1", "--runs", "1", "--backend", "ray", "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err == ("amrls: error: --backend ray needs the optional package ray (distributed runs), "
                                       "not installed: pip install 'amrls[ray]'\n")
    assert not (tmp_path / "studies").exists()


def test_reproduce_refuses_an_interrupted_studys_chunks_of_other_runs(capsys, tmp_path):
    from amrls.cli import main
    from amrls.experiments import STUDIES
    from amrls.experiments.chunks import evaluate_chunk

    study = STUDIES["maze-lambda"]
    key = store.study_key(study.key, study.conditions(), runs=1, seed=0)  # an interrupted `--runs 1`
    chunks = ChunkStore(store.study_dir(tmp_path, study.key) / "chunks", key)
    first = plan_chunks(study.key, study.conditions(), runs=1, chunk=10)[0]
    chunks.save(first, evaluate_chunk(first, study.conditions()[first.label], 0, 1))
    assert main(["reproduce", "table-5.1", "--runs", "2", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("amrls: error: ") and err.count("\n") == 1
    assert "maze-lambda/chunks holds chunks of other runs than this command's" in err and "--fresh" in err
    assert main(["reproduce", "table-5.1", "--runs", "2", "--out", str(tmp_path), "--fresh", "-q"]) == 0
    assert not chunks.folder.exists()


# --------------------------------------------------------------------------- damaged or edited chunks (issue #27)


def _landed(tmp_path, runs=4, chunk=2):
    """A tiny study's chunk store with every chunk landed, as an interruption just before the study was stored."""
    study = tiny_study()
    key = store.study_key(study.key, study.conditions(), runs=runs, seed=0)
    chunks = ChunkStore(tmp_path / "chunks", key)
    study.run(runs, 0, 1, chunk=chunk, store=chunks)
    return study, key, chunks, plan_chunks(study.key, study.conditions(), runs=runs, chunk=chunk)


def _rewrite_chunk(path, change):
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    change(arrays)
    np.savez_compressed(path, **arrays)


def _edit_meta(path, change):
    def edit(arrays):
        meta = json.loads(str(arrays["meta"]))
        change(meta)
        arrays["meta"] = np.array(json.dumps(meta))
    _rewrite_chunk(path, edit)


def _flip(path):
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))


CHUNK_DAMAGE = {
    "runs cut to 1": (lambda p: _rewrite_chunk(p, lambda a: a.update({k: v[:1] for k, v in a.items() if k != "meta"})),
                      r"array \w+ is \(1[,)].*its manifest says \(2"),
    "runs doubled": (lambda p: _rewrite_chunk(p, lambda a: a.update(
        {k: np.concatenate([v, v]) for k, v in a.items() if k != "meta"})), r"its manifest says \(2"),
    "manifest and arrays cut alike": (lambda p: _edit_meta(p, lambda m: m["manifest"]["arrays"]["steps"].update(
        shape=[1, 5])), "holds 1 runs, not the 2 of its run range"),
    "steps set to 1": (lambda p: _rewrite_chunk(p, lambda a: a["a/steps"].fill(1)), "do not match their SHA-256"),
    "negative steps": (lambda p: _rewrite_chunk(p, lambda a: a.update({"a/steps": -a["a/steps"]})), "SHA-256"),
    "truncated": (lambda p: p.write_bytes(p.read_bytes()[:300]), "unreadable"),
    "0 bytes": (lambda p: p.write_bytes(b""), "unreadable"),
    "bit flipped": (_flip, ""),
    "another key": (lambda p: _edit_meta(p, lambda m: m.update(digest="0" * 64)), "another study key"),
    "another code": (lambda p: _edit_meta(p, lambda m: m.update(code="0" * 64)), "another code version"),
    "another run range": (lambda p: _edit_meta(p, lambda m: m.update(first_run=0)), "not those of its name"),
    "another record type": (lambda p: _edit_meta(p, lambda m: m.update(type="amrls.runner.control:ControlRecords")),
                            "SHA-256"),
    "no manifest (an older store)": (lambda p: _edit_meta(p, lambda m: m.pop("manifest")), "no manifest"),
    "meta not an object": (lambda p: _rewrite_chunk(p, lambda a: a.update(meta=np.array("[1]"))), "not a JSON object"),
    "meta a number array": (lambda p: _rewrite_chunk(p, lambda a: a.update(meta=np.zeros(3))), "not a short text"),
    "a bomb": (lambda p: _rewrite_chunk(p, lambda a: a.update({"a/steps": np.zeros((2, 100_000_000), np.int64)})),
               r"array steps is \(2, 100000000\) int64, its manifest says \(2, 5\)"),
}


@pytest.mark.parametrize("case", list(CHUNK_DAMAGE))
def test_a_damaged_or_edited_chunk_is_recomputed_with_one_warning(tmp_path, case):
    study, key, chunks, plan = _landed(tmp_path)
    whole = study.run(4, 0, 1)
    victim = plan[1]
    damage, message = CHUNK_DAMAGE[case]
    damage(chunks.path(victim))
    report = ChunkReport()
    with pytest.warns(store.StoreWarning, match=message) as caught:
        resumed = study.run(4, 0, 1, chunk=2, store=ChunkStore(chunks.folder, key), report=report)
    assert len(caught) == 1 and "\n" not in str(caught[0].message)
    assert str(chunks.path(victim)) in str(caught[0].message)
    assert (report.resumed, report.computed) == (3, 1)
    assert_same_records(whole, resumed)  # the damaged chunk was computed again, not used


def test_a_damaged_key_file_is_replaced_and_its_chunks_checked_one_by_one(tmp_path):
    study, key, chunks, _ = _landed(tmp_path)
    for text in ("{ half", "[1, 2]"):
        (chunks.folder / "key.json").write_text(text)
        report = ChunkReport()
        with pytest.warns(store.StoreWarning, match="key.json"):
            study.run(4, 0, 1, chunk=2, store=ChunkStore(chunks.folder, key), report=report)
        assert report.resumed == 4


SWEEP = """
task = "maze"
runs = 4
episodes = 5
[ensemble]
learners = [{algorithm = "sarsa_lambda", alpha = 0.5, lam = 0.5}]
[grid]
lam = [0.1, 0.9]
"""


def test_sweep_resumes_past_a_cut_or_empty_chunk_with_the_right_rows(tmp_path, capsys):
    """The issue's probe: an interrupted sweep whose chunk is cut to fewer runs, or emptied, is recomputed:
    exit 0 (not 'interrupted'), one warning per bad chunk, and sweep.csv has every spec x run once."""
    import csv

    from amrls.cli import main
    from amrls.experiments.sweep import parse_sweep, sweep_study
    from amrls.cli import _spec_from_dict
    import tomllib

    config = tmp_path / "s.toml"
    config.write_text(SWEEP)
    parsed = parse_sweep(tomllib.loads(SWEEP), name="s", max_runs=1000)
    sweep = sweep_study(parsed, _spec_from_dict)
    key = store.study_key(sweep.key, sweep.conditions(), runs=4, seed=0)
    chunks = ChunkStore(store.study_dir(tmp_path / "o", sweep.key) / "chunks", key)
    sweep.run(4, 0, 1, chunk=2, store=chunks)
    plan = plan_chunks(sweep.key, sweep.conditions(), runs=4, chunk=2)
    _rewrite_chunk(chunks.path(plan[0]), lambda a: a.update({k: v[:1] for k, v in a.items() if k != "meta"}))
    chunks.path(plan[3]).write_bytes(b"")
    code = main(["sweep", "--config", str(config), "--out", str(tmp_path / "o"), "--chunk", "2", "--jobs", "1"])
    err = capsys.readouterr().err
    assert code == 0, err
    warnings = [line for line in err.splitlines() if line.startswith("amrls: warning: ")]
    assert len(warnings) == 2 and all("computing it again" in w for w in warnings)
    with (tmp_path / "o" / "sweep-s" / "sweep.csv").open() as handle:
        table = list(csv.DictReader(handle))
    assert sorted((r["spec"], int(r["run"])) for r in table) == sorted(
        (f"lam={lam}", run) for lam in ("0.1", "0.9") for run in range(4))


# --------------------------------------------------------------------------- a Ray address that gives up (issue #27)


@pytest.mark.parametrize("address", ["127.0.0.1:99999", "127.0.0.1:0", "1.2.3.4", "host:port", ":6379", "a b:1"])
def test_a_malformed_ray_address_is_refused_before_ray_starts(address):
    from amrls.experiments.chunks import RayBackend

    with pytest.raises(ValueError, match=r"is not auto nor HOST:PORT with a port in 1\.\.65535"):
        RayBackend(address)


@pytest.mark.parametrize("address, why", [("127.0.0.1:1", "nothing answers on port 1"),
                                          ("256.1.1.1:6379", "does not resolve"),
                                          ("no-such-host.invalid:6379", "does not resolve")])
def test_an_unreachable_ray_address_is_one_line_naming_it_and_ray_start(capsys, tmp_path, address, why):
    pytest.importorskip("ray")
    from amrls.cli import main

    assert main(["reproduce", "table-5.1", "--runs", "1", "--backend", "ray", "--address", address,
                 "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"amrls: error: cannot join Ray at {address}: ")
    assert why in err and "ray start --head" in err


def test_fuzzed_chunk_bytes_are_used_only_when_whole(tmp_path):
    """Hypothesis: cut, flipped or overwritten bytes of a stored chunk are either refused with one warning and
    recomputed, or (a change the zip does not read, e.g. in its comment) give the very same records."""
    import warnings

    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    study, key, chunks, plan = _landed(tmp_path, runs=2, chunk=1)
    victim = plan[0]
    original = chunks.path(victim).read_bytes()
    expected = chunks.load(victim)
    size = len(original)

    @settings(max_examples=60, derandomize=True, deadline=None, database=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(st.one_of(st.tuples(st.just("cut"), st.integers(0, size - 1)),
                     st.tuples(st.just("flip"), st.integers(0, size - 1), st.integers(1, 255)),
                     st.tuples(st.just("write"), st.integers(0, size - 1), st.binary(min_size=1, max_size=64))))
    def check(damage):
        data = bytearray(original)
        if damage[0] == "cut":
            data = data[:damage[1]]
        elif damage[0] == "flip":
            data[damage[1]] ^= damage[2]
        else:
            data[damage[1]:damage[1] + len(damage[2])] = damage[2]
        chunks.path(victim).write_bytes(bytes(data))
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            loaded = chunks.load(victim)
        if loaded is None:
            assert len(caught) == 1 and issubclass(caught[0].category, store.StoreWarning)
        else:
            assert not caught
            assert_same_records({"a": expected}, {"a": loaded})

    check()
