"""A finite MDP given by its tables, as a task of the task protocol: Gymnasium's toy-text tasks in the compiled loop.

The model travels as array parameters (:mod:`amrls.envs.protocol`): outcome
``k`` of action ``a`` in state ``s`` has cumulative probability ``cum[s, a, k]``,
next state ``nxt[s, a, k]``, reward ``rew[s, a, k]`` and ``done[s, a, k]``
(terminated); ``n_out[s, a]`` outcomes; a start is drawn from ``start_cum``
(cumulative). :class:`amrls.runner.budget.TabularMDP` reads them from a
Gymnasium toy-text env (``env.unwrapped.P``: FrozenLake, Taxi, CliffWalking)
and makes the task (:meth:`~amrls.runner.budget.TabularMDP.task`).

Each step draws one uniform number of the run's stream and takes the first
outcome whose cumulative probability is above it — what Gymnasium's ``step``
does (``categorical_sample`` of the same table) with amrls's streams instead of
NumPy's. The state is ``[s, done, reward]``: the flag and the reward belong to
the outcome drawn, not to the state ``s`` alone (in CliffWalking a step into the
cliff and back to the start is not the start), so :func:`terminal` and
:func:`reward` read them from the state the transition wrote. The agent
observes ``s`` (``observation_cells``: the table's states).

The number of actions is a compile-time constant of a task (``N_ACTIONS``), so
there is one registered task per action count, ``tabular_<n>a``
(:func:`tabular_task`), all over the functions of this module.
"""

from __future__ import annotations

import sys
import types as pytypes

import numpy as np

from amrls.envs.protocol import TASKS, default_parameters, random_uniform, register_task
from amrls.utils.jit import kernel

NAME = "tabular"


def placeholder_tables(n_actions: int) -> dict[str, np.ndarray]:
    """The tables of one state where every action ends the episode: the defaults (a task is made with a model's)."""
    return {
        "cum": np.ones((1, n_actions, 1)),
        "nxt": np.zeros((1, n_actions, 1), dtype=np.int64),
        "rew": np.zeros((1, n_actions, 1)),
        "done": np.ones((1, n_actions, 1), dtype=np.bool_),
        "n_out": np.ones((1, n_actions), dtype=np.int64),
        "start_cum": np.ones(1),
    }


PARAMETERS = placeholder_tables(1)
"""The tables, by name (:func:`placeholder_tables` of one action)."""
DEFAULT_PARAMS = default_parameters(NAME, PARAMETERS)
STATE_SIZE = 3  # s, done, reward of the outcome drawn
OBS_SIZE = 1
N_ACTIONS = 1
ACTION_NAMES = ("a0",)
SUCCESS = "goal"


def observation_cells(params) -> int:
    return int(params.cum.shape[0])


def observation_bounds(params):
    return np.zeros(1), np.array([observation_cells(params) - 1.0])


def default_features():
    from amrls.features import FeatureMap

    return FeatureMap.tabular(observation_cells(DEFAULT_PARAMS))


@kernel(inline="always")
def draw(cum, n, u):
    """The first index ``k < n`` with ``u < cum[k]`` (the last one if rounding leaves ``u`` above them all)."""
    for k in range(n - 1):
        if u < cum[k]:
            return k
    return n - 1


@kernel
def initial(params, rng, state):
    """A start state drawn from ``start_cum`` (one number)."""
    state[0] = draw(params.start_cum, params.start_cum.shape[0], random_uniform(rng))
    state[1] = 0.0
    state[2] = 0.0


@kernel
def transition(params, rng, state, action, next_state):
    """The outcome of ``P[s][a]`` below one uniform number: its next state, done flag and reward."""
    s = int(state[0])
    j = draw(params.cum[s, action], params.n_out[s, action], random_uniform(rng))
    next_state[0] = params.nxt[s, action, j]
    next_state[1] = 1.0 if params.done[s, action, j] else 0.0
    next_state[2] = params.rew[s, action, j]


@kernel
def observation(params, state, obs):
    obs[0] = state[0]


@kernel
def terminal(params, state):
    return bool(state[1] != 0.0)


@kernel
def reward(params, state, action, next_state):
    return next_state[2]


def tabular_task(n_actions: int):
    """The registered task ``tabular_<n_actions>a``: this module's functions with ``n_actions`` actions."""
    name = f"tabular_{n_actions}a"
    if name in TASKS:
        return TASKS[name]
    module = pytypes.ModuleType(f"{__name__}.{name}", f"A finite MDP of {n_actions} actions ({__name__}).")
    this = sys.modules[__name__]
    for key in ("STATE_SIZE", "OBS_SIZE", "SUCCESS", "observation_cells", "observation_bounds",
                "default_features", "initial", "transition", "observation", "terminal", "reward"):
        setattr(module, key, getattr(this, key))
    module.NAME = name
    module.PARAMETERS = placeholder_tables(n_actions)
    module.N_ACTIONS = n_actions
    module.ACTION_NAMES = tuple(f"a{a}" for a in range(n_actions))
    # Its functions are this module's: the fingerprint is this module's source and the action count, the same
    # in every process (so the compiled loop's cache is shared).
    module.FINGERPRINT_SOURCE = (this, str(n_actions))
    return register_task(module)
