"""Cart-pole balancing system of dissertation §5.3 (Fig. 5.7, Eqs. 5.2-5.3, Table 5.7): compiled dynamics.

Model
-----
A pole hinged on a cart that moves on a frictionless track; the controller
pushes the cart left or right with a force of fixed magnitude. The equations
of motion are the dissertation's Eqs. (5.2)-(5.3), which are those of Barto,
Sutton & Anderson (1983) and of Gymnasium's ``CartPole``::

    theta_acc = (m g sin(th) - cos(th) [F + m_p l th_dot^2 sin(th)])
                / ((4/3) m l - m_p l cos^2(th))                        (5.2)
    x_acc     = (F + m_p l [th_dot^2 sin(th) - theta_acc cos(th)]) / m  (5.3)

with the constants of Table 5.7: ``l = 0.5`` m (:data:`POLE_HALF_LENGTH`,
the *half* length of the pole, as in Barto et al. and Gymnasium, where the
table says "the length of the pole"), ``m_p = 0.1`` kg (:data:`POLE_MASS`),
``m = 1.1`` kg the mass of cart and pole together (:data:`TOTAL_MASS`, so the
cart weighs 1.0 kg), ``F = 10`` N (:data:`FORCE_MAG`) and ``g = 9.8`` m/s²
(:data:`GRAVITY`). :func:`cartpole_step` evaluates Eq. (5.2) with numerator
and denominator divided by ``m`` — the algebraic form of Sutton's ``pole.c``
and of Gymnasium — so that it agrees with Gymnasium's implementation to the
last bit, not just to rounding.

Discretisation (§5.3.1): semi-implicit Euler with sample time
``TAU = 0.02`` s (:data:`TAU`): first the velocities from the accelerations,
then the positions from the *new* velocities::

    x_dot(k+1)  = x_dot(k)  + TAU * x_acc(k)
    x(k+1)      = x(k)      + TAU * x_dot(k+1)
    th_dot(k+1) = th_dot(k) + TAU * theta_acc(k)
    th(k+1)     = th(k)     + TAU * th_dot(k+1)

(The dissertation writes the accelerations with index ``k+1``; they can only
be computed from the state at ``k``, which is what Gymnasium's
``kinematics_integrator="semi-implicit euler"`` does too.)

Conventions
-----------
* Action ``0`` pushes the cart left (force ``-F``), ``1`` pushes it right
  (``+F``) — Gymnasium's convention (:data:`PUSH_LEFT`, :data:`PUSH_RIGHT`).
* Angles in radians, ``theta > 0`` when the pole leans right (towards
  ``+x``); a push to the right therefore makes the pole fall back to the
  left (``theta_acc < 0`` from the upright rest state).
* Failure ("out of control", §5.3.1) when ``|theta| > 12°``
  (:data:`THETA_THRESHOLD` ``= 12·2π/360`` rad) or ``|x| > 2.4`` m
  (:data:`X_THRESHOLD`), tested on the new state.
* Reward (§5.3.1): :data:`BALANCED_REWARD` ``= 0`` while balanced,
  :data:`FAILURE_REWARD` ``= -2`` on the failing step
  (:func:`reward`). Gymnasium pays +1 per step by default, or 0 and
  -1 with ``sutton_barto_reward=True``; Barto et al. use -1 on failure.
* Start (§5.3.1): every episode starts at ``x = x_dot = theta = theta_dot = 0``
  (:data:`START_STATE`). Gymnasium instead draws each variable uniformly in
  ``±0.05`` (:data:`RANDOM_START_HALF_WIDTH`, :func:`cartpole_random_start`).
* A run ends in success when the pole stays balanced for
  :data:`SUCCESS_STEPS` ``= 100_000`` consecutive steps, in failure after
  :data:`MAX_FAILURES` ``= 1_000`` failed episodes (§5.3.1); those counts
  belong to the training loop, not to the dynamics.

Task protocol (:mod:`amrls.envs.protocol`): the constants below are the
defaults of :data:`PARAMETERS`, and every compiled function reads them by
name from ``params`` (``params.gravity``), so a variant (a heavier pole, a
random start) is different parameters, not different code. The
Gymnasium wrapper :class:`amrls.envs.classic_gym.CartPoleEnv` and the
compiled control loop execute these same functions.
"""

