"""Finished studies survive: stored atomically as each one ends, reused under the same key, recomputed otherwise
(``amrls.experiments.store``, issue #14 item 4)."""

from __future__ import annotations

import dataclasses
import json
from functools import partial

import numpy as np
import pytest

from amrls import EnsembleSpec, ExplorationSpec, LearnerSpec
from amrls.envs.maze import load_maze
from amrls.experiments import STUDIES, reproduce, run_study
from amrls.experiments import store
from amrls.experiments.base import Study
from amrls.features.maps import FeatureMap
from amrls.runner.control import run_control
from amrls.runner.control import run_maze
from amrls.runner.pursuit import run_pursuit, run_random_pursuit

SPEC = EnsembleSpec((LearnerSpec("sarsa_lambda", alpha=0.5, lam=0.5),), rule="wmv",
                    exploration=ExplorationSpec(start=0.1, rate=0.95, schedule="exponential"))


def tiny_study(key="tiny", episodes=5, calls=None):
    """A study of two tiny maze conditions; ``calls`` counts its runs."""
    def conditions():
        batches = {"a": partial(run_maze, SPEC, load_maze("amrls10x10"), episodes=episodes),
                   "b": partial(run_maze, SPEC, load_maze("amrls10x10"), episodes=episodes, noise=(1, 2))}
        return batches
    study = Study(key, "two tiny maze conditions", conditions, default_runs=2)
    if calls is not None:
        original = study.run

        def counted(*args, **kwargs):
            calls.append(key)
            return original(*args, **kwargs)
        study.run = counted
    return study


def assert_same_records(a, b):
    assert list(a) == list(b)
    for label in a:
        assert type(a[label]) is type(b[label])
        for f in dataclasses.fields(a[label]):
            x, y = getattr(a[label], f.name), getattr(b[label], f.name)
            if isinstance(x, np.ndarray):
                assert x.dtype == y.dtype and np.array_equal(x, y), f.name
            elif f.default is None:
                assert y is None
            else:
                assert x == y, f.name


@pytest.mark.parametrize("kind", ["maze", "control", "pursuit"])
def test_every_records_type_round_trips(tmp_path, kind):
    if kind == "maze":
        rec = run_maze(SPEC, load_maze("amrls10x10"), runs=2, episodes=3, seed=1)
    elif kind == "control":
        rec = run_control(EnsembleSpec((LearnerSpec("q_lambda", alpha=0.1, lam=0.7),), rule="wmv"), "cartpole",
                          FeatureMap.boxes(), runs=2, max_episodes=4, episode_cap=200, seed=2)
    else:
        rec = run_pursuit(EnsembleSpec((LearnerSpec("q_lambda", alpha=0.5, lam=0.5),) * 2, rule="mv"),
                          runs=2, episodes=2, max_steps=200, seed=4)
    results = {"x": rec, "random": run_random_pursuit(runs=2, episodes=2, max_steps=200, seed=5)}
    key = store.study_key("s", {"x": "one", "random": "two"}, runs=2, seed=0)
    store.save_study(tmp_path, key, results)
    assert_same_records(results, store.load_study(tmp_path, key))
    assert not list(store.study_dir(tmp_path, "s").glob(".*tmp"))  # no temporary file left behind


def test_key_covers_runs_seed_settings_and_code(monkeypatch):
    base = store.study_key("s", tiny_study().conditions(), runs=2, seed=0)
    assert store.study_key("s", tiny_study().conditions(), runs=2, seed=0) == base  # stable
    others = [store.study_key("s", tiny_study().conditions(), runs=3, seed=0),
              store.study_key("s", tiny_study().conditions(), runs=2, seed=1),
              store.study_key("s", tiny_study(episodes=6).conditions(), runs=2, seed=0),
              store.study_key("t", tiny_study().conditions(), runs=2, seed=0)]
    monkeypatch.setattr(store, "code_fingerprint", lambda: "an edited package")
    others.append(store.study_key("s", tiny_study().conditions(), runs=2, seed=0))
    assert len({k["digest"] for k in others} | {base["digest"]}) == len(others) + 1


def test_describe_refuses_what_has_no_stable_description():
    class Opaque:
        pass

    with pytest.raises(store.Unstorable):
        store.describe(Opaque())
    assert store.describe(np.arange(3)) != store.describe(np.arange(3.0))  # dtype counts


