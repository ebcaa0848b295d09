"""Aircraft pitch control system of dissertation §5.5.1 (Table 5.14, Fig. 5.15): compiled dynamics.

Model
-----
The linearised longitudinal perturbation equations of §5.5.1 (the University
of Michigan CTMS aircraft pitch model, ctms.engin.umich.edu, "Aircraft Pitch")::

    Ẋ = A·X + B·δ_e,   X = [α, q, θ]  (rad, rad/s, rad)

    A = [[-0.313,  56.7,   0],        B = [[0.232 ],
         [-0.0139, -0.426, 0],             [0.0203],
         [ 0,      56.7,   0]]             [0     ]]

with α the angle of attack, q the pitch-rate state, θ the pitch angle and δ_e
the elevator angle (rad). Note θ̇ = 56.7·q: in this (CTMS) model q is a scaled
pitch rate, not θ̇ itself (see "The q limit" below).

Discretisation (§5.5.1): explicit Euler, ``X(k+1) = Ẋ(k)·TAU + X(k)`` with
``TAU = 0.02`` s (:func:`pitch_step`).

Actions (§5.5.1): 11 elevator angles ``δ_e = [-10, -8, …, 8, 10]°``; action i
is ``δ_e = (-10 + 2i)°`` (:data:`ELEVATOR_DEGREES`, :func:`elevator`).

Limits (§5.5.1): ``|α| ≤ 15°``, ``|q| ≤ 0.5°/s``, ``|θ| ≤ 15°``; leaving one
is a failure (limits themselves are inside).

The q limit (a reading)
~~~~~~~~~~~~~~~~~~~~~~~
The text gives q's limit as ±0.5 grad/s = 0.5°/s and Table 5.14 calls q "the
change rate of pitch angle". Taken *as written* on the model's state q
(default, ``q_limit_on_pitch_rate = 0``) the limit bounds the pitch rate
θ̇ = 56.7·q to ±28.35°/s: it is loose, and under full elevator held from rest
α leaves ±15° long before q reaches 0.5°/s (``tests/test_pitch.py``). Read
literally as a limit on the pitch rate θ̇ (Table 5.14's meaning of q;
``q_limit_on_pitch_rate = 1``), 0.5°/s on θ̇ means a 0.2 rad disturbance takes
at least 22.9 s to remove, so no controller can bring θ within 1° in the 10 s
of the default deadline. The limit value is the parameter ``q_limit`` (rad/s),
so a third reading, ±0.5 *rad*/s, is ``q_limit = 0.5``.

Episodes (§5.5.1 "success ... failure ... both end an episode")
~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~
The state the compiled functions carry is ``[α, q, θ, k]`` with k the step
count of the episode (a time stamp, so the "given time" can be a rule of the
state). The agent observes ``[α, q, e]`` with ``e = θ − θ_ref`` the pitch error
(:func:`observation`).

* Failure (:func:`failed`, terminal): a state variable leaves its limit, or
  the deadline ``reach_time`` (default 10 s: "the dynamic process is within 10
  seconds", §5.5.2) has passed and ``|e| ≥ 1°`` (``band``). So after the
  deadline θ must stay within 1°; §5.5.1's "does not come within the error
  range in a given time" is the first time this rule can bite.
* Success (``SUCCESS = "balance"``): the episode lasts
  :func:`success_steps` ``= (reach_time + hold_time)/TAU`` steps (5,500 by
  default) without failing, i.e. θ was within 1° at the deadline and stayed
  there for ``hold_time`` = 100 s. The compiled loop stops a run there
  (``run_control(..., success_steps=success_steps(params))``).

Start (a documented disturbance): ``α = q = 0``, ``θ = theta0`` (default
−0.2 rad ≈ −11.46°: the pitch has dropped by the CTMS design step), and the
reference ``theta_ref = 0``. The *step-command variant* is ``theta0 = 0,
theta_ref = 0.2``: the aircraft at rest is commanded to pitch up by 0.2 rad.
Since θ does not appear on the right-hand side of the model, the error
dynamics ``(α, q, e)`` of the two are the same step for step; only the θ limit
sees θ itself. ``random_start = 1`` draws ``θ0`` uniform in ``±|theta0|``
instead.

Reward: the dissertation gives none for the pitch task. We use the form of
its altitude reward (§5.5.2, the listing after Eq. 5.9) with the pitch error in
place of the altitude: ``failure_reward`` (−1) on failure, else
``step_reward`` (0) ``+ toward_reward`` (0.1) when ``e·ė < 0`` (the error
shrinks), ``− toward_reward`` otherwise, ``+ band_reward`` (0.1) when
``|e| < band``, ``− error_cost·|e|/theta_limit`` (0 by default; a cost on the
error, for experiments with the reward).

Task protocol (:mod:`amrls.envs.protocol`): every compiled function reads its
constants by name from ``params`` (:data:`PARAMETERS`), so a variant (the step
command, another q reading, a larger disturbance) is different parameters, not
different code.
"""

