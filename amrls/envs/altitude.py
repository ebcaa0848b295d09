"""Boeing 747 altitude control system of dissertation §5.5.2 (Eqs. 5.7–5.9, Tables 5.15–5.16): compiled dynamics.

Model
-----
The linear longitudinal perturbation model of Eq. 5.7 (Franklin, Powell &
Emami-Naeini's 747 at U0 = 830 ft/s, 20,000 ft, their altitude-hold example)::

    Ẋ = A·X + B·δ_e,   X = [u, w, q, θ, h]   (ft/s, ft/s, rad/s, rad, ft)

    A = [[-0.00643,  0.0263,   0,      -32.2, 0],      B = [[  0   ],
         [-0.0941,  -0.624,    820,      0,   0],           [-32.7 ],
         [-0.000222,-0.00153, -0.668,    0,   0],           [ -2.08],
         [ 0,        0,        1,        0,   0],           [  0   ],
         [ 0,       -1,        0,      830,   0]]           [  0   ]]

(the last row is Eq. 5.6, ḣ = V_ref·θ − w), δ_e the elevator angle in rad.
All 25 entries of A and the 5 of B are parameters (``a11`` … ``a55``,
``b1`` … ``b5``, row-major, 1-based as in the text), so the robustness test's
changed A is a parameter set (:func:`altitude_params`).

Discretisation: explicit Euler, ``X(k+1) = X(k) + TAU·(A·X(k) + B·δ_e)``,
``TAU = 0.02`` s, as §5.5.1 (:func:`altitude_step`).

Actions (Eq. 5.8): 15 elevator angles ``δ_e = [-5, -4, -3, -2, -1.5, -1,
-0.5, 0, 0.5, 1, 1.5, 2, 3, 4, 5]·grad``, grad = π/180; action i is the i-th
(parameters ``elevator_0`` … ``elevator_14``, rad). A positive δ_e pitches the
nose down and the aircraft descends (§5.5.2, "Experience").

Limits and their units (a reading)
~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~
§5.5.2 gives the limits of ``[u, w, q, θ, h]`` as ``[100, 100, 10, 20, 300]``
with no units, and Table 5.16 divides the same ranges. We read u, w in ft/s
and h in ft (the model's units) but **q in deg/s and θ in deg**: the text
says "these units are used in calculation. For display, rad is converted to
degree", and 10 rad/s (573°/s) or 20 rad (1,146°, three loops) is no limit on
a small-perturbation model linearised about level flight, whereas 20° of
pitch (ḣ ≈ 830·0.35 ≈ 290 ft/s) and 10°/s of pitch rate are the size of
what an airliner's autopilot may do. In the parameters they are in
the model's units: ``q_limit = 10°/s`` and ``theta_limit = 20°`` in rad(/s).
A limit itself is inside.

Episodes
~~~~~~~~
The state the compiled functions carry is ``[u, w, q, θ, h, k]`` with k the
step count (so the text's "given time" is a rule of the state); the agent
observes ``[u, w, q, θ, h]`` in the model's units (:func:`observation`).

* Failure (:func:`failed`, terminal): a state variable leaves its limit, or
  the deadline ``reach_time`` has passed and ``|h| ≥ band`` (10 ft, §5.5.2:
  "in a given time the altitude cannot be within the given error range").
  The deadline is ours: 40 s ("the dynamic process of an altitude system is
  about 20 seconds or more"; the LQR of :mod:`amrls.envs.altitude_lqr`
  settles in about 10 s).
* Success (``SUCCESS = "balance"``): the episode lasts :func:`success_steps`
  ``= (reach_time + hold_time)/TAU`` = 5,000 steps without failing, i.e. |h|
  was under 10 ft by 40 s and kept there for ``hold_time`` = 60 s (the text's
  "given number of time steps" is not given; this is ours, as the pitch
  task's 100 s hold is §5.5.1's).

Start (a documented disturbance): every state zero but ``h = h0`` (default
+100 ft: "the error of altitude of an aircraft should be less than one
hundred feet", §5.5.2; the aircraft is 100 ft above its assigned altitude).
``random_start = 1`` draws h0 uniform in ±|h0| instead.

Rewards (selected by ``reward_kind``)
~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~~
* ``reward_kind = 0`` (default), the listing after Eq. 5.9: ``PUNISHMENT``
  (``punishment`` = −1) on failure; else ``REWARD`` (``base_reward`` = 0),
  ``+ REWARD1`` (``toward_reward`` = 0.1) when ``h·ḣ < 0`` (|h| is
  decreasing), ``− REWARD1`` otherwise, ``+ REWARD2`` (``ideal_reward`` =
  0.1) when ``|h| < h_ideal`` (``h_ideal`` = 10 ft, the success band). h and
  ḣ = A₅·X + B₅·δ_e (Eq. 5.6) are those of the new state; the text gives no
  values, ours are the pitch task's (same form, same constants).
* ``reward_kind = 1``, Eq. 5.9: ``+1`` if ``|h_new| < |h_old|``, else ``−1``,
  on every transition, a failing one included (the equation has no failure
  case); this is the reward that produces Figure 5.19's saw-tooth.

Features: the divisions of Table 5.16 (6·6·6·6·12 = 15,552 states), kind
``sections`` of :mod:`amrls.features` (:func:`default_features`), q's and θ's
boundaries in deg(/s) converted to rad(/s) as the limits are.

Robustness variant (§5.5.2, after Figure 5.20): the text prints the changed
A; it differs from Eq. 5.7 in four entries of the w and q rows: a23 820 →
761, a24 0 → −196.2, a33 −0.668 → −4.41, a34 0 → −12.48
(:data:`CHANGED_ENTRIES`). Every other parameter is the nominal one.
"""