def test_stale_or_broken_store_is_recomputed(tmp_path):
    calls = []
    study = tiny_study(calls=calls)
    first, status = run_study(study, runs=2, seed=0, jobs=1, out=tmp_path)
    assert status == "ran" and calls == ["tiny"]
    again, status = run_study(study, runs=2, seed=0, jobs=1, out=tmp_path)
    assert status == "reused" and calls == ["tiny"]
    assert_same_records(first, again)
    _, status = run_study(study, runs=2, seed=1, jobs=1, out=tmp_path)  # another seed: not the stored one
    assert status == "ran" and len(calls) == 2
    _, status = run_study(study, runs=2, seed=1, jobs=1, out=tmp_path, fresh=True)
    assert status == "ran" and len(calls) == 3
    # A records file from another run than study.json (a crash between the two renames) is not trusted.
    folder = store.study_dir(tmp_path, "tiny")
    document = json.loads((folder / "study.json").read_text())
    with np.load(folder / "records.npz") as data:
        arrays = {k: data[k] for k in data.files}
    arrays["digest"] = np.array("0" * 64)
    np.savez(folder / "records.npz", **arrays)
    with pytest.warns(store.StoreWarning, match="records.npz: written by another run than its study.json"):
        assert store.load_study(tmp_path, document["key"]) is None
    (folder / "study.json").write_text("{ half a file")
    with pytest.warns(store.StoreWarning, match="study.json: unreadable"):
        assert store.load_study(tmp_path, document["key"]) is None


def test_interrupted_reproduce_keeps_the_finished_study_and_the_rerun_reuses_it(tmp_path, monkeypatch):
    """An exception in the second study: the first one's records and its experiment's outputs are on disk, and
    the next call with the same arguments runs only the second study."""
    ids = ["table-5.1", "figure-5.3"]  # studies maze-lambda, then maze-noise
    calls = []
    for key in ("maze-lambda", "maze-noise"):
        original = STUDIES[key].run

        def counted(*args, _key=key, _original=original, **kwargs):
            calls.append(_key)
            return _original(*args, **kwargs)
        monkeypatch.setattr(STUDIES[key], "run", counted)

    def crash(*args, **kwargs):
        calls.append("maze-noise")
        raise RuntimeError("simulated crash in the second study")

    with monkeypatch.context() as crashing:
        crashing.setattr(STUDIES["maze-noise"], "run", crash)
        with pytest.raises(RuntimeError, match="simulated crash"):
            reproduce(ids, runs=2, seed=0, jobs=1, out=tmp_path)
    assert calls == ["maze-lambda", "maze-noise"]
    kept = store.study_dir(tmp_path, "maze-lambda")
    assert {p.name for p in kept.iterdir()} == {"records.npz", "episodes.csv", "runs.csv", "study.json"}
    assert (tmp_path / "table-5.1" / "summary.json").is_file()
    assert not (tmp_path / "figure-5.3").exists() and not store.study_dir(tmp_path, "maze-noise").exists()
    summary = (tmp_path / "table-5.1" / "summary.json").read_text()
    statuses = {}
    written = reproduce(ids, runs=2, seed=0, jobs=1, out=tmp_path,
                        on_study=lambda key, status, seconds: statuses.update({key: status}))
    assert calls == ["maze-lambda", "maze-noise", "maze-noise"]
    assert statuses == {"maze-lambda": "reused", "maze-noise": "ran"}
    assert (tmp_path / "table-5.1" / "summary.json").read_text() == summary
    assert set(written) == set(ids)
    # Each experiment's episodes.csv and runs.csv are the study's files, not copies of them.
    for exp_id, key in (("table-5.1", "maze-lambda"), ("figure-5.3", "maze-noise")):
        for name in ("episodes.csv", "runs.csv"):
            linked = tmp_path / exp_id / name
            assert linked.read_bytes() == (store.study_dir(tmp_path, key) / name).read_bytes()
            assert linked.stat().st_ino == (store.study_dir(tmp_path, key) / name).stat().st_ino  # a hard link
            assert f"[{name}]({name})" in (tmp_path / exp_id / "report.md").read_text()


def test_a_study_that_cannot_be_described_runs_and_says_it_is_not_stored(tmp_path):
    class Opaque:
        pass

    def conditions():
        return {"a": partial(run_maze, SPEC, load_maze("amrls10x10"), episodes=3, noise=None), "b": Opaque()}

    study = Study("opaque", "a condition without a stable description", conditions, default_runs=1)
    study.run = lambda runs, seed, jobs, progress=None: {"a": "records"}
    results, status = run_study(study, runs=1, seed=0, jobs=1, out=tmp_path)
    assert results == {"a": "records"}
    assert status.startswith("ran, not stored: Opaque has no stable description")
    assert not store.study_dir(tmp_path, "opaque").exists()


def test_write_episodes_csv_adds_a_study_column_only_for_several_studies(tmp_path):
    from amrls.experiments.base import write_episodes_csv

    rec = run_maze(SPEC, load_maze("amrls10x10"), runs=1, episodes=2, seed=0)
    write_episodes_csv(tmp_path / "one.csv", {"s": {"a": rec}})
    write_episodes_csv(tmp_path / "two.csv", {"s": {"a": rec}, "t": {"b": rec}})
    one = (tmp_path / "one.csv").read_text().splitlines()
    two = (tmp_path / "two.csv").read_text().splitlines()
    assert one[0] == ",".join(store.EPISODE_COLUMNS) and len(one) == 3 and one[1].startswith("a,0,1,")
    assert two[0] == "study," + one[0] and two[1:] == ["s," + row for row in one[1:]] + \
        ["t,b" + row[1:] for row in one[1:]]