from __future__ import annotations

import math

import numpy as np

from amrls.envs.flight import GRAD, approach_reward
from amrls.envs.protocol import default_parameters, random_uniform
from amrls.utils.jit import kernel

# §5.5.1.
A_MATRIX = ((-0.313, 56.7, 0.0), (-0.0139, -0.426, 0.0), (0.0, 56.7, 0.0))
"""A of §5.5.1 (rows α̇, q̇, θ̇)."""
B_VECTOR = (0.232, 0.0203, 0.0)
"""B of §5.5.1."""
TAU = 0.02
"""Sample time of the Euler discretisation, s."""
ELEVATOR_DEGREES = tuple(range(-10, 11, 2))
"""The 11 elevator angles of §5.5.1, degrees; action i is ``ELEVATOR_DEGREES[i]``."""
ALPHA_LIMIT = 15 * GRAD
Q_LIMIT = 0.5 * GRAD
THETA_LIMIT = 15 * GRAD
BAND = 1 * GRAD
"""Success band: ``|θ − θ_ref| < 1°``."""
HOLD_TIME = 100.0
"""Seconds θ must stay in the band (§5.5.1)."""
REACH_TIME = 10.0
"""Seconds by which θ must be in the band (our choice; §5.5.2: "the dynamic process is within 10 seconds")."""
THETA0 = -0.2
"""Default initial pitch disturbance, rad (the CTMS design step, 0.2 rad)."""
STEP_COMMAND = 0.2
"""Reference of the step-command variant, rad."""

# ---- the task protocol ------------------------------------------------------------------------
NAME = "pitch"
PARAMETERS = {
    "a11": A_MATRIX[0][0], "a12": A_MATRIX[0][1], "a21": A_MATRIX[1][0], "a22": A_MATRIX[1][1],
    "a32": A_MATRIX[2][1],
    "b1": B_VECTOR[0], "b2": B_VECTOR[1],
    "tau": TAU,
    "elevator_step": 2 * GRAD,  # action i: δ_e = (i − 5)·elevator_step
    "alpha_limit": ALPHA_LIMIT,
    "q_limit": Q_LIMIT,
    "q_limit_on_pitch_rate": 0.0,  # 1: the limit bounds θ̇ = a32·q (Table 5.14's q) instead of q (as written)
    "theta_limit": THETA_LIMIT,
    "band": BAND,
    "reach_time": REACH_TIME,
    "hold_time": HOLD_TIME,
    "theta0": THETA0,
    "theta_ref": 0.0,
    "random_start": 0.0,  # 1: θ0 uniform in ±|theta0|
    "failure_reward": -1.0,
    "step_reward": 0.0,
    "toward_reward": 0.1,
    "band_reward": 0.1,
    "error_cost": 0.0,  # − error_cost·|e|/theta_limit every step that does not fail
}
"""Parameter names and defaults (§5.5.1; the reward after §5.5.2).

Only the nonzero entries of A and B are parameters (A's third column and row
θ̇'s other entries are structurally zero: θ is an integrator of q).
"""
RANDOM_START = "random_start"
DEFAULT_PARAMS = default_parameters(NAME, PARAMETERS)
"""The default parameters."""
STATE_SIZE = 4  # α, q, θ, step count k
OBS_SIZE = 3  # α, q, e = θ − θ_ref
N_ACTIONS = len(ELEVATOR_DEGREES)
ACTION_NAMES = tuple(f"δe={d:+d}°" for d in ELEVATOR_DEGREES)
SUCCESS = "balance"
NEUTRAL = N_ACTIONS // 2
"""The action of δ_e = 0."""


def parameters(**overrides):
    """The parameters with ``overrides`` (by name); an unknown name is a ``ValueError``."""
    from amrls.envs.protocol import get_task

    return get_task(NAME).make(**overrides).params


def step_command_params(reference: float = STEP_COMMAND, **overrides):
    """The step-command variant: at rest, θ_ref = ``reference`` (rad)."""
    return parameters(theta0=0.0, theta_ref=reference, **overrides)


def success_steps(params) -> int:
    """Steps an episode must last to succeed: ``(reach_time + hold_time) / tau`` (module docstring)."""
    return int(round((params.reach_time + params.hold_time) / params.tau))


def reach_steps(params) -> int:
    """The step from which ``|e| ≥ band`` is a failure: ``ceil(reach_time / tau)``."""
    return int(math.ceil(params.reach_time / params.tau - 1e-9))


