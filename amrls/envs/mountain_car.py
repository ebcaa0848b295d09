"""Mountain car problem of dissertation §5.4 (Fig. 5.11, Eq. 5.4): compiled dynamics.

Model
-----
An underpowered car in a valley must rock back and forth to build up
momentum and reach the top of the right slope. Eq. (5.4)::

    x_dot(t+1) = bound2[x_dot(t) + 0.001 a_t - 0.0025 cos(3 x(t))]
    x(t+1)     = bound1[x(t) + x_dot(t+1)]

with ``bound1 = [-1.2, 0.5]`` (:data:`MIN_POSITION`, :data:`MAX_POSITION`)
and ``bound2 = [-0.07, 0.07]`` (:data:`MAX_SPEED`); the position is updated
with the *new* velocity.

Conventions and choices
-----------------------
* Actions ``0, 1, 2`` mean ``a_t = -1, 0, +1`` (full throttle left, coast,
  full throttle right; :data:`REVERSE`, :data:`COAST`, :data:`FORWARD`),
  i.e. ``a_t = action - 1`` — Gymnasium's ``MountainCar`` encoding.
* Left wall: when the position is clipped at ``-1.2`` while the velocity is
  negative, the velocity is set to 0 (the car stops at an inelastic wall).
  Eq. (5.4) does not say this; Sutton & Barto's mountain car (Example 10.1)
  and Gymnasium do it, and so do we.
* Goal: the top of the mountain, ``x(t+1) >= 0.5`` (:data:`GOAL_POSITION`);
  with ``bound1`` this means ``x(t+1) == 0.5``. The episode ends there.
* Reward (§5.4.1): "-1 at each time step except at the state where
  ``x_t = 0.5`` ... the reward is 0" — :data:`STEP_REWARD` ``= -1`` for every
  step that does not reach the goal, :data:`GOAL_REWARD` ``= 0`` for the step
  that does (:func:`reward`). Gymnasium pays -1 on every step,
  the last one included.
* Start: the dissertation does not give it; we use Gymnasium's (and Sutton
  & Barto's), ``x ~ U[-0.6, -0.4]``, ``v = 0`` (:func:`initial`,
  which takes the uniform number so the caller owns the random stream).
* Step cap: Eq. (5.4) has no time limit (Gymnasium truncates at 200 steps).
  :data:`MAX_EPISODE_STEPS` ``= 10_000`` is the cap of the Gymnasium
  registration ``amrls/MountainCar-v0``; the learning experiments set their
  own caps.

Differences from Gymnasium's ``MountainCar-v0``: it clips the position at
0.6 rather than 0.5 and terminates at ``x >= 0.5`` (with ``v >= 0``, which
always holds on arrival), and its reward on the goal step is -1. Below the
goal the two models are the same, step for step.

Task protocol (:mod:`amrls.envs.protocol`): the constants below are the
defaults of :data:`PARAMETERS`, and every compiled function reads them by
name from ``params``; the Gymnasium wrapper
:class:`amrls.envs.classic_gym.MountainCarEnv` and the compiled control loop
execute these same functions.
"""

from __future__ import annotations

import math

import numpy as np

from amrls.envs.protocol import default_parameters, random_uniform
from amrls.utils.jit import kernel

# Eq. (5.4).
MIN_POSITION = -1.2
"""Lower end of bound1 (the left wall)."""
MAX_POSITION = 0.5
"""Upper end of bound1 (the top of the mountain)."""
MAX_SPEED = 0.07
"""bound2 = [-MAX_SPEED, MAX_SPEED]."""
FORCE = 0.001
"""Velocity change per step from the throttle, times ``a_t``."""
GRAVITY = 0.0025
"""Coefficient of the ``-cos(3x)`` gravity term."""
GOAL_POSITION = 0.5
"""The episode ends when ``x >= GOAL_POSITION``."""

# §5.4.1.
STEP_REWARD = -1.0
"""Reward of a step that does not reach the goal."""
GOAL_REWARD = 0.0
"""Reward of the step that reaches the goal."""

START_LOW, START_HIGH = -0.6, -0.4
"""Start position uniform in ``[START_LOW, START_HIGH)``, velocity 0 (Gymnasium's choice)."""
MAX_EPISODE_STEPS = 10_000
"""Step cap of ``amrls/MountainCar-v0`` (the dissertation sets none)."""

REVERSE, COAST, FORWARD = 0, 1, 2
N_ACTIONS = 3


