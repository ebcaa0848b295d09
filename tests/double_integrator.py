"""A toy control task written as a user would: one module that follows amrls's task protocol.

A unit mass on a line, pushed left, not at all, or right (force −1, 0, +1 for
``dt`` seconds, explicit Euler): reach the origin and stop there. It is not
part of the package; ``tests/test_protocol.py`` registers it with one line and
trains ensembles on it through the compiled control loop and ``AMRLSAgent``.
"""

import numpy as np

from amrls.envs.protocol import default_parameters, random_uniform
from amrls.utils.jit import kernel

NAME = "double_integrator"
PARAMETERS = {"dt": 0.1, "limit": 1.5, "speed_limit": 2.0, "tolerance": 0.1, "start_range": 1.0}
STATE_SIZE = OBS_SIZE = 2
N_ACTIONS = 3
ACTION_NAMES = ("push left", "coast", "push right")
SUCCESS = "goal"


def observation_bounds(params):
    return np.array([-params.limit, -params.speed_limit]), np.array([params.limit, params.speed_limit])


def default_features():
    from amrls.features import FeatureMap

    low, high = observation_bounds(default_parameters(NAME, PARAMETERS))
    return FeatureMap.tiles(low, high, n_partitions=8, n_tilings=8)


@kernel
def initial(params, rng, state):
    """At rest, x uniform in ±start_range, away from the goal."""
    x = params.start_range * (2.0 * random_uniform(rng) - 1.0)
    if abs(x) < 2 * params.tolerance:
        x = 2 * params.tolerance if x >= 0 else -2 * params.tolerance
    state[0], state[1] = x, 0.0


@kernel
def transition(params, rng, state, action, next_state):
    dt, limit, speed = params.dt, params.limit, params.speed_limit
    v = min(max(state[1] + dt * (action - 1), -speed), speed)
    x = state[0] + dt * v
    if x < -limit or x > limit:  # an inelastic wall
        x, v = (-limit if x < 0 else limit), 0.0
    next_state[0], next_state[1] = x, v


@kernel
def observation(params, state, obs):
    obs[0], obs[1] = state[0], state[1]


@kernel
def terminal(params, state):
    return bool(abs(state[0]) < params.tolerance and abs(state[1]) < params.tolerance)


@kernel
def reward(params, state, action, next_state):
    return 0.0 if terminal(params, next_state) else -1.0