# --------------------------------------------------------------------------- damaged or edited stores (issue #27)


def _stored_tiny(tmp_path):
    """A finished tiny study on disk: its key, folder and study.json document."""
    study = tiny_study()
    run_study(study, runs=2, seed=0, jobs=1, out=tmp_path)
    folder = store.study_dir(tmp_path, "tiny")
    document = json.loads((folder / "study.json").read_text())
    return document["key"], folder, document


def _rewrite_records(folder, change):
    with np.load(folder / "records.npz") as data:
        arrays = {k: data[k] for k in data.files}
    change(arrays)
    np.savez_compressed(folder / "records.npz", **arrays)


def _truncate(path, size):
    path.write_bytes(path.read_bytes()[:size])


STUDY_DAMAGE = {
    "truncated to 100 bytes": (lambda f, d: _truncate(f / "records.npz", 100), "records.npz: unreadable"),
    "0 bytes": (lambda f, d: _truncate(f / "records.npz", 0), "records.npz: unreadable"),
    "bit flipped": (lambda f, d: (f / "records.npz").write_bytes(
        (lambda b: b[:len(b) // 2] + bytes([b[len(b) // 2] ^ 0xFF]) + b[len(b) // 2 + 1:])(
            (f / "records.npz").read_bytes())), "records.npz"),
    "steps set to 1": (lambda f, d: _rewrite_records(f, lambda a: a["0/steps"].fill(1)), "do not match their SHA"),
    "negative steps": (lambda f, d: _rewrite_records(f, lambda a: a.update({"0/steps": -a["0/steps"]})),
                       "do not match their SHA"),
    "runs cut to 1": (lambda f, d: _rewrite_records(f, lambda a: a.update({"0/steps": a["0/steps"][:1]})),
                      r"array steps is \(1, 5\) int64, its manifest says \(2, 5\)"),
    "another record type": (lambda f, d: _write_document(f, d, lambda c: c[0].update(
        type="amrls.runner.control:ControlRecords")), "SHA-256"),
    "a type that does not exist": (lambda f, d: _write_document(f, d, lambda c: c[0].update(
        type="amrls.runner.control:Nothing")), "SHA-256"),
    "no manifest (an older store)": (lambda f, d: _write_document(f, d, lambda c: c[0].pop("manifest")),
                                     "no manifest"),
    "conditions not a list": (lambda f, d: _write_document(f, d, None), "not a study document"),
    "a list, not an object": (lambda f, d: (f / "study.json").write_text("[1, 2]"), "not a study document"),
}


def _write_document(folder, document, change):
    document = json.loads(json.dumps(document))
    if change is None:
        document["conditions"] = {"a": 1}
    else:
        change(document["conditions"])
    (folder / "study.json").write_text(json.dumps(document))


@pytest.mark.parametrize("case", list(STUDY_DAMAGE))
def test_a_damaged_or_edited_study_is_recomputed_with_one_warning_naming_the_file(tmp_path, case):
    key, folder, document = _stored_tiny(tmp_path)
    damage, message = STUDY_DAMAGE[case]
    damage(folder, document)
    with pytest.warns(store.StoreWarning, match=message) as caught:
        assert store.load_study(tmp_path, key) is None
    assert len(caught) == 1 and "\n" not in str(caught[0].message) and str(folder) in str(caught[0].message)
    with pytest.warns(store.StoreWarning):  # the same refusal once more, then recomputed and stored again
        results, status = run_study(tiny_study(), runs=2, seed=0, jobs=1, out=tmp_path)
    assert status == "ran" and store.load_study(tmp_path, key) is not None


def test_a_records_bomb_is_refused_from_its_header(tmp_path):
    key, folder, _ = _stored_tiny(tmp_path)
    _rewrite_records(folder, lambda a: a.update({"0/steps": np.zeros((2, 50_000_000), np.int64)}))  # 800 MB
    assert (folder / "records.npz").stat().st_size < 2_000_000
    with pytest.warns(store.StoreWarning, match=r"array steps is \(2, 50000000\) int64, its manifest says \(2, 5\)"):
        assert store.load_study(tmp_path, key) is None


def test_a_stale_study_is_replaced_without_a_warning(tmp_path, recwarn):
    key, _, _ = _stored_tiny(tmp_path)
    assert store.load_study(tmp_path, dict(key, digest="0" * 64)) is None
    assert not [w for w in recwarn if issubclass(w.category, store.StoreWarning)]