from __future__ import annotations

import math

import numpy as np

from amrls.envs.flight import GRAD, approach_reward
from amrls.envs.protocol import default_parameters, random_uniform
from amrls.utils.jit import kernel

N_STATE = 5
"""Model states u, w, q, θ, h."""
STATE_NAMES = ("u", "w", "q", "θ", "h")
A_MATRIX = ((-0.00643, 0.0263, 0.0, -32.2, 0.0),
            (-0.0941, -0.624, 820.0, 0.0, 0.0),
            (-0.000222, -0.00153, -0.668, 0.0, 0.0),
            (0.0, 0.0, 1.0, 0.0, 0.0),
            (0.0, -1.0, 0.0, 830.0, 0.0))
"""A of Eq. 5.7 (rows u̇, ẇ, q̇, θ̇, ḣ)."""
B_VECTOR = (0.0, -32.7, -2.08, 0.0, 0.0)
"""B of Eq. 5.7."""
CHANGED_ENTRIES = {"a23": 761.0, "a24": -196.2, "a33": -4.41, "a34": -12.48}
"""The entries of the robustness test's A (§5.5.2, after Figure 5.20) that differ from Eq. 5.7's."""
TAU = 0.02
"""Sample time of the Euler discretisation, s."""
ELEVATOR_DEGREES = (-5.0, -4.0, -3.0, -2.0, -1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0)
"""The 15 elevator angles of Eq. 5.8, degrees; action i is ``ELEVATOR_DEGREES[i]``."""
LIMITS_AS_WRITTEN = (100.0, 100.0, 10.0, 20.0, 300.0)
"""§5.5.2's limits of [u, w, q, θ, h] as printed: ft/s, ft/s, deg/s, deg, ft (module docstring)."""
LIMITS = (100.0, 100.0, 10.0 * GRAD, 20.0 * GRAD, 300.0)
"""The limits in the model's units (ft/s, ft/s, rad/s, rad, ft)."""
SECTION_EDGES_AS_WRITTEN = (
    (-100, -50, -10, 0, 10, 50, 100),
    (-100, -50, -10, 0, 10, 50, 100),
    (-10, -5, -2, 0, 2, 5, 10),
    (-20, -10, -5, 0, 5, 10, 20),
    (-300, -200, -100, -50, -20, -10, 0, 10, 20, 50, 100, 200, 300),
)
"""Table 5.16's boundaries as printed (u, w ft/s; q deg/s; θ deg; h ft)."""
SECTION_EDGES = tuple(tuple(float(v) * (GRAD if j in (2, 3) else 1.0) for v in e)
                      for j, e in enumerate(SECTION_EDGES_AS_WRITTEN))
"""Table 5.16's boundaries in the model's units (q, θ in rad/s, rad)."""
BAND = 10.0
"""Success band: ``|h| < 10 ft`` (§5.5.2)."""
REACH_TIME = 40.0
"""Seconds by which |h| must be in the band (ours; module docstring)."""
HOLD_TIME = 60.0
"""Seconds |h| must then stay in the band (ours)."""
H0 = 100.0
"""Default initial altitude perturbation, ft."""

