"""Sweeps: a grid of ensemble specs on one task over R seeded runs, as one study (``amrls sweep --config SWEEP.toml``).

A sweep file names a task, a base ensemble (the table ``amrls train --config``
reads: learners, rule, weights, exploration — §3.2's AMRLS), and a ``[grid]``
of lists; every combination of the grid's values is one *spec*, a condition
of the study ``sweep-NAME``. Each spec is run ``runs`` times, run ``r`` on
the stream of its label (:func:`~amrls.experiments.base.condition_stream`), so
the sweep is computed, stored, chunked, resumed and sent to a Ray cluster
exactly as a dissertation study is (:mod:`amrls.experiments.chunks`)::

    name = "lambda-alpha"   # the study is sweep-NAME (default: the file's stem)
    task = "maze"           # the amrls10x10 maze of §5.1, or a registered control task (cartpole, ...)
    runs = 10               # R runs per spec
    seed = 0
    episodes = 100          # maze: episodes per run; control tasks: at most this many episodes
    max_steps = 10000       # the step cap of an episode
    # success_steps = 0     # control tasks: an episode of this many steps is a success (cart-pole)

    [ensemble]              # the base spec, as in `amrls train --config`
    learners = [{algorithm = "sarsa_lambda", alpha = 0.5, lam = 0.5}, {algorithm = "q_lambda", alpha = 0.5}]
    rule = "wmv"

    [grid]                  # each a list; the sweep is their product
    rule = ["wmv", "wbc", "bc"]
    lam = [0.1, 0.5, 0.9]   # a learner setting: set on every learner that reads it
    # alpha = [...]; weights = ["fixed", {method = "accumulative"}]; learners = [[{...}], [{...}, {...}]]

The results are one tidy table (:data:`TABLE_COLUMNS`, one row per spec × run)
and a figure of every spec's per-run final steps.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import re
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from amrls.experiments.base import Study
from amrls.experiments.store import atomic_write, atomic_write_text

SPEC_KEYS = ("learners", "rule", "weights", "exploration")
"""Grid keys that replace a part of the base ensemble; any other grid key is a learner setting."""
TOP_KEYS = {"name", "task", "runs", "seed", "episodes", "max_steps", "success_steps", "ensemble", "grid"}
MAX_SPECS = 1_000
"""The most specs a grid may expand to: far above a real sweep, low enough that a typo cannot queue a year."""
RECORD_BYTES = 18
"""Bytes of a run's records per episode (steps, return, success and terminated flags): :func:`sweep_study`'s
memory check."""
FINAL_WINDOW = 10
"""A run's final steps: its mean over its last (up to) 10 episodes, the window of Table 5.1."""
TABLE_COLUMNS = ("spec", "run", "episodes", "final_steps", "mean_steps", "final_return", "success", "cpu_seconds")
"""``sweep.csv``: the spec's label and grid values (one column per grid key, after ``spec``), the run, its
number of episodes, its mean steps over its last 10 episodes and over all, its mean return over its last 10
episodes, whether its last episode succeeded, its CPU seconds."""


@dataclass(frozen=True)
class Sweep:
    """A parsed sweep: the grid's specs (label → grid values, ensemble description) and the task settings."""

    name: str
    task: str
    runs: int
    seed: int
    episodes: int
    max_steps: int
    success_steps: int
    grid_keys: tuple[str, ...]
    specs: tuple[tuple[str, tuple, dict], ...]

    @property
    def study_key(self) -> str:
        return f"sweep-{self.name}"


def _value_text(value) -> str:
    if isinstance(value, dict):
        return str(value.get("method", value.get("kind", json.dumps(value, sort_keys=True))))
    return f"{value:g}" if isinstance(value, float) else str(value)


NAME_PATTERN = re.compile(r"\w[\w.-]{0,99}")
"""A sweep's name (its folder is ``sweep-NAME``): letters, digits, ``_``, ``.`` and ``-``, at most 100, not
starting with ``.`` or ``-``: no path separator, space, newline or hidden folder."""


