"""``concatenate_records``: batches of runs of one condition recombine, for every records dataclass."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from amrls.ensemble import EnsembleSpec
from amrls.envs.maze import load_maze
from amrls.learners import LearnerSpec
from amrls.runner.control import ControlRecords
from amrls.runner.control import MazeRecords, run_maze
from amrls.runner.pursuit import PursuitRecords, pursuit_layout
from amrls.envs.pursuit import PursuitConfig
from amrls.runner.records import concatenate_records


def maze_part(first: int, runs: int, episodes: int = 4) -> MazeRecords:
    """Records whose every number encodes (run, episode), so a misplaced row is visible."""
    index = np.arange(first, first + runs)
    grid = index[:, None] * 100 + np.arange(episodes)
    return MazeRecords(steps=grid, returns=-grid.astype(float), success=grid % 2 == 0, greedy_steps=index + 20,
                       cpu_seconds=index / 10, run_index=index, state="learned values of this batch")


def control_part(first: int, runs: int, *, task="cartpole", success_steps=100, episodes: int = 3) -> ControlRecords:
    index = np.arange(first, first + runs)
    grid = index[:, None] * 10 + np.arange(episodes)
    return ControlRecords(task=task, success_steps=success_steps, steps=grid, returns=-grid.astype(float),
                          terminated=grid % 3 == 0, episodes=index % episodes + 1, success=index % 2 == 1,
                          cpu_seconds=index / 10, run_index=index, state="learned values of this batch")


def pursuit_part(first: int, runs: int, *, cooperation=("policy",), episodes: int = 5) -> PursuitRecords:
    index = np.arange(first, first + runs)
    grid = index[:, None] * 10 + np.arange(episodes)
    returns = np.stack([grid * 0.5, grid * -0.1], axis=2)  # (runs, episodes, 2 predators)
    layout = pursuit_layout(cooperation[0], 1, PursuitConfig())
    return PursuitRecords(steps=grid, returns=returns, captured=grid % 4 != 0, cpu_seconds=index / 10,
                          run_index=index, cooperation=cooperation, state="learned values", layout=layout)


PER_RUN = {MazeRecords: ("steps", "returns", "success", "greedy_steps", "cpu_seconds", "run_index"),
           ControlRecords: ("steps", "returns", "terminated", "episodes", "success", "cpu_seconds", "run_index"),
           PursuitRecords: ("steps", "returns", "captured", "cpu_seconds", "run_index")}
MAKERS = {MazeRecords: maze_part, ControlRecords: control_part, PursuitRecords: pursuit_part}


@pytest.mark.parametrize("kind", list(MAKERS), ids=lambda k: k.__name__)
def test_batches_recombine_into_the_whole(kind):
    make = MAKERS[kind]
    whole = make(0, 6)
    joined = concatenate_records([make(0, 2), make(2, 3), make(5, 1)])
    assert type(joined) is kind
    for name in PER_RUN[kind]:
        assert np.array_equal(getattr(joined, name), getattr(whole, name)), name
        assert getattr(joined, name).dtype == getattr(whole, name).dtype
    assert np.array_equal(joined.run_index, np.arange(6))
    # every array field of the class is concatenated: the list above is complete
    arrays = {f.name for f in dataclasses.fields(kind) if isinstance(getattr(whole, f.name), np.ndarray)}
    assert arrays == set(PER_RUN[kind])


@pytest.mark.parametrize("kind", list(MAKERS), ids=lambda k: k.__name__)
def test_a_batch_attachment_is_dropped(kind):
    """The learned state belongs to one batch of runs; the concatenation keeps none."""
    joined = concatenate_records([MAKERS[kind](0, 2), MAKERS[kind](2, 2)])
    assert joined.state is None
    if kind is PursuitRecords:
        assert joined.layout is None  # describes the dropped state


def test_descriptions_are_kept():
    joined = concatenate_records([control_part(0, 2, task="mountain_car", success_steps=0),
                                  control_part(2, 1, task="mountain_car", success_steps=0)])
    assert (joined.task, joined.success_steps) == ("mountain_car", 0)
    coop = ("independent", "policy", "sensation")
    assert concatenate_records([pursuit_part(0, 1, cooperation=coop), pursuit_part(1, 1, cooperation=coop)]
                               ).cooperation == coop
    # ControlRecords' episode success reads the kept description
    joined = concatenate_records([control_part(0, 2), control_part(2, 2)])
    assert joined.episode_success(1, 0) == (joined.steps[1, 0] >= 100)


def test_one_part_is_itself_without_state():
    part = maze_part(3, 2)
    joined = concatenate_records([part])
    assert np.array_equal(joined.steps, part.steps) and joined.state is None


@pytest.mark.parametrize("parts, message", [
    ([], "at least one"),
    ([maze_part(0, 1), control_part(1, 1)], "different types"),
    ([control_part(0, 1), control_part(1, 1, task="mountain_car")], "'task' differs"),
    ([control_part(0, 1), control_part(1, 1, success_steps=5)], "'success_steps' differs"),
    ([pursuit_part(0, 1), pursuit_part(1, 1, cooperation=("independent",))], "'cooperation' differs"),
    ([dataclasses.replace(maze_part(0, 2), greedy_steps=np.zeros(3, dtype=np.int64))], "part 0"),
    ([(1, 2)], "dataclass"),
])
def test_what_does_not_fit_is_refused(parts, message):
    with pytest.raises(ValueError, match=message):
        concatenate_records(parts)


def test_real_runs_recombine():
    """Runs 0-2 of run_maze equal runs 0-1 and run 2 computed apart and concatenated (CPU time aside)."""
    maze = load_maze("amrls10x10")
    spec = EnsembleSpec((LearnerSpec("sarsa_lambda", alpha=0.5, gamma=0.95, lam=0.5),), rule="wmv")
    whole = run_maze(spec, maze, runs=3, episodes=15, seed=5, stream=9, jobs=1)
    joined = concatenate_records([run_maze(spec, maze, runs=2, episodes=15, seed=5, stream=9, jobs=1,
                                           keep_state=True),
                                  run_maze(spec, maze, runs=1, episodes=15, seed=5, stream=9, first_run=2, jobs=1)])
    for name in ("steps", "returns", "success", "greedy_steps", "run_index"):
        assert np.array_equal(getattr(joined, name), getattr(whole, name)), name
    assert joined.cpu_seconds.shape == (3,) and joined.state is None
