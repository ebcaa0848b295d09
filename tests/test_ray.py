"""The Ray backend against a local Ray instance of 2 worker processes (started once for this module):
Tables 5.1-5.3 and 5.8 bit-identical to the local loop, a killed driver resumed, a dead worker's chunk
retried, a failing chunk named in one line. Skipped when Ray is not installed (``pip install 'amrls[ray]'``)."""

from __future__ import annotations

import json
import os
import sys
from functools import partial
from pathlib import Path

import numpy as np
import pytest

ray = pytest.importorskip("ray")

from amrls.envs.maze import load_maze  # noqa: E402
from amrls.experiments import STUDIES, reproduce  # noqa: E402
from amrls.experiments import cartpole  # noqa: E402
from amrls.experiments.base import run_conditions  # noqa: E402
from amrls.experiments.chunks import ChunkFailed, ChunkReport, RayBackend  # noqa: E402
from amrls.runner.control import run_maze  # noqa: E402

from test_chunks import (SPEC, _fails_at_run_3, assert_same_outputs, assert_same_records, resumed_count,  # noqa: E402
                         run_driver)

IDS = ["table-5.1", "table-5.2", "table-5.3", "table-5.8"]
TABLE_STUDIES = ["maze-lambda", "maze-algorithms", "cartpole-lambda"]


@pytest.fixture(scope="module")
def cluster():
    """A local Ray instance with 2 CPUs (so 2 worker processes), shared by the module's tests."""
    import ray.cloudpickle

    # This module's helpers (a batch that kills its worker, one that fails) are not importable in the workers:
    # send them by value.
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    ray.cloudpickle.register_pickle_by_value(sys.modules["test_chunks"])
    started = not ray.is_initialized()
    if started:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="WARNING")
    yield ray.get_runtime_context().gcs_address
    if started:
        ray.shutdown()


