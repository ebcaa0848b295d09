"""The maze world of §5.1 as a task of the task protocol: what the control loop runs for :func:`run_maze`.

The dynamics are :mod:`amrls.envs.maze`'s (:func:`~amrls.envs.maze.maze_step`,
:func:`~amrls.envs.maze.random_free_state`,
:func:`~amrls.envs.maze.random_obstacle_state`); the maze travels as
parameters — its transition table ``next_state``, its ``blocked`` cells, the
``start`` and ``goal`` states, the two rewards — so one compiled loop serves
every maze. :meth:`MazeLayout`-to-task: :func:`maze_task`.

State and observation: the cell number (``observation_cells`` = the maze's
cells, blocked ones included), learned with ``FeatureMap.tabular``. Start: the
``start`` cell; with ``random_start = 1`` (``RANDOM_START``) a uniform free cell
that is not the goal, one number of the run's stream ("from a randomly given
initial state", §5.1.1).

Fig. 5.3's noise is an episode event (``episode_start``): at episode
``noise_start`` an obstacle goes to a uniform free cell that is neither start
nor goal (one number of the stream), and it is removed ``noise_length``
episodes later; ``noise_start = -1``: no noise. The event changes ``blocked``
and remembers its cell in ``obstacle``, the run's own copies of those arrays
(``RUN_ARRAYS``: the control loop copies them for every run).
"""

from __future__ import annotations

import numpy as np

from amrls.envs.maze import (
    ACTION_NAMES,
    DEFAULT_MAZE,
    GOAL_REWARD,
    STEP_REWARD,
    MazeLayout,
    load_maze,
    maze_step,
    random_free_state,
    random_obstacle_state,
)
from amrls.envs.protocol import Task, default_parameters, get_task, random_uniform
from amrls.utils.jit import kernel

_DEFAULT = load_maze(DEFAULT_MAZE)

# ---- the task protocol ------------------------------------------------------------------------
NAME = "maze"
PARAMETERS = {
    "next_state": np.array(_DEFAULT.next_state),  # (cells, 4): the cell each action leads to, walls applied
    "blocked": np.array(_DEFAULT.blocked),  # cells the agent cannot enter (the map's, and the noise obstacle)
    "obstacle": np.full(1, -1, dtype=np.int64),  # the noise obstacle's cell while it stands, else −1
    "start": float(_DEFAULT.start),
    "goal": float(_DEFAULT.goal),
    "step_reward": STEP_REWARD,
    "goal_reward": GOAL_REWARD,
    "random_start": 0.0,  # 1: a uniform free cell that is not the goal
    "noise_start": -1.0,  # the episode the noise obstacle appears (−1: never)
    "noise_length": 0.0,  # the episodes it stands
}
"""Parameter names and defaults: the maze of Fig. 5.1 (``amrls10x10``)."""
RANDOM_START = "random_start"
RUN_ARRAYS = ("blocked", "obstacle")
"""Parameters the run changes (the noise obstacle): each run gets its own copy."""
DEFAULT_PARAMS = default_parameters(NAME, PARAMETERS)
STATE_SIZE = OBS_SIZE = 1
N_ACTIONS = len(ACTION_NAMES)
SUCCESS = "goal"


def observation_cells(params) -> int:
    """Every cell of the maze is a cell number (blocked ones included)."""
    return int(params.next_state.shape[0])


def observation_bounds(params):
    return np.zeros(1), np.array([observation_cells(params) - 1.0])


def default_features():
    """A table over the cells."""
    from amrls.features import FeatureMap

    return FeatureMap.tabular(observation_cells(DEFAULT_PARAMS))


@kernel
def initial(params, rng, state):
    """The start cell, or with ``random_start`` a uniform free cell that is not the goal (one number)."""
    if params.random_start == 0.0:
        state[0] = params.start
    else:
        state[0] = random_free_state(params.blocked, int(params.goal), random_uniform(rng))


@kernel
def transition(params, rng, state, action, next_state):
    """:func:`~amrls.envs.maze.maze_step`: deterministic, so ``rng`` is not read."""
    s, _, _ = maze_step(params.next_state, params.blocked, int(params.goal), int(state[0]), action, 0.0, 0.0)
    next_state[0] = s


@kernel
def observation(params, state, obs):
    """The agent sees its cell number."""
    obs[0] = state[0]


@kernel
def terminal(params, state):
    """The goal ends the episode."""
    return state[0] == params.goal


@kernel
def reward(params, state, action, next_state):
    """``goal_reward`` for the step into the goal, ``step_reward`` for every other (as ``maze_step`` pays)."""
    return params.goal_reward if terminal(params, next_state) else params.step_reward


@kernel
def episode_start(params, rng, episode):
    """Fig. 5.3's noise obstacle: placed at episode ``noise_start`` (one number), removed ``noise_length`` later."""
    if params.noise_start >= 0.0 and episode == params.noise_start:
        cell = random_obstacle_state(params.blocked, int(params.start), int(params.goal), random_uniform(rng))
        params.blocked[cell] = True
        params.obstacle[0] = cell
    cell = params.obstacle[0]
    if cell >= 0 and episode == params.noise_start + params.noise_length:
        params.blocked[cell] = False
        params.obstacle[0] = -1


def maze_task(maze: MazeLayout, *, random_start: bool = False, noise: tuple[int, int] | None = None,
              rewards: tuple[float, float] = (STEP_REWARD, GOAL_REWARD)) -> Task:
    """``maze`` as a :class:`~amrls.envs.protocol.Task` of this module (``noise=(first_episode, duration)``)."""
    noise_start, noise_length = noise if noise is not None else (-1, 0)
    return get_task(NAME).make(
        next_state=np.array(maze.next_state), blocked=np.array(maze.blocked), obstacle=np.full(1, -1, np.int64),
        start=maze.start, goal=maze.goal, step_reward=rewards[0], goal_reward=rewards[1],
        random_start=float(random_start), noise_start=noise_start, noise_length=noise_length)