from __future__ import annotations

import math

import numpy as np

from amrls.envs.protocol import default_parameters, random_uniform
from amrls.utils.jit import kernel

# Table 5.7.
GRAVITY = 9.8
"""g, m/s²."""
POLE_MASS = 0.1
"""m_p, kg."""
TOTAL_MASS = 1.1
"""m, the mass of cart and pole, kg (cart 1.0 kg)."""
POLE_HALF_LENGTH = 0.5
"""l, m: half the pole's length (distance from the hinge to the pole's centre of mass)."""
FORCE_MAG = 10.0
"""F, N: magnitude of the push."""

# §5.3.1.
TAU = 0.02
"""Sample time of the Euler discretisation, s."""
THETA_THRESHOLD = 12 * 2 * math.pi / 360
"""Failure angle, rad (12°); the pole fails when ``|theta| > THETA_THRESHOLD``."""
X_THRESHOLD = 2.4
"""Failure position, m; the cart fails when ``|x| > X_THRESHOLD``."""
BALANCED_REWARD = 0.0
"""Reward of a step that leaves the system balanced."""
FAILURE_REWARD = -2.0
"""Reward of the step on which the system fails."""
START_STATE = (0.0, 0.0, 0.0, 0.0)
"""``(x, x_dot, theta, theta_dot)`` at the start of every episode."""
SUCCESS_STEPS = 100_000
"""Consecutive balanced steps that make a training run successful."""
MAX_FAILURES = 1_000
"""Failed episodes after which a training run has failed."""
RANDOM_START_HALF_WIDTH = 0.05
"""Gymnasium's random start: each state variable uniform in ``±0.05``."""

PUSH_LEFT, PUSH_RIGHT = 0, 1

# ---- the task protocol ------------------------------------------------------------------------
NAME = "cartpole"
PARAMETERS = {
    "gravity": GRAVITY,
    "pole_mass": POLE_MASS,
    "total_mass": TOTAL_MASS,
    "pole_half_length": POLE_HALF_LENGTH,
    "force": FORCE_MAG,
    "tau": TAU,
    "x_threshold": X_THRESHOLD,
    "theta_threshold": THETA_THRESHOLD,
    "balanced_reward": BALANCED_REWARD,
    "failure_reward": FAILURE_REWARD,
    "random_start": 0.0,  # 1: Gymnasium's start, each variable uniform in ±random_start_half_width
    "random_start_half_width": RANDOM_START_HALF_WIDTH,
}
"""Parameter names and defaults (Table 5.7, §5.3.1)."""
RANDOM_START = "random_start"
DEFAULT_PARAMS = default_parameters(NAME, PARAMETERS)
"""The default parameters."""
STATE_SIZE = OBS_SIZE = 4
N_ACTIONS = 2
ACTION_NAMES = ("push left", "push right")
SUCCESS = "balance"


def observation_bounds(params):
    """Gymnasium's CartPole bounds: twice the failure thresholds for ``x`` and ``theta``, unbounded velocities."""
    high = np.array([2 * params.x_threshold, np.inf, 2 * params.theta_threshold, np.inf])
    return -high, high


def default_features():
    """Barto, Sutton & Anderson's 162 boxes (§5.3.1)."""
    from amrls.features import FeatureMap

    return FeatureMap.boxes()


@kernel
def cartpole_failed(params, x, theta):
    """Whether the state is out of control (§5.3.1): ``|x| > 2.4`` or ``|theta| > 12°``."""
    x_limit, theta_limit = params.x_threshold, params.theta_threshold
    return bool(x < -x_limit or x > x_limit or theta < -theta_limit or theta > theta_limit)


