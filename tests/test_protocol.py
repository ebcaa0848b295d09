"""The task protocol (amrls.envs.protocol): a new control task is one module and one registration line."""

from __future__ import annotations

import types

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import double_integrator
from amrls import AMRLSAgent, EnsembleSpec, LearnerSpec
from amrls.envs import TASKS, TaskEnv, get_task, register_task
from amrls.envs.protocol import PROTOCOL_FUNCTIONS, PROTOCOL_VALUES
from amrls.exploration import ExplorationSpec
from amrls.features import FeatureMap
from amrls.runner.control import run_control
from amrls.training import make_agent, train

register_task(double_integrator)  # the one line a new task needs

GREEDY_SARSA = tuple(LearnerSpec("sarsa_lambda", alpha=0.05, lam=lam, gamma=1.0) for lam in (0.3, 0.6, 0.9))


def test_every_registered_task_exports_the_protocol():
    for name, info in TASKS.items():
        for attribute in PROTOCOL_FUNCTIONS + PROTOCOL_VALUES:
            assert hasattr(info.module, attribute), (name, attribute)
        assert info.module.NAME == name
        low, high = info.observation_bounds(info.make())
        assert low.shape == high.shape == (info.obs_size,)
        assert info.default_features().dim == info.obs_size


def test_a_module_without_the_protocol_is_refused_with_what_is_missing():
    module = types.ModuleType("half_a_task")
    module.NAME = "half"
    with pytest.raises(ValueError, match=r"missing function initial\(params, rng, state\); missing function transition"):
        register_task(module)
    assert "half" not in TASKS


def test_unknown_tasks_and_parameters_raise_instead_of_running_another_task():
    spec = EnsembleSpec(GREEDY_SARSA[:1])
    with pytest.raises(ValueError, match="unknown task 'nope'; registered tasks: altitude, cartpole, double_integrator"):
        run_control(spec, "nope", runs=1, max_episodes=1, episode_cap=1)
    with pytest.raises(ValueError, match="has no parameter 'mass'"):
        get_task("cartpole").make(mass=2.0)
    with pytest.raises(ValueError, match="reads 4 numbers; task 'mountain_car' observes 2"):
        run_control(spec, "mountain_car", FeatureMap.boxes(), runs=1, max_episodes=1, episode_cap=1)


def test_the_compiled_loop_learns_the_new_task():
    spec = EnsembleSpec(GREEDY_SARSA, rule="wbc", exploration=ExplorationSpec(start=0.0))
    records = run_control(spec, "double_integrator", runs=4, max_episodes=100, episode_cap=1000, seed=0)
    first, last = records.steps[:, :10].mean(), records.steps[:, -10:].mean()
    # From rest at |x| ≤ 1, bang-bang control needs ≤ 20 steps; the untrained ensemble needs hundreds.
    assert first > 150 and last < 40, (first, last)
    assert records.terminated[:, -10:].all()
    assert records.episode_success(0, 99)  # SUCCESS = "goal": the last episode reached the origin


def test_the_python_path_learns_the_new_task_through_its_gymnasium_env():
    env = TaskEnv("double_integrator")
    check_env(env, skip_render_check=True)
    spec = EnsembleSpec(GREEDY_SARSA, rule="wbc", exploration=ExplorationSpec(start=0.0))
    agent = make_agent(spec, env, seed=0, features=double_integrator.default_features())
    history = train(agent, env, episodes=60, max_steps=1000)
    steps = np.array([h.steps for h in history])
    assert steps[:10].mean() > 150 and steps[-10:].mean() < 40, steps
    assert isinstance(agent, AMRLSAgent)


def test_parameters_travel_into_compiled_code():
    spec = EnsembleSpec(GREEDY_SARSA[:1], exploration=ExplorationSpec(start=0.0))
    normal = run_control(spec, "double_integrator", runs=2, max_episodes=5, episode_cap=300, seed=3)
    slow = get_task("double_integrator").make(dt=0.05)
    halved = run_control(spec, slow, runs=2, max_episodes=5, episode_cap=300, seed=3)
    assert not np.array_equal(normal.steps, halved.steps)
    env = TaskEnv(slow)
    env.reset(seed=0, options={"state": [1.0, 1.0]})
    obs, *_ = env.step(1)
    assert obs[0] == pytest.approx(1.05)  # x + dt·v with dt = 0.05


def test_gymnasium_env_and_compiled_loop_run_the_same_dynamics():
    env = gymnasium.make("amrls/CartPole-v0").unwrapped
    generic = TaskEnv("cartpole")
    for e in (env, generic):
        e.reset(seed=0)
    for action in [1, 0, 0, 1, 1, 1, 0]:
        a = env.step(action)
        b = generic.step(action)
        assert np.array_equal(a[0], b[0]) and a[1:4] == b[1:4]
