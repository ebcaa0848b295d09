"""The maze as a task of the task protocol (``amrls.envs.maze_task``) in the one single-agent loop (``run_control``):
check_task, Fig. 5.3's noise obstacle as an episode event on per-run copies, the greedy path length at the end."""

from __future__ import annotations

import numpy as np

from amrls.envs import maze_task
from amrls.envs.maze import MazeLayout, load_maze
from amrls.envs.maze_task import maze_task as make_maze_task
from amrls.envs.protocol import check_task, get_task, task_episode_start
from amrls.experiments.maze import ensemble, lambda_conditions, sarsa
from amrls.features import FeatureMap
from amrls.runner.control import run_control, run_maze
from amrls.utils.rng import make_states

CORRIDOR = """\
+-+-+-+
|S . G|
+-+-+-+
"""


def test_the_maze_task_passes_check_task():
    assert check_task(maze_task) == []


def test_a_run_array_that_is_not_an_array_parameter_is_named():
    fake = type(maze_task)("fake_maze")
    fake.__dict__.update({k: v for k, v in vars(maze_task).items() if not k.startswith("__")})
    fake.RUN_ARRAYS = ("blocked", "start")
    assert "RUN_ARRAYS names 'start', which is not an array parameter" in check_task(fake)


def _maze_variant(name, **changes):
    fake = type(maze_task)(name)
    fake.__dict__.update({k: v for k, v in vars(maze_task).items() if not k.startswith("__")})
    fake.__dict__.update(changes)
    return fake


def test_check_task_steps_the_episode_event_and_names_an_undeclared_write():
    # The obstacle appears at the first episode (check_task's random walk may never reach the goal in its steps).
    noisy = {**maze_task.PARAMETERS, "noise_start": 0.0, "noise_length": 2.0}
    assert check_task(_maze_variant("noisy_maze", PARAMETERS=noisy)) == []
    # The event writes `blocked`; undeclared, every run would share (and keep) the obstacle.
    undeclared = _maze_variant("shared_walls", PARAMETERS=noisy, RUN_ARRAYS=("obstacle",))
    assert check_task(undeclared) == ["episode_start changes the array parameter(s) blocked, which RUN_ARRAYS "
                                      "does not name (every run would share the change)"]


def test_the_noise_event_places_and_removes_one_obstacle_on_the_runs_copy():
    layout = load_maze("amrls10x10")
    task = make_maze_task(layout, noise=(2, 3))
    run = get_task("maze").run_task(task)
    assert run.params.blocked is not task.params.blocked
    rng = make_states(0, 1)[0]
    for episode in range(2):
        task_episode_start(run, rng, episode)
    np.testing.assert_array_equal(run.params.blocked, layout.blocked)  # nothing before noise_start
    task_episode_start(run, rng, 2)
    cell = int(run.params.obstacle[0])
    assert cell not in (layout.start, layout.goal) and not layout.blocked[cell]
    assert np.flatnonzero(run.params.blocked != layout.blocked).tolist() == [cell]
    for episode in (3, 4):
        task_episode_start(run, rng, episode)
        assert run.params.blocked[cell]
    task_episode_start(run, rng, 5)  # noise_start + noise_length: removed
    np.testing.assert_array_equal(run.params.blocked, layout.blocked)
    assert run.params.obstacle[0] == -1
    np.testing.assert_array_equal(task.params.blocked, layout.blocked)  # the task's own arrays never change
    assert task.params.obstacle[0] == -1


def test_noise_in_run_control_leaves_the_task_as_given():
    corridor = MazeLayout.from_text(CORRIDOR, name="corridor")
    task = make_maze_task(corridor, noise=(1, 100))
    rec = run_control(ensemble([sarsa(0.5)], "wmv"), task, FeatureMap.tabular(corridor.n_states), runs=2,
                      max_episodes=4, episode_cap=20, jobs=1)
    assert rec.terminated[:, 0].all() and not rec.terminated[:, 1:].any()  # the one obstacle cell cuts the goal off
    np.testing.assert_array_equal(task.params.blocked, corridor.blocked)


def test_greedy_path_length_is_the_shortest_path_after_learning():
    layout = load_maze("amrls10x10")
    rec = run_maze(lambda_conditions("wmv")["AMRLS"], layout, runs=4, episodes=150, seed=0, jobs=1)
    assert (rec.greedy_steps == layout.shortest_path_length()).all()  # 20; every seed converges by 150 episodes


CORRIDOR_4 = """\
+-+-+-+-+
|S . . G|
+-+-+-+-+
"""


def test_greedy_path_length_starts_from_the_fixed_start_after_random_starts():
    """Learned from random starts (1, 2 or 3 cells from the goal), the greedy episode still starts at S: 3 steps."""
    corridor = MazeLayout.from_text(CORRIDOR_4, name="corridor4")
    spec = ensemble([sarsa(0.5)], "wmv")
    for seed in range(3):
        rec = run_maze(spec, corridor, runs=4, episodes=40, seed=seed, random_start=True, jobs=1)
        assert (rec.greedy_steps == 3).all(), seed


def test_greedy_path_length_is_minus_one_when_the_cap_is_too_short():
    corridor = MazeLayout.from_text(CORRIDOR, name="corridor")
    spec = ensemble([sarsa(0.5)], "wmv")
    untrained = run_control(spec, make_maze_task(corridor), FeatureMap.tabular(corridor.n_states), runs=1,
                            max_episodes=1, episode_cap=1, greedy_cap=1, jobs=1)
    assert untrained.greedy_steps.tolist() == [-1]  # one step cannot reach a goal two cells away
    assert run_control(spec, make_maze_task(corridor), FeatureMap.tabular(3), runs=1, max_episodes=1,
                       episode_cap=1).greedy_steps is None  # not asked for
