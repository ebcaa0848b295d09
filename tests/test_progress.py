"""Progress a person can read (issue #14 item 3): the compile notice, one bar per requested id, plain lines
when not on a terminal, ``--quiet``, and ``bench`` printing each line as it is measured."""

from __future__ import annotations

import io

import numba
import pytest

from amrls.bench import PrintedLines
from amrls.cli import main
from amrls.progress import ReproduceProgress
from amrls.utils import jit
from amrls.utils.clock import Rates


@pytest.fixture
def notices(monkeypatch):
    """The compile notice switched on, printing into a list, as if nothing had compiled yet in this process."""
    shown = []
    monkeypatch.setattr(jit.compile_notice, "enabled", True)
    monkeypatch.setattr(jit.compile_notice, "echo", shown.append)
    monkeypatch.setattr(jit.compile_notice, "shown", 0)
    return shown


def _fresh_function(module: str, offset: int, name: str = "f"):
    def f(x):
        return x + offset
    f.__module__, f.__qualname__ = module, name
    return numba.njit(f)  # not cached: compiling it is a cache miss, as a cold cache is


@pytest.mark.skipif(jit.JIT_DISABLED, reason="nothing compiles without the JIT")
def test_compile_notice_comes_once_per_process_before_the_first_loop_with_its_estimate(notices, monkeypatch):
    _fresh_function("elsewhere", 1)(1)
    _fresh_function("amrls.utils.rng", 2, "small_helper")(1)
    assert notices == []  # other code's compiles, and the package's small ones, are not announced
    first = _fresh_function("amrls.runner.control", 3, "_run_one")
    assert notices == []  # decorating compiles nothing
    assert first(1) == 4
    what, seconds = jit.COMPILE_CPU["amrls.runner.control._run_one"]
    assert notices == [f"{jit.COMPILE_NOTICE}: {what}, ~{seconds:.0f} s of CPU (later runs load it from the cache)"]
    _fresh_function("amrls.runner.pursuit", 4, "_run_batch")(1)
    _fresh_function("amrls.ensemble.core", 5, "agent_observe_step")(1)
    assert len(notices) == 1  # once per process, whatever compiles later
    monkeypatch.setattr(jit.compile_notice, "shown", 0)
    monkeypatch.setattr(jit.compile_notice, "enabled", False)
    _fresh_function("amrls.runner.control", 6, "_run_one")(1)
    assert len(notices) == 1  # --quiet, AMRLS_QUIET=1


def test_every_estimate_names_a_function_of_the_package():
    import importlib

    for prefix in jit.COMPILE_CPU:
        module, _, name = prefix.rpartition(".")
        assert any(attr.startswith(name) for attr in vars(importlib.import_module(module))), prefix


def test_one_bar_per_requested_id_and_shared_studies_advance_every_bar():
    needs = {"table-5.1": ("maze-lambda",), "figure-5.2": ("maze-lambda",), "table-5.3": ("maze-algorithms",)}
    stream = io.StringIO()
    with ReproduceProgress(needs, {"maze-lambda": 16, "maze-algorithms": 8}, stream=stream, terminal=True) as shown:
        shown.advance("maze-lambda", 10)
        shown.advance("maze-lambda", 6)
        shown.advance("maze-algorithms", 4)
        shown.study_done("maze-lambda", "ran", 1.0)
        tasks = {t.description: t for t in shown.bar.tasks}
    assert set(tasks) == set(needs)  # ids, not study names
    assert [(tasks[i].completed, tasks[i].total) for i in needs] == [(16, 16), (16, 16), (4, 8)]
    text = stream.getvalue()
    assert "table-5.1" in text and "maze-lambda" not in text


def test_plain_lines_when_not_on_a_terminal_and_nothing_when_quiet():
    needs = {"table-5.1": ("maze-lambda",), "table-5.2": ("maze-lambda",)}
    stream = io.StringIO()
    with ReproduceProgress(needs, {"maze-lambda": 16}, stream=stream, terminal=False) as shown:
        shown.advance("maze-lambda", 16)
        shown.study_done("maze-lambda", "reused", 0.25)
        shown.experiment_done("table-5.1", [1, 2], [])
    lines = stream.getvalue().splitlines()
    assert len(lines) == 2
    assert lines[0].endswith("table-5.1, table-5.2: 16 runs reused in 0.2 s (study maze-lambda)")
    assert lines[1].endswith("table-5.1: written (2 numbers, 0 figures)")
    quiet = io.StringIO()
    with ReproduceProgress(needs, {"maze-lambda": 16}, stream=quiet, terminal=True, quiet=True) as shown:
        shown.advance("maze-lambda", 16)
        shown.study_done("maze-lambda", "ran", 1.0)
    assert quiet.getvalue() == "" and shown.bar is None


def test_reproduce_cli_quiet_then_logged_rerun_reuses_the_study(capsys, tmp_path):
    code = main(["reproduce", "table-5.1", "--runs", "2", "--out", str(tmp_path), "--quiet"])
    out, err = capsys.readouterr()
    assert code == 0 and err == ""
    assert out.splitlines() == [f"table-5.1: {tmp_path / 'table-5.1' / 'report.md'} (8 numbers, 0 figures)"]
    code = main(["reproduce", "table-5.1", "table-5.2", "--runs", "2", "--out", str(tmp_path)])
    out, err = capsys.readouterr()
    assert code == 0
    lines = err.splitlines()  # capsys is no terminal: one line per study, one per experiment
    assert len(lines) == 3 and "table-5.1, table-5.2: 16 runs reused" in lines[0], err
    code = main(["reproduce", "table-5.1", "--runs", "2", "--out", str(tmp_path), "--fresh"])
    _, err = capsys.readouterr()
    assert code == 0 and "16 runs ran" in err


def test_bench_prints_each_line_as_it_is_measured(capsys):
    lines = PrintedLines(Rates(1000.0, 900.0))
    lines.append(("reference", Rates(1000.0, 900.0)))
    first = capsys.readouterr().out.splitlines()
    assert len(first) == 2 and first[0].split()[0] == "benchmark" and first[1].split()[-1] == "1.0"
    lines.append(("ten times", Rates(10_000.0, 9_000.0)))
    second = capsys.readouterr().out.splitlines()
    assert len(second) == 1 and second[0].startswith("ten times") and second[0].split()[-1] == "10.0"
    assert [name for name, _ in lines] == ["reference", "ten times"]
