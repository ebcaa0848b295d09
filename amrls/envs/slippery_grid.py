"""A slippery grid world: a stochastic tabular task of the task protocol, written as a user would write one.

Model
-----
The grid is the ``layout`` parameter, an integer array of rows × columns
cells: :data:`FREE`, :data:`WALL` or :data:`GOAL`. The agent is in one cell and
moves up, right, down or left (actions 0–3). The chosen move happens with
probability ``success`` (2/3 by default); otherwise the agent slips to one of
the two perpendicular moves, each with probability ``(1 − success)/2`` (1/6):
FrozenLake's slip (``is_slippery``: a third each for the chosen move and the
two perpendicular ones), with the chosen move twice as likely. A move into a
wall or off the grid leaves the agent where it is. Every step pays
``step_reward`` (−1) and the step into the goal ``goal_reward`` (0); the
episode ends in the goal.

One uniform number ``u`` of the run's stream decides each move: ``u <
success`` the chosen move, ``u < success + (1 − success)/2`` the move
counter-clockwise of it (left of "up"), else the one clockwise of it. So the
task is a function of its stream, as the protocol asks
(:func:`~amrls.envs.protocol.check_task`).

Observation: the cell number ``row·columns + column`` of the agent's cell
(``observation_cells`` = rows·columns, walls included), learned with the
tabular map ``FeatureMap.tabular(rows·columns)``. Start: the cell
``start_cell``; with ``random_start = 1`` (``RANDOM_START``,
``run_control(random_start=True)``) a free cell that is not the goal, uniform,
drawn from the stream.

It runs in the compiled control loop like every registered task::

    from amrls import EnsembleSpec, LearnerSpec
    from amrls.runner.control import run_control

    spec = EnsembleSpec((LearnerSpec("sarsa_lambda", alpha=0.1, gamma=0.95, lam=0.8),))
    records = run_control(spec, "slippery_grid", runs=4, max_episodes=2000, episode_cap=200, random_start=True)

``tests/test_slippery_grid.py`` checks the slip's frequencies and that the
learned greedy policy is optimal by value iteration on this model;
``benchmarks/slippery_grid.py`` measures its env-steps per second.
"""

from __future__ import annotations

import numpy as np

from amrls.envs.protocol import default_parameters, random_below, random_uniform
from amrls.utils.jit import kernel

FREE, WALL, GOAL = 0, 1, 2
"""Cell codes of ``layout``."""
UP, RIGHT, DOWN, LEFT = 0, 1, 2, 3
LAYOUT = np.array([
    [0, 0, 0, 1, 2],
    [0, 1, 0, 0, 0],
    [0, 1, 0, 1, 0],
    [0, 0, 0, 1, 0],
    [1, 0, 0, 0, 0],
], dtype=np.int64)
"""The default grid: 5 × 5, four walls, the goal in the top right corner."""

# ---- the task protocol ------------------------------------------------------------------------
NAME = "slippery_grid"
PARAMETERS = {
    "layout": LAYOUT,
    "success": 2.0 / 3.0,  # probability that the chosen move happens
    "step_reward": -1.0,
    "goal_reward": 0.0,
    "start_cell": 20.0 + 1.0,  # row 4, column 1
    "random_start": 0.0,  # 1: a free cell that is not the goal, uniform
}
"""Parameter names and defaults; ``layout`` is an array (a model travels as parameters)."""
RANDOM_START = "random_start"
DEFAULT_PARAMS = default_parameters(NAME, PARAMETERS)
STATE_SIZE = OBS_SIZE = 1
N_ACTIONS = 4
ACTION_NAMES = ("up", "right", "down", "left")
SUCCESS = "goal"


def observation_cells(params) -> int:
    """Every cell of the grid is a cell number (walls included: the table stays a plain rectangle)."""
    return int(params.layout.size)


def observation_bounds(params):
    """The cell numbers, as a box (the Gymnasium wrapper uses ``Discrete(observation_cells)``)."""
    return np.zeros(1), np.array([observation_cells(params) - 1.0])


def default_features():
    """A table over the cells."""
    from amrls.features import FeatureMap

    return FeatureMap.tabular(observation_cells(DEFAULT_PARAMS))


@kernel
def move(params, cell, direction):
    """The cell one move in ``direction`` from ``cell``; ``cell`` itself when a wall or the edge is in the way."""
    layout = params.layout
    rows, columns = layout.shape
    row, column = cell // columns, cell % columns
    if direction == UP:
        row -= 1
    elif direction == RIGHT:
        column += 1
    elif direction == DOWN:
        row += 1
    else:
        column -= 1
    if row < 0 or row >= rows or column < 0 or column >= columns or layout[row, column] == WALL:
        return cell
    return row * columns + column


@kernel
def is_goal(params, cell):
    columns = params.layout.shape[1]
    return bool(params.layout[cell // columns, cell % columns] == GOAL)


@kernel
def initial(params, rng, state):
    """``start_cell``, or with ``random_start`` a uniform free cell that is not the goal (one number)."""
    if params.random_start == 0.0:
        state[0] = params.start_cell
        return
    layout = params.layout
    columns = layout.shape[1]
    starts = 0
    for cell in range(layout.size):
        if layout[cell // columns, cell % columns] == FREE:
            starts += 1
    k = random_below(rng, starts)
    for cell in range(layout.size):
        if layout[cell // columns, cell % columns] == FREE:
            if k == 0:
                state[0] = cell
                return
            k -= 1


@kernel
def transition(params, rng, state, action, next_state):
    """The chosen move with probability ``success``, else a perpendicular one (module docstring)."""
    u = random_uniform(rng)
    slip = 0.5 * (1.0 - params.success)
    if u < params.success:
        direction = action
    elif u < params.success + slip:
        direction = (action + 3) % 4  # counter-clockwise
    else:
        direction = (action + 1) % 4  # clockwise
    next_state[0] = move(params, int(state[0]), direction)


@kernel
def observation(params, state, obs):
    """The agent sees its cell number."""
    obs[0] = state[0]


@kernel
def terminal(params, state):
    """The goal ends the episode."""
    return is_goal(params, int(state[0]))


@kernel
def reward(params, state, action, next_state):
    """``goal_reward`` for the step into the goal, ``step_reward`` for every other."""
    return params.goal_reward if terminal(params, next_state) else params.step_reward