def _plain(value, where: str) -> None:
    """Refuse what TOML can hold but a setting cannot: dates and times (only tables, arrays, texts, numbers
    and booleans describe an ensemble)."""
    if isinstance(value, dict):
        for key, item in value.items():
            _plain(item, f"{where}.{key}")
    elif isinstance(value, list):
        for k, item in enumerate(value):
            _plain(item, f"{where}[{k}]")
    elif not isinstance(value, (str, int, float, bool)):
        raise ValueError(f"sweep {where}: a TOML {type(value).__name__} is not a setting; give a number or a text")


def _learners(value, where: str) -> None:
    """A learners list: a non-empty list of tables, each with an ``algorithm`` name."""
    if not isinstance(value, list) or not value or not all(isinstance(entry, dict) for entry in value):
        raise ValueError(f"{where} must be a non-empty list of learner tables, e.g. [{{algorithm = \"q\"}}], "
                         f"got {value!r:.80}")
    for entry in value:
        if not isinstance(entry.get("algorithm"), str):
            raise ValueError(f"{where}: every learner needs algorithm = a name, got {entry.get('algorithm')!r:.80}")


def _check_grid(grid: Mapping[str, Any]) -> None:
    """Every grid key a part of the ensemble or a learner setting, each a non-empty list; at most
    :data:`MAX_SPECS` points."""
    from amrls.learners.spec import LearnerSpec

    settings = set(LearnerSpec.__dataclass_fields__) - {"algorithm"}
    for key, values in grid.items():
        if key not in SPEC_KEYS and key not in settings:
            raise ValueError(f"grid key {key!r} is neither a part of the ensemble ({', '.join(SPEC_KEYS)}) nor a "
                             f"learner setting ({', '.join(sorted(settings))})")
        if not isinstance(values, list) or not values:
            raise ValueError(f"grid {key} must be a non-empty list, got {values!r}")
        if key == "learners":
            for k, value in enumerate(values):
                _learners(value, f"grid learners[{k}]")
    size = math.prod(len(v) for v in grid.values())
    if size > MAX_SPECS:
        raise ValueError(f"the grid expands to {size:,} specs; at most {MAX_SPECS:,}")


def _grid_specs(base: Mapping[str, Any], grid: Mapping[str, list]) -> list[tuple[str, tuple, dict]]:
    """``(label, grid values, ensemble description)`` of every grid point: ``base`` with the point's ensemble
    parts, and its learner settings given to every learner that reads them; no two points may share a label."""
    from amrls.learners.spec import ALGORITHMS

    keys = tuple(grid)
    specs = []
    for values in itertools.product(*grid.values()):
        description = json.loads(json.dumps(base))  # a deep copy of plain TOML data
        for key, value in zip(keys, values):
            if key in SPEC_KEYS:
                description[key] = {"method": value} if key == "weights" and isinstance(value, str) else value
        for key, value in zip(keys, values):
            if key not in SPEC_KEYS:
                readers = [entry for entry in description["learners"] if isinstance(entry, dict)
                           and key in getattr(ALGORITHMS.get(entry.get("algorithm")), "params", ())]
                if not readers:
                    raise ValueError(f"grid {key}: no learner of the spec reads {key}")
                for entry in readers:
                    entry[key] = value
        label = " ".join(f"{key}={_value_text(value) if key != 'learners' else keys_index(grid, value)}"
                         for key, value in zip(keys, values))
        specs.append((label, tuple(values), description))
    seen: dict[str, tuple] = {}
    for label, values, _ in specs:
        if label in seen:  # one would silently replace the other in the study's conditions
            both = [" ".join(f"{key}={value!r}" for key, value in zip(keys, point)) for point in (seen[label], values)]
            raise ValueError(f"grid points {both[0]} and {both[1]} have the same label {label!r}: remove the "
                             "duplicate, or make the values differ within 6 significant digits")
        seen[label] = values
    return specs


