"""A toy control task written as a user would: one module that follows amrls's task protocol.

A unit mass on a line, pushed left, not at all, or right (force −1, 0, +1 for
``dt`` seconds, explicit Euler): reach the origin and stop there. It is not
part of the package; ``tests/test_protocol.py`` registers it with one line and
trains ensembles on it through the compiled control loop and ``AMRLSAgent``.
"""

import numpy as np

from amrls.utils.jit import kernel

NAME = "double_integrator"
PARAMETERS = {"dt": 0.1, "limit": 1.5, "speed_limit": 2.0, "tolerance": 0.1, "start_range": 1.0}
P_DT, P_LIMIT, P_SPEED, P_TOLERANCE, P_START = range(len(PARAMETERS))
STATE_SIZE = OBS_SIZE = 2
N_ACTIONS = 3
ACTION_NAMES = ("push left", "coast", "push right")
SUCCESS = "goal"


def observation_bounds(params):
    return np.array([-params[P_LIMIT], -params[P_SPEED]]), np.array([params[P_LIMIT], params[P_SPEED]])


def default_features():
    from amrls.features import FeatureMap

    low, high = observation_bounds(np.array(list(PARAMETERS.values())))
    return FeatureMap.tiles(low, high, n_partitions=8, n_tilings=8)


@kernel
def initial_draws(params):
    return 1


@kernel
def initial(params, u, state):
    """At rest, x uniform in ±start_range, away from the goal."""
    x = params[P_START] * (2.0 * u[0] - 1.0)
    if abs(x) < 2 * params[P_TOLERANCE]:
        x = 2 * params[P_TOLERANCE] if x >= 0 else -2 * params[P_TOLERANCE]
    state[0], state[1] = x, 0.0


@kernel
def transition(params, state, action, next_state):
    dt, limit, speed = params[P_DT], params[P_LIMIT], params[P_SPEED]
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
    return bool(abs(state[0]) < params[P_TOLERANCE] and abs(state[1]) < params[P_TOLERANCE])


@kernel
def reward(params, state, action, next_state):
    return 0.0 if terminal(params, next_state) else -1.0