def system_matrices(params=DEFAULT_PARAMS) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of §5.5.1 as arrays (3×3, 3×1) from the parameters."""
    A = np.array([[params.a11, params.a12, 0.0], [params.a21, params.a22, 0.0], [0.0, params.a32, 0.0]])
    B = np.array([[params.b1], [params.b2], [0.0]])
    return A, B


def state_limits(params) -> np.ndarray:
    """The §5.5.1 limits of ``(α, q, θ)`` as bounds on the state (the q bound as ``q_limit_on_pitch_rate`` says)."""
    q_limit = params.q_limit / abs(params.a32) if params.q_limit_on_pitch_rate != 0.0 else params.q_limit
    return np.array([params.alpha_limit, q_limit, params.theta_limit])


def observation_bounds(params):
    """Twice the limits for α and q, and for e = θ − θ_ref what twice θ's limit and the reference allow.

    Wider than the limits (as Gymnasium's CartPole box is) so that the state a
    failing step ends in is still inside the box.
    """
    limits = state_limits(params)
    high = np.array([2 * limits[0], 2 * limits[1], 2 * limits[2] + abs(params.theta_ref)])
    return -high, high


def default_features(params=DEFAULT_PARAMS):
    """Albus's CMAC of §5.5.1: 7 sections per variable over the limits, 5 neighbours, m = 2,048 (:mod:`amrls.features`)."""
    from amrls.features import FeatureMap

    high = state_limits(params)
    return FeatureMap.cmac(-high, high, n_partitions=7, n_tilings=5, table_size=CMAC_TABLE_SIZE)


CMAC_TABLE_SIZE = 2048
"""Physical memory m of the default CMAC (its conceptual memory is 5·8³ = 2,560 cells)."""


@kernel
def elevator(params, action):
    """δ_e (rad) of ``action``: ``(action − 5)·2°``."""
    return (action - 5) * params.elevator_step


@kernel
def pitch_step(params, alpha, q, theta, delta):
    """One Euler step of §5.5.1: ``X + TAU·(A·X + B·δ_e)``; returns the new ``(α, q, θ)``."""
    tau = params.tau
    alpha_dot = params.a11 * alpha + params.a12 * q + params.b1 * delta
    q_dot = params.a21 * alpha + params.a22 * q + params.b2 * delta
    theta_dot = params.a32 * q
    return alpha + tau * alpha_dot, q + tau * q_dot, theta + tau * theta_dot


@kernel
def out_of_limits(params, alpha, q, theta):
    """Whether a state variable has left its §5.5.1 limit (the q limit as ``q_limit_on_pitch_rate`` says)."""
    rate = q * params.a32 if params.q_limit_on_pitch_rate != 0.0 else q
    return bool(abs(alpha) > params.alpha_limit or abs(rate) > params.q_limit
                or abs(theta) > params.theta_limit)


@kernel
def failed(params, state):
    """Failure (module docstring): out of limits, or past the deadline with ``|θ − θ_ref| ≥ band``."""
    if out_of_limits(params, state[0], state[1], state[2]):
        return True
    late = state[3] * params.tau >= params.reach_time - 1e-9
    return bool(late and abs(state[2] - params.theta_ref) >= params.band)


@kernel
def initial_draws(params):
    """One uniform number for a random θ0, none for the fixed disturbance."""
    return 1 if params.random_start != 0.0 else 0


@kernel
def initial(params, rng, state):
    """``α = q = 0``, ``θ = theta0`` (or uniform in ±|theta0|, one number from ``rng``), step 0."""
    theta0 = params.theta0
    if params.random_start != 0.0:
        theta0 = abs(theta0) * (2.0 * random_uniform(rng) - 1.0)
    state[0], state[1], state[2], state[3] = 0.0, 0.0, theta0, 0.0


@kernel
def continuous_transition(params, state, delta, next_state):
    """:func:`pitch_step` under any elevator angle ``delta`` (rad); the step count advances by one."""
    alpha, q, theta = pitch_step(params, state[0], state[1], state[2], delta)
    next_state[0], next_state[1], next_state[2], next_state[3] = alpha, q, theta, state[3] + 1.0


@kernel
def transition(params, rng, state, action, next_state):
    """:func:`continuous_transition` under the elevator angle of ``action`` (deterministic: ``rng`` is not read)."""
    continuous_transition(params, state, elevator(params, action), next_state)


@kernel
def observation(params, state, obs):
    """The agent sees ``(α, q, θ − θ_ref)``."""
    obs[0], obs[1], obs[2] = state[0], state[1], state[2] - params.theta_ref


@kernel
def terminal(params, state):
    """Failure ends the episode; success is lasting :func:`success_steps` steps (``SUCCESS = "balance"``)."""
    return failed(params, state)


@kernel
def reward(params, state, action, next_state):
    """§5.5.2's reward form on the pitch error e: failure, else ``±toward`` by the sign of ``e·ė``, ``+band``."""
    if failed(params, next_state):
        return params.failure_reward
    e = next_state[2] - params.theta_ref
    e_dot = params.a32 * next_state[1]  # ė = θ̇ = a32·q
    r = approach_reward(e, e_dot, params.step_reward, params.toward_reward, params.band,
                        params.band_reward)
    return r - params.error_cost * abs(e) / params.theta_limit