# ---- the task protocol ------------------------------------------------------------------------
NAME = "altitude"
REWARD_PSEUDOCODE, REWARD_EQ_5_9 = 0, 1
"""Values of the ``reward_kind`` parameter."""
REWARD_KINDS = {"pseudocode": REWARD_PSEUDOCODE, "eq5.9": REWARD_EQ_5_9}
PARAMETERS = {
    **{f"a{i + 1}{j + 1}": A_MATRIX[i][j] for i in range(N_STATE) for j in range(N_STATE)},
    **{f"b{i + 1}": B_VECTOR[i] for i in range(N_STATE)},
    "tau": TAU,
    **{f"elevator_{i}": d * GRAD for i, d in enumerate(ELEVATOR_DEGREES)},
    "u_limit": LIMITS[0],
    "w_limit": LIMITS[1],
    "q_limit": LIMITS[2],
    "theta_limit": LIMITS[3],
    "h_limit": LIMITS[4],
    "band": BAND,
    "reach_time": REACH_TIME,
    "hold_time": HOLD_TIME,
    "h0": H0,
    "random_start": 0.0,  # 1: h0 uniform in ±|h0|
    "reward_kind": float(REWARD_PSEUDOCODE),  # 0: the listing after Eq. 5.9; 1: Eq. 5.9
    "punishment": -1.0,  # PUNISHMENT
    "base_reward": 0.0,  # REWARD
    "toward_reward": 0.1,  # REWARD1, on the sign of h·ḣ
    "ideal_reward": 0.1,  # REWARD2, inside h_ideal
    "h_ideal": BAND,
}
"""Parameter names and defaults (§5.5.2; the module docstring says which are ours)."""
RANDOM_START = "random_start"
DEFAULT_PARAMS = default_parameters(NAME, PARAMETERS)
"""The default parameters (the nominal model)."""
STATE_SIZE = N_STATE + 1  # u, w, q, θ, h, step count k
OBS_SIZE = N_STATE
N_ACTIONS = len(ELEVATOR_DEGREES)
ACTION_NAMES = tuple(f"δe={d:+g}°" for d in ELEVATOR_DEGREES)
SUCCESS = "balance"
NEUTRAL = ELEVATOR_DEGREES.index(0.0)
"""The action of δ_e = 0."""
VARIANTS = ("nominal", "changed")


def parameters(**overrides):
    """The parameters with ``overrides`` (by name); an unknown name is a ``ValueError``."""
    from amrls.envs.protocol import get_task

    return get_task(NAME).make(**overrides).params


def altitude_params(variant: str = "nominal", reward: str = "pseudocode", **overrides):
    """The parameters of a variant: ``"nominal"`` (Eq. 5.7) or ``"changed"`` (the robustness test's A).

    ``reward``: ``"pseudocode"`` (the listing after Eq. 5.9) or ``"eq5.9"``. Other
    overrides by parameter name.
    """
    if variant not in VARIANTS:
        raise ValueError(f"unknown altitude variant {variant!r}; choose one of {', '.join(VARIANTS)}")
    if reward not in REWARD_KINDS:
        raise ValueError(f"unknown altitude reward {reward!r}; choose one of {', '.join(REWARD_KINDS)}")
    changed = CHANGED_ENTRIES if variant == "changed" else {}
    return parameters(**{**changed, "reward_kind": float(REWARD_KINDS[reward]), **overrides})


def success_steps(params) -> int:
    """Steps an episode must last to succeed: ``(reach_time + hold_time) / tau`` (module docstring)."""
    return int(round((params.reach_time + params.hold_time) / params.tau))


def reach_steps(params) -> int:
    """The step from which ``|h| ≥ band`` is a failure: ``ceil(reach_time / tau)``."""
    return int(math.ceil(params.reach_time / params.tau - 1e-9))


def system_matrices(params=DEFAULT_PARAMS) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of Eq. 5.7 (5×5, 5×1) from the parameters."""
    A = np.array(a_matrix(params), dtype=np.float64)
    B = np.array(b_vector(params), dtype=np.float64).reshape(N_STATE, 1)
    return A, B


def state_limits(params=DEFAULT_PARAMS) -> np.ndarray:
    """The limits of ``[u, w, q, θ, h]`` in the model's units."""
    return np.array(limits(params), dtype=np.float64)


def elevator_angles(params=DEFAULT_PARAMS) -> np.ndarray:
    """The 15 elevator angles of Eq. 5.8 (rad), action by action."""
    return np.array(elevator_table(params), dtype=np.float64)


def observation_bounds(params):
    """Twice the limits (as Gymnasium's CartPole box is), so a failing step's state is still inside."""
    high = 2.0 * state_limits(params)
    return -high, high


def default_features(params=DEFAULT_PARAMS):
    """Table 5.16's divisions: 6·6·6·6·12 = 15,552 states (kind ``sections``)."""
    from amrls.features import FeatureMap

    return FeatureMap.sections(SECTION_EDGES)


@kernel(inline="always")
def a_matrix(params):
    """A of Eq. 5.7 as a tuple of rows, read by name (``a11`` … ``a55``)."""
    return ((params.a11, params.a12, params.a13, params.a14, params.a15),
            (params.a21, params.a22, params.a23, params.a24, params.a25),
            (params.a31, params.a32, params.a33, params.a34, params.a35),
            (params.a41, params.a42, params.a43, params.a44, params.a45),
            (params.a51, params.a52, params.a53, params.a54, params.a55))