def parse_sweep(data: Mapping[str, Any], *, name: str, max_runs: int) -> Sweep:
    """A :class:`Sweep` from a sweep file's table (module docstring); ``ValueError`` names what is wrong.

    The ensemble descriptions are plain tables here; :func:`sweep_study` checks each as a spec. Checked
    here: the keys, the types (no TOML dates; learners lists of tables), the name's characters
    (:data:`NAME_PATTERN`), the grid's size, and that no two grid points share a label.
    """
    unknown = set(data) - TOP_KEYS
    if unknown:
        raise ValueError(f"unknown sweep keys: {', '.join(sorted(unknown))}; known: {', '.join(sorted(TOP_KEYS))}")
    base, grid = data.get("ensemble"), data.get("grid", {})
    if not isinstance(base, dict) or "learners" not in base:
        raise ValueError("a sweep needs an [ensemble] table with a learners list (as amrls train --config)")
    if not isinstance(grid, dict) or not grid:
        raise ValueError("a sweep needs a [grid] table of lists, e.g. rule = [\"wmv\", \"wbc\"]")
    _plain(dict(data), "file")
    _learners(base["learners"], "[ensemble] learners")
    _check_grid(grid)

    def integer(key, default, low, high=100_000_000):
        value = data.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
            raise ValueError(f"sweep {key} must be an integer in [{low}, {high:,}], got {value!r}")
        return value

    task = data.get("task", "maze")
    if not isinstance(task, str):
        raise ValueError(f"sweep task must be a name, got {task!r}")
    if task != "maze":
        from amrls.envs.protocol import get_task

        get_task(task)  # an unknown task is a ValueError naming the known ones
    keys = tuple(grid)
    specs = _grid_specs(base, grid)
    name = data.get("name", name)
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name):
        raise ValueError(f"sweep name must be 1-100 letters, digits, '_', '.' or '-' (not first), got {name!r:.80}; "
                         "set name = \"...\" in the file")
    return Sweep(name, task, integer("runs", 10, 1, max_runs), integer("seed", 0, 0, 2**63 - 1),
                 integer("episodes", 100, 1), integer("max_steps", 10_000, 1), integer("success_steps", 0, 0), keys,
                 tuple(specs))


def keys_index(grid: Mapping[str, list], value) -> str:
    """A learner set of the grid by its position, from 1 (its full text would make an unreadable label)."""
    return str(grid["learners"].index(value) + 1)


def sweep_study(sweep: Sweep, make_spec: Callable[[dict], Any]) -> Study:
    """The study of ``sweep``: one condition per spec, each ``make_spec(description)`` (an
    :class:`~amrls.ensemble.EnsembleSpec`) on the task."""
    from amrls.utils.memory import require_memory

    # Every spec's records stay in memory until the table is written: steps, returns (8 bytes each) and flags.
    require_memory(RECORD_BYTES * len(sweep.specs) * sweep.runs * sweep.episodes,
                   f"the sweep's records ({len(sweep.specs):,} specs × {sweep.runs:,} runs × {sweep.episodes:,} episodes)")
    specs = {label: make_spec(description) for label, _, description in sweep.specs}
    if sweep.task == "maze":
        from amrls.envs.maze import load_maze
        from amrls.experiments.maze import MAZE
        from amrls.runner.control import run_maze

        maze = load_maze(MAZE)
        conditions = {label: partial(run_maze, spec, maze, episodes=sweep.episodes, max_steps=sweep.max_steps)
                      for label, spec in specs.items()}
    else:
        from amrls.runner.control import run_control

        conditions = {label: partial(run_control, spec, sweep.task, max_episodes=sweep.episodes,
                                     episode_cap=sweep.max_steps, success_steps=sweep.success_steps)
                      for label, spec in specs.items()}
    return Study(sweep.study_key, f"sweep {sweep.name}: {len(specs)} specs on {sweep.task}", lambda: conditions,
                 default_runs=sweep.runs)