@kernel
def cartpole_step(params, x, x_dot, theta, theta_dot, action):
    """One sample period of the cart-pole system, Eqs. (5.2)-(5.3) + §5.3.1's semi-implicit Euler.

    Parameters
    ----------
    params : float64 array
        The task's parameters (:data:`PARAMETERS`, read by name).
    x, x_dot, theta, theta_dot : float
        Cart position (m), cart velocity (m/s), pole angle (rad, positive
        leaning right), pole angular velocity (rad/s).
    action : int
        ``1`` pushes right (``+F``); anything else (i.e. ``0``) pushes left
        (``-F``). Not range checked, for speed.

    Returns
    -------
    x, x_dot, theta, theta_dot : float
        The state ``TAU`` seconds later.
    failed : bool
        :func:`cartpole_failed` of the new state.
    """
    force = params.force if action == 1 else -params.force
    return cartpole_pushed(params, x, x_dot, theta, theta_dot, force)


@kernel
def cartpole_pushed(params, x, x_dot, theta, theta_dot, force):
    """:func:`cartpole_step` under any force ``force`` (N, signed), not only the task's ±F."""
    gravity, pole_mass, total_mass = params.gravity, params.pole_mass, params.total_mass
    half_length, tau = params.pole_half_length, params.tau
    pole_mass_length = pole_mass * half_length
    cos_theta = math.cos(theta)
    sin_theta = math.sin(theta)
    # Eq. (5.2) with numerator and denominator divided by m (pole.c / Gymnasium form).
    temp = (force + pole_mass_length * (theta_dot * theta_dot) * sin_theta) / total_mass
    theta_acc = (gravity * sin_theta - cos_theta * temp) / (
        half_length * (4.0 / 3.0 - pole_mass * (cos_theta * cos_theta) / total_mass)
    )
    # Eq. (5.3).
    x_acc = temp - pole_mass_length * theta_acc * cos_theta / total_mass
    # Semi-implicit Euler: velocities first, positions from the new velocities.
    x_dot = x_dot + tau * x_acc
    x = x + tau * x_dot
    theta_dot = theta_dot + tau * theta_acc
    theta = theta + tau * theta_dot
    return x, x_dot, theta, theta_dot, cartpole_failed(params, x, theta)


@kernel
def cartpole_random_start(params, u0, u1, u2, u3):
    """Gymnasium's random start: map four ``u ~ U[0, 1)`` to ``(x, x_dot, theta, theta_dot)`` in ``±0.05``.

    Computed as ``low + (high - low) * u``, the formula of numpy's
    ``Generator.uniform``, so the same uniform numbers give Gymnasium's
    start state exactly. The dissertation's episodes start at
    :data:`START_STATE` instead.
    """
    low = -params.random_start_half_width
    width = params.random_start_half_width - low
    return low + width * u0, low + width * u1, low + width * u2, low + width * u3


@kernel
def initial_draws(params):
    """Four uniform numbers for Gymnasium's random start, none for §5.3.1's rest state."""
    return 4 if params.random_start != 0.0 else 0


@kernel
def initial(params, rng, state):
    """At rest (§5.3.1), or Gymnasium's ±0.05 start with ``random_start`` (four numbers from ``rng``, in order)."""
    if params.random_start != 0.0:
        u0 = random_uniform(rng)
        u1 = random_uniform(rng)
        u2 = random_uniform(rng)
        u3 = random_uniform(rng)
        state[0], state[1], state[2], state[3] = cartpole_random_start(params, u0, u1, u2, u3)
    else:
        state[0], state[1], state[2], state[3] = 0.0, 0.0, 0.0, 0.0


@kernel
def transition(params, rng, state, action, next_state):
    """:func:`cartpole_step` over state arrays (deterministic: ``rng`` is not read)."""
    x, x_dot, theta, theta_dot, _ = cartpole_step(params, state[0], state[1], state[2], state[3], action)
    next_state[0], next_state[1], next_state[2], next_state[3] = x, x_dot, theta, theta_dot


@kernel
def observation(params, state, obs):
    """The agent sees the whole state ``(x, x_dot, theta, theta_dot)``."""
    for j in range(4):
        obs[j] = state[j]


@kernel
def terminal(params, state):
    """Failure (§5.3.1) ends the episode."""
    return cartpole_failed(params, state[0], state[2])


@kernel
def reward(params, state, action, next_state):
    """Reward of §5.3.1: −2 on the failing step, 0 otherwise."""
    return params.failure_reward if terminal(params, next_state) else params.balanced_reward
