"""``amrls compile``: every loop a user can run is warmed up, bad names get one line."""

from __future__ import annotations

from pathlib import Path

import pytest

from amrls import warmup
from amrls.cli import main
from amrls.envs.protocol import TASKS
from amrls.utils.jit import PACKAGE_DIR


def test_every_task_of_the_package_has_its_control_loop_warmed_up():
    # The package's own task files: another test may have registered one of its own (tests/double_integrator.py),
    # and the Gymnasium tables' tasks (amrls.envs.tabular) are modules made per table, not files to warm up.
    own = {name for name, info in TASKS.items() if getattr(info.module, "__file__", None)
           and Path(info.module.__file__).resolve().is_relative_to(PACKAGE_DIR)}
    assert {"cartpole", "mountain_car", "pitch", "altitude", "slippery_grid", "maze"} <= own <= set(warmup.LOOPS)
    assert {"maze", "agent", "pursuit", "garl"} <= set(warmup.LOOPS)


def test_an_unknown_loop_is_one_line_naming_the_choices(capsys):
    assert main(["compile", "mazes"]) == 2
    err = capsys.readouterr().err
    assert "unknown loop(s) mazes" in err and "maze, cartpole" in err and "Traceback" not in err
    with pytest.raises(ValueError, match="unknown loop"):
        warmup.compile_all(["nope"])


def test_compile_reports_each_loop_and_the_total(monkeypatch, capsys):
    monkeypatch.setattr(warmup, "compile_all",
                        lambda names, jobs, echo: [echo(f"{n} line") or (n, 1.5, 3) for n in names])
    assert main(["compile", "maze", "garl", "--jobs", "2"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[:2] == ["maze line", "garl line"] and out[2].endswith("3 s CPU")