def per_run(records) -> dict[str, np.ndarray]:
    """A run's numbers of :data:`TABLE_COLUMNS` from maze or control records (real episodes only)."""
    steps = np.asarray(records.steps, dtype=float)
    runs, width = steps.shape
    used = np.asarray(getattr(records, "episodes", np.full(runs, width)), dtype=np.int64)
    final, mean, final_return, success = (np.zeros(runs) for _ in range(4))
    for r in range(runs):
        n = int(used[r])
        window = slice(max(0, n - FINAL_WINDOW), n)
        final[r] = steps[r, window].mean()
        mean[r] = steps[r, :n].mean()
        final_return[r] = np.asarray(records.returns, dtype=float)[r, window].mean()
        success[r] = records.success[r, n - 1] if np.ndim(records.success) == 2 else records.success[r]
    return {"run": records.run_index, "episodes": used, "final_steps": final, "mean_steps": mean,
            "final_return": final_return, "success": success.astype(bool), "cpu_seconds": records.cpu_seconds}


def write_sweep(folder: Path, sweep: Sweep, results: Mapping[str, Any]) -> dict[str, Path]:
    """``sweep.csv`` (one row per spec × run), ``summary.json`` (per spec) and ``summary.png`` into ``folder``."""
    import matplotlib.pyplot as plt

    from amrls.experiments.plotting import distribution_panel, save_figure

    folder = Path(folder)
    values = {label: grid_values for label, grid_values, _ in sweep.specs}
    numbers = {label: per_run(records) for label, records in results.items()}

    def table(handle):
        writer = csv.writer(handle)
        writer.writerow(["spec", *sweep.grid_keys, *TABLE_COLUMNS[1:]])
        for label, rows in numbers.items():
            grid = [json.dumps(v, sort_keys=True) if isinstance(v, (dict, list)) else v for v in values[label]]
            for r in range(len(rows["run"])):
                writer.writerow([label, *grid, int(rows["run"][r]), int(rows["episodes"][r]),
                                 float(rows["final_steps"][r]), float(rows["mean_steps"][r]),
                                 float(rows["final_return"][r]), bool(rows["success"][r]),
                                 round(float(rows["cpu_seconds"][r]), 6)])

    paths = {"table": atomic_write(folder / "sweep.csv", table)}
    summary = [{"spec": label, **dict(zip(sweep.grid_keys, values[label])), "runs": len(rows["run"]),
                "final_steps_mean": float(rows["final_steps"].mean()), "final_steps_std": float(rows["final_steps"].std()),
                "success_share": float(rows["success"].mean())} for label, rows in numbers.items()]
    paths["summary"] = atomic_write_text(folder / "summary.json", json.dumps(
        {"sweep": sweep.name, "task": sweep.task, "runs": sweep.runs, "seed": sweep.seed, "specs": summary},
        indent=1, ensure_ascii=False) + "\n")
    fig, ax = plt.subplots(figsize=(max(6.0, 0.55 * len(numbers) + 2), 4.2))
    distribution_panel(ax, {label: rows["final_steps"] for label, rows in numbers.items()},
                       log=any(rows["final_steps"].max() > 20 * max(rows["final_steps"].min(), 1)
                               for rows in numbers.values()))
    ax.set_ylabel(f"final steps (mean of the last {FINAL_WINDOW} episodes)")
    ax.set_title(f"sweep {sweep.name}: {sweep.task}, {sweep.runs} runs per spec", fontsize=10)
    ax.tick_params(axis="x", labelrotation=60)
    ax.legend(fontsize=7)
    fig.tight_layout()
    paths["figure"] = save_figure(fig, folder / "summary.png")
    return paths