@kernel(inline="always")
def b_vector(params):
    """B of Eq. 5.7, read by name (``b1`` … ``b5``)."""
    return (params.b1, params.b2, params.b3, params.b4, params.b5)


@kernel(inline="always")
def limits(params):
    """The limits of ``[u, w, q, θ, h]`` (model units), read by name."""
    return (params.u_limit, params.w_limit, params.q_limit, params.theta_limit, params.h_limit)


@kernel(inline="always")
def elevator_table(params):
    """The 15 elevator angles of Eq. 5.8 (rad), read by name (``elevator_0`` … ``elevator_14``)."""
    return (params.elevator_0, params.elevator_1, params.elevator_2, params.elevator_3, params.elevator_4,
            params.elevator_5, params.elevator_6, params.elevator_7, params.elevator_8, params.elevator_9,
            params.elevator_10, params.elevator_11, params.elevator_12, params.elevator_13, params.elevator_14)


@kernel
def elevator(params, action):
    """δ_e (rad) of ``action`` (Eq. 5.8)."""
    return elevator_table(params)[action]


@kernel
def derivative(params, state, delta, i):
    """Row i of Eq. 5.7: ``Σ_j A[i, j]·X[j] + B[i]·δ_e`` (ḣ for i = 4)."""
    row = a_matrix(params)[i]
    s = b_vector(params)[i] * delta
    for j in range(N_STATE):
        s += row[j] * state[j]
    return s


@kernel
def altitude_step(params, state, delta, next_state):
    """One Euler step of Eq. 5.7: ``X + TAU·(A·X + B·δ_e)`` of ``state[:5]`` into ``next_state[:5]``.

    ``state`` and ``next_state`` must be different arrays.
    """
    tau = params.tau
    for i in range(N_STATE):
        next_state[i] = state[i] + tau * derivative(params, state, delta, i)


@kernel
def out_of_limits(params, state):
    """Whether a state variable has left its §5.5.2 limit (a limit itself is inside)."""
    bounds = limits(params)
    for j in range(N_STATE):
        if abs(state[j]) > bounds[j]:
            return True
    return False


@kernel
def failed(params, state):
    """Failure (module docstring): out of limits, or past the deadline with ``|h| ≥ band``."""
    if out_of_limits(params, state):
        return True
    late = state[N_STATE] * params.tau >= params.reach_time - 1e-9
    return bool(late and abs(state[4]) >= params.band)


@kernel
def initial_draws(params):
    """One uniform number for a random h0, none for the fixed disturbance."""
    return 1 if params.random_start != 0.0 else 0


@kernel
def initial(params, rng, state):
    """Every state zero but ``h = h0`` (or uniform in ±|h0|, one number from ``rng``), step 0."""
    h0 = params.h0
    if params.random_start != 0.0:
        h0 = abs(h0) * (2.0 * random_uniform(rng) - 1.0)
    for j in range(STATE_SIZE):
        state[j] = 0.0
    state[4] = h0


@kernel
def continuous_transition(params, state, delta, next_state):
    """:func:`altitude_step` under any elevator angle ``delta`` (rad); the step count advances by one."""
    altitude_step(params, state, delta, next_state)
    next_state[N_STATE] = state[N_STATE] + 1.0


@kernel
def transition(params, rng, state, action, next_state):
    """:func:`continuous_transition` under the elevator angle of ``action`` (Eq. 5.8; deterministic: ``rng``
    is not read)."""
    continuous_transition(params, state, elevator(params, action), next_state)


@kernel
def observation(params, state, obs):
    """The agent sees ``[u, w, q, θ, h]`` in the model's units."""
    for j in range(N_STATE):
        obs[j] = state[j]


@kernel
def terminal(params, state):
    """Failure ends the episode; success is lasting :func:`success_steps` steps (``SUCCESS = "balance"``)."""
    return failed(params, state)


@kernel
def reward(params, state, action, next_state):
    """Eq. 5.9 (``reward_kind = 1``) or the listing after it (``reward_kind = 0``): module docstring."""
    h = next_state[4]
    if params.reward_kind == REWARD_EQ_5_9:
        return 1.0 if abs(h) < abs(state[4]) else -1.0
    if failed(params, next_state):
        return params.punishment
    h_dot = derivative(params, next_state, elevator(params, action), 4)  # Eq. 5.6: ḣ = V_ref·θ − w
    return approach_reward(h, h_dot, params.base_reward, params.toward_reward, params.h_ideal,
                           params.ideal_reward)