# ---- the task protocol ------------------------------------------------------------------------
NAME = "mountain_car"
PARAMETERS = {
    "min_position": MIN_POSITION,
    "max_position": MAX_POSITION,
    "max_speed": MAX_SPEED,
    "force": FORCE,
    "gravity": GRAVITY,
    "goal_position": GOAL_POSITION,
    "step_reward": STEP_REWARD,
    "goal_reward": GOAL_REWARD,
    "start_low": START_LOW,
    "start_high": START_HIGH,
    "random_start": 0.0,  # 1: start anywhere in the state box (exploring starts) instead of [start_low, start_high)
}
"""Parameter names and defaults (Eq. 5.4, §5.4.1)."""
RANDOM_START = "random_start"
DEFAULT_PARAMS = default_parameters(NAME, PARAMETERS)
"""The default parameters."""
STATE_SIZE = OBS_SIZE = 2
ACTION_NAMES = ("reverse", "coast", "forward")
SUCCESS = "goal"


def observation_bounds(params):
    """Eq. (5.4)'s bound1 for ``x`` and bound2 for ``v``."""
    return (np.array([params.min_position, -params.max_speed]),
            np.array([params.max_position, params.max_speed]))


def default_features():
    """The dissertation's tile coding, (N_t, N_p) = (10, 9) (§5.4.1)."""
    from amrls.features import FeatureMap

    low, high = observation_bounds(DEFAULT_PARAMS)
    return FeatureMap.tiles(low, high, n_partitions=9, n_tilings=10)


@kernel
def mountain_car_step(params, x, v, action):
    """One time step of Eq. (5.4).

    Parameters
    ----------
    params : float64 array
        The task's parameters (:data:`PARAMETERS`, read by name).
    x, v : float
        Position in ``[-1.2, 0.5]`` and velocity in ``[-0.07, 0.07]``.
    action : int
        ``0``, ``1`` or ``2`` for ``a_t = -1, 0, +1``. Not range checked, for
        speed.

    Returns
    -------
    x, v : float
        New position ``bound1[x + v']`` and velocity
        ``v' = bound2[v + 0.001 a_t - 0.0025 cos(3x)]``; ``v' = 0`` if the car
        hit the left wall (``x' == -1.2`` with ``v' < 0``).
    reached_goal : bool
        ``x' >= 0.5``: the episode terminates.
    """
    min_position, max_position, max_speed = params.min_position, params.max_position, params.max_speed
    # Same association as Gymnasium, v + (a·F + cos·(-G)), so the two agree bit for bit.
    v = v + ((action - 1) * params.force + math.cos(3.0 * x) * (-params.gravity))
    if v < -max_speed:
        v = -max_speed
    elif v > max_speed:
        v = max_speed
    x = x + v
    if x < min_position:
        x = min_position
    elif x > max_position:
        x = max_position
    if x == min_position and v < 0.0:
        v = 0.0
    return x, v, bool(x >= params.goal_position)


@kernel
def initial_draws(params):
    """One uniform number for the standard start, two for a start anywhere in the box."""
    return 2 if params.random_start != 0.0 else 1


@kernel
def initial(params, rng, state):
    """``x = low + (high − low)·u``, ``v = 0`` (numpy's ``Generator.uniform`` formula, so Gymnasium's start
    for the same number); with ``random_start``, ``x ~ U[−1.2, 0.5)``, ``v ~ U[−0.07, 0.07)`` (Sutton &
    Barto's exploring starts; the dissertation does not say where its episodes start). The numbers come
    from ``rng``, ``x``'s first."""
    if params.random_start != 0.0:
        low, high, speed = params.min_position, params.max_position, params.max_speed
        state[0] = low + (high - low) * random_uniform(rng)
        state[1] = -speed + 2.0 * speed * random_uniform(rng)
    else:
        low, high = params.start_low, params.start_high
        state[0] = low + (high - low) * random_uniform(rng)
        state[1] = 0.0


@kernel
def transition(params, rng, state, action, next_state):
    """:func:`mountain_car_step` over state arrays (deterministic: ``rng`` is not read)."""
    x, v, _ = mountain_car_step(params, state[0], state[1], action)
    next_state[0], next_state[1] = x, v


@kernel
def observation(params, state, obs):
    """The agent sees ``(x, v)``."""
    obs[0], obs[1] = state[0], state[1]


@kernel
def terminal(params, state):
    """The top of the mountain, ``x >= 0.5``, ends the episode."""
    return bool(state[0] >= params.goal_position)


@kernel
def reward(params, state, action, next_state):
    """Reward of §5.4.1: 0 on the step that reaches the goal, −1 otherwise."""
    return params.goal_reward if terminal(params, next_state) else params.step_reward