@pytest.fixture(scope="module")
def short_cartpole():
    """Table 5.8's study with 20 episodes of at most 300 steps: the settings are bound into each condition's
    batch, so they travel to the workers with it."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cartpole, "MAX_EPISODES", 20)
        mp.setattr(cartpole, "SUCCESS_STEPS", 300)
        yield


@pytest.fixture(scope="module")
def tables(cluster, short_cartpole, tmp_path_factory):
    """Tables 5.1-5.3 and 5.8 at 2 runs, locally and through Ray in chunks of one run."""
    local, distributed = tmp_path_factory.mktemp("local"), tmp_path_factory.mktemp("ray")
    reproduce(IDS, runs=2, seed=0, jobs=1, out=local)
    statuses = {}
    reproduce(IDS, runs=2, seed=0, out=distributed, backend="ray", chunk=1,
              on_study=lambda key, status, seconds: statuses.update({key: status}))
    return local, distributed, statuses


def without_cpu(summary: list[dict]) -> list[dict]:
    """A summary without its CPU-time numbers (measurements of the machine, not results)."""
    return [rec for rec in summary if "cpu" not in (rec["row"] + rec["column"] + rec["metric"]).lower()]


def test_tables_through_ray_equal_the_local_loop_bit_for_bit(tables):
    local, distributed, statuses = tables
    assert statuses == {key: "ran" for key in TABLE_STUDIES}
    for exp_id in IDS:
        a = json.loads((local / exp_id / "summary.json").read_text())
        b = json.loads((distributed / exp_id / "summary.json").read_text())
        assert len(a) == len(b) and without_cpu(a) == without_cpu(b) and without_cpu(a)
        assert (local / exp_id / "episodes.csv").read_bytes() == (distributed / exp_id / "episodes.csv").read_bytes()
    for key in TABLE_STUDIES:
        with np.load(local / "studies" / key / "records.npz") as x, \
                np.load(distributed / "studies" / key / "records.npz") as y:
            assert sorted(x.files) == sorted(y.files)
            for name in x.files:
                if not name.endswith("/cpu_seconds"):
                    assert np.array_equal(x[name], y[name]), name
        assert not (distributed / "studies" / key / "chunks").exists()


def test_any_chunk_size_on_two_workers_gives_the_local_records(cluster):
    conditions = {"a": partial(run_maze, SPEC, load_maze("amrls10x10"), episodes=8),
                  "b": partial(run_maze, SPEC, load_maze("amrls10x10"), episodes=8, noise=(2, 3))}
    local = run_conditions("ray-chunks", conditions, runs=5, seed=4, jobs=1)
    for chunk in (1, 3):
        report = ChunkReport()
        got = run_conditions("ray-chunks", conditions, runs=5, seed=4, jobs=None, chunk=chunk, backend=RayBackend(),
                             report=report)
        assert report.computed == 2 * -(-5 // chunk)
        assert_same_records(local, got)


def _dies_once(marker: str, *, runs, seed, stream, first_run, jobs):
    """A batch whose worker process dies the first time it runs run 2 (``marker`` remembers that it did)."""
    if first_run <= 2 < first_run + runs and not os.path.exists(marker):
        Path(marker).touch()
        os._exit(1)  # the worker process ends mid-chunk, as when its machine is lost
    return run_maze(SPEC, load_maze("amrls10x10"), runs=runs, episodes=4, seed=seed, stream=stream,
                    first_run=first_run, jobs=jobs)


def test_a_dead_workers_chunk_is_retried_with_the_same_result(cluster, tmp_path):
    marker = tmp_path / "died"
    conditions = {"a": partial(_dies_once, str(marker))}
    local = run_conditions("ray-faults", {"a": partial(run_maze, SPEC, load_maze("amrls10x10"), episodes=4)},
                           runs=4, seed=1, jobs=1)
    got = run_conditions("ray-faults", conditions, runs=4, seed=1, jobs=None, chunk=1, backend=RayBackend())
    assert marker.exists()  # a worker did die
    assert_same_records(local, got)


def test_a_failing_chunk_on_ray_stops_with_one_line(cluster):
    conditions = {"fine": partial(run_maze, SPEC, load_maze("amrls10x10"), episodes=2), "broken": _fails_at_run_3}
    with pytest.raises(ChunkFailed) as caught:
        run_conditions("faulty", conditions, runs=6, seed=0, jobs=None, chunk=2, backend=RayBackend())
    assert str(caught.value) == ("study faulty, condition 'broken', run 3 failed: FloatingPointError: value "
                                 "function became NaN")


def test_a_killed_ray_driver_resumes_computing_only_the_missing_chunks(cluster, tables):
    """kill -9 of `amrls reproduce --backend ray --address ...` (the module's instance) after 3 of 8 chunks; the
    same command loads those 3 and computes 5; its outputs equal the local loop's (from ``tables``)."""
    local, out = tables[0], tables[0].parent / "ray-killed"
    args = ["reproduce", "table-5.3", "--runs", "2", "--chunk", "1", "--backend", "ray", "--address", cluster,
            "--out", str(out)]
    killed = run_driver(args, kill_after=3)
    assert killed.returncode == -9, killed.stderr
    assert len(list((out / "studies/maze-algorithms/chunks").glob("*.npz"))) == 3
    again = run_driver(args)
    assert again.returncode == 0, again.stderr
    assert resumed_count(again.stderr, "maze-algorithms") == (3, 8)
    records = json.loads((out / "table-5.3" / "summary.json").read_text())
    assert without_cpu(records) == without_cpu(json.loads((local / "table-5.3" / "summary.json").read_text()))
    assert_same_outputs(out, local, [], ["maze-algorithms"])
    assert STUDIES["maze-algorithms"].size == 4


def test_a_3x3_sweep_on_ray_writes_the_local_table(cluster, tmp_path, capsys):
    """`amrls sweep` of a 3 × 3 grid through Ray, in chunks of one run: the local table, CPU seconds aside."""
    from amrls.cli import main

    from test_sweep import GRID, rows

    config = tmp_path / "grid.toml"
    config.write_text(GRID)
    for backend in ("local", "ray"):
        assert main(["sweep", "--config", str(config), "--out", str(tmp_path / backend), "--backend", backend,
                     "--chunk", "1"]) == 0, capsys.readouterr().err
    local, distributed = (rows(tmp_path / backend / "sweep-grid" / "sweep.csv") for backend in ("local", "ray"))
    assert len(local) == 27
    assert [{k: v for k, v in r.items() if k != "cpu_seconds"} for r in local] == \
        [{k: v for k, v in r.items() if k != "cpu_seconds"} for r in distributed]


def test_a_worker_running_other_code_is_refused(cluster, monkeypatch):
    """The driver compares each result's code fingerprint with its own: here the driver's is made to differ."""
    from amrls.experiments import chunks

    monkeypatch.setattr(chunks, "code_fingerprint", lambda: "0" * 64)
    conditions = {"a": partial(run_maze, SPEC, load_maze("amrls10x10"), episodes=2)}
    with pytest.raises(ValueError, match=r"a Ray worker runs other amrls code \(fingerprint [0-9a-f]{12}\) than this "
                                         r"driver \(000000000000\); install the same amrls on every node"):
        run_conditions("other-code", conditions, runs=2, seed=0, jobs=None, chunk=1, backend=RayBackend())
