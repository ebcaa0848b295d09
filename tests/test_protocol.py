"""The task protocol (amrls.envs.protocol): a new control task is one module and one registration line."""

from __future__ import annotations

import types

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from numba import njit

import double_integrator
from amrls import AMRLSAgent, EnsembleSpec, LearnerSpec
from amrls.envs import TASKS, TaskEnv, check_task, get_task, register_task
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


# ---- protocol v2: named parameters, the run's stream, cells, declared random starts, check_task ----------------


def variant(name: str, **changes) -> types.ModuleType:
    """A copy of the toy task module with some names replaced (``None`` deletes one)."""
    module = types.ModuleType(name)
    for key, value in vars(double_integrator).items():
        if not key.startswith("__"):
            setattr(module, key, value)
    module.NAME = name
    for key, value in changes.items():
        if value is None:
            delattr(module, key)
        else:
            setattr(module, key, value)
    return module


def test_the_toy_task_passes_check_task():
    assert check_task(double_integrator) == []


def test_check_task_names_a_missing_function():
    assert check_task(variant("no_reward", reward=None)) == [
        "missing function reward(params, state, action, next_state)"]


def test_check_task_names_a_function_of_the_first_protocol():
    @njit
    def transition(params, state, action, next_state):  # v1: no stream
        next_state[:] = state

    problems = check_task(variant("old", transition=transition))
    assert problems == ["transition takes 4 arguments; the protocol passes 5: "
                        "transition(params, rng, state, action, next_state)"]


def test_check_task_names_a_wrong_return_arity():
    @njit
    def reward(params, state, action, next_state):
        return -1.0, False

    @njit
    def transition(params, rng, state, action, next_state):
        next_state[:] = state
        return next_state[0]

    problems = check_task(variant("two_returns", reward=reward))
    assert problems == ["reward(params, state, action, next_state) must return a number, got (-1.0, False)"]
    problems = check_task(variant("returns_state", transition=transition))
    assert len(problems) == 1 and problems[0].startswith("transition(params, rng, state, action, next_state) "
                                                         "returns ") and "returns nothing" in problems[0]


def test_check_task_names_an_observation_outside_its_space():
    @njit
    def observation(params, state, obs):
        obs[0], obs[1] = state[0] + 10.0, state[1]

    problems = check_task(variant("outside", observation=observation))
    assert len(problems) == 1 and problems[0].startswith("observation [") and "outside observation_bounds" in \
        problems[0]


def test_check_task_names_parameters_without_names():
    problems = check_task(variant("positional", PARAMETERS=[0.1, 1.5, 2.0, 0.1, 1.0]))
    assert problems == ["parameters without names: PARAMETERS must map each name to its default, got a list"]
    problems = check_task(variant("bad_name", PARAMETERS={**double_integrator.PARAMETERS, "2x": 1.0}))
    assert problems == ["parameter name '2x' is not a name (an identifier not starting with '_')"]
    with pytest.raises(ValueError, match="parameters without names"):
        register_task(variant("positional_too", PARAMETERS=[0.1]))


def test_check_task_names_a_task_that_is_not_a_function_of_its_stream():
    hidden = np.random.default_rng(0)

    def transition(params, rng, state, action, next_state):  # draws from a generator of its own
        next_state[0] = state[0] + 0.01 * hidden.standard_normal()
        next_state[1] = state[1]

    problems = check_task(variant("hidden_generator", transition=transition))
    assert problems == ["not a function of its random stream: two runs from the same stream and actions differ "
                        "(draw only from rng, keep no state outside the state array)"]


def test_check_task_names_a_start_that_reads_other_than_initial_draws():
    @njit
    def initial_draws(params):
        return 2

    problems = check_task(variant("draws", initial_draws=initial_draws))
    assert problems == ["initial reads 1 numbers; initial_draws(params) says 2"]


def test_parameters_are_read_by_name_so_reordering_them_moves_nothing():
    reordered = variant("reordered", PARAMETERS=dict(reversed(list(double_integrator.PARAMETERS.items()))))
    register_task(reordered)
    spec = EnsembleSpec(GREEDY_SARSA[:1], exploration=ExplorationSpec(start=0.0))
    a = run_control(spec, "double_integrator", runs=2, max_episodes=5, episode_cap=300, seed=3)
    b = run_control(spec, "reordered", runs=2, max_episodes=5, episode_cap=300, seed=3)
    assert np.array_equal(a.steps, b.steps) and np.array_equal(a.returns, b.returns)
    task = get_task("reordered").make(dt=0.05)
    assert task.params.dt == 0.05 and task.params._fields[0] == "start_range"


def test_random_start_needs_a_declared_random_start():
    spec = EnsembleSpec(GREEDY_SARSA[:1])
    with pytest.raises(ValueError, match=r"task 'double_integrator' has no random start \(its module declares no "
                                         r"RANDOM_START\); run it with random_start=False"):
        run_control(spec, "double_integrator", runs=1, max_episodes=1, episode_cap=1, random_start=True)
    with pytest.raises(ValueError, match="RANDOM_START names 'nope', which is not one of PARAMETERS"):
        register_task(variant("bad_start", RANDOM_START="nope"))


def test_a_tabular_map_on_a_continuous_task_is_refused_with_the_reason():
    spec = EnsembleSpec(GREEDY_SARSA[:1])
    with pytest.raises(ValueError, match=r"feature map tabular\(11\) reads a cell number, but task 'double_integrator' "
                                         r"observes 2 continuous numbers \(it declares no observation_cells\)"):
        run_control(spec, "double_integrator", FeatureMap.tabular(11), runs=1, max_episodes=1, episode_cap=1)
    with pytest.raises(ValueError, match=r"tabular\(11\) has 11 states; task 'slippery_grid' observes 25 cells"):
        run_control(spec, "slippery_grid", FeatureMap.tabular(11), runs=1, max_episodes=1, episode_cap=1)


def test_array_parameters_are_checked_by_name():
    info = get_task("slippery_grid")
    with pytest.raises(ValueError, match="parameter 'layout' must have 2 dimensions, got shape"):
        info.make(layout=[0, 0, 2])
    small = info.make(layout=[[0, 2]], start_cell=0)
    assert small.params.layout.dtype == np.int64 and TaskEnv(small).observation_space.n == 2


def test_gymnasiums_toy_text_tables_run_through_run_control():
    from amrls.runner.budget import TabularMDP

    mdp = TabularMDP.from_gymnasium("FrozenLake-v1", is_slippery=False)
    task = mdp.task()
    assert task.name == "tabular_4a" and check_task(task.info.module) == []
    spec = EnsembleSpec((LearnerSpec("q_lambda", alpha=0.5, gamma=0.95, lam=0.0),),
                        exploration=ExplorationSpec(start=1.0, end=0.0, rate=0.98, schedule="exponential"))
    records = run_control(spec, task, mdp.features(), runs=2, max_episodes=400, episode_cap=mdp.cap, seed=0)
    # The reward is 1 for the goal, 0 for a hole; with ε → 0 every late episode walks to the goal.
    assert (records.returns[:, -20:] == 1.0).all() and records.returns[:, :20].mean() < 0.5


def test_the_compiled_types_pickle_without_the_parameters_class():
    """A loop's on-disk cache index holds the types of every task it was compiled for; reading it must not
    import a task's module (a test file, a script), so the types pickle as names and numba types."""
    import pickle

    from numba import typeof

    task = get_task("double_integrator").make()
    data = pickle.dumps(typeof(task))
    assert b"double_integrator_params" not in data and b"tests" not in data
    assert pickle.loads(data) == typeof(task)
