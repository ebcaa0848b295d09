"""Classical altitude hold for the 747 of §5.5.2: the text's autopilot (Franklin et al.) and our own LQR/LQI.

**The text's classical design** (Figure 5.21, "provided by Franklin et al.
[26]"): Franklin, Powell & Emami-Naeini's Boeing 747 altitude-hold autopilot on
this very model, two loops summed on the elevator (:func:`autopilot_controller`):

* the inner pitch-damper loop ``δ_e = −k_in·X``, ``k_in = [0, 0, −1.8, −6, 0]``
  (:data:`K_INNER`, on q and θ);
* the outer altitude loop ``δ_e = −k·X + N̄·r``, ``k = [−0.0011, 0.0016,
  −0.0833, −1.613, −0.0010]`` (:data:`K_OUTER`), ``N̄ = −k_h`` (:data:`N_BAR`).

The gains are the textbook's, not designed here. Signs, checked on Eq. 5.7: a
positive δ_e pitches the nose down, so the altitude feedback ``−k_h·h = +0.001·h``
descends from above; at rest ``−k_h·h + N̄·r = 0`` gives ``h = −r``, i.e. the
literal reference ``r = +100`` moves Eq. 5.7's h by −100 ft. Our task regulates
to the assigned altitude (``r = 0``) from ``h0 = +100`` ft, which is exactly that
literal step shifted by 100 ft (A's h column is zero, so only ``−k_h·h`` sees the
shift, and ``−k_h·100 = N̄·100``). (The two loops sum to ``K = k_in + k``; the
pitch damper alone makes the plant ``A − B·k_in``, which is the "changed A" of
§5.5.2's robustness test to the printed digits.)

**Our own designs** (labelled so everywhere): a state-feedback design on the
*continuous* model ``Ẋ = A·X + B·δ_e`` of Eq. 5.7 with python-control's
``control.lqr`` (python-control, a dependency of the base install),
weighted by Bryson's rule, ``Q = diag(1/x_max²)``, ``R = 1/δ_max²``:

* x_max: the §5.5.2 limits for u, w (100 ft/s), q (10°/s) and θ (20°), and for
  h the text's tolerance, "the error of altitude of an aircraft should be less
  than one hundred feet" (100 ft, not the 300-ft failure limit);
  δ_max = 5°, the largest elevator angle of Eq. 5.8. No weight was tuned to
  the response.
* ``integral=True`` adds the state ``z = ∫ h dt`` with ``z_max = 100 ft × 40 s``
  (the tolerance held over the deadline): the LQR with integral action (LQI).
  For the regulation from a disturbance it is not needed (h is a state and
  the model a free integrator from θ to h, so every stabilising gain returns
  h to 0); it removes the offset a constant disturbance would leave.

``δ_e = −K·[X, z]``. Every controller is simulated on the *same* Euler
discretisation as the learners (:func:`amrls.envs.flight.simulate`), z
integrated by Euler too, two ways: ``rounded`` to the nearest of the 15 angles of
Eq. 5.8 (the learners' actions; beyond ±5° the end angle), and ``unsaturated``.

:func:`rollout` flies any controller — a learned greedy policy, the autopilot,
LQR, none — and :func:`rollout_metrics` measures a flight from the disturbance
h0 as a step response (``y = h − h0`` towards ``−h0``) with
:func:`amrls.envs.flight.step_metrics` measured to the target (overshoot, rise
and 2 % settling against the 100-ft step, not against the flight's own final
value), steady-state error, effort and damping ratio, the same function for
every controller, learned or designed.
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple

import numpy as np

from amrls.envs import altitude
from amrls.envs.flight import GRAD, StepMetrics, control_module, simulate, step_metrics

H_MAX = 100.0
"""Bryson's maximum for h: §5.5.2's 100-ft tolerance, ft."""
DELTA_MAX = 5 * GRAD
"""Bryson's maximum for δ_e: the largest angle of Eq. 5.8, rad."""
INTEGRAL_SECONDS = 40.0
"""The integral state's maximum is ``H_MAX × INTEGRAL_SECONDS`` (the tolerance held over the 40-s deadline)."""


K_INNER = np.array([0.0, 0.0, -1.8, -6.0, 0.0])
"""Franklin et al.'s pitch damper: ``δ_e = −K_INNER·X`` (on q and θ)."""
K_OUTER = np.array([-0.0011, 0.0016, -0.0833, -1.613, -0.0010])
"""Franklin et al.'s altitude loop: ``δ_e = −K_OUTER·X + N_BAR·r``."""
N_BAR = -float(K_OUTER[4])
"""The reference gain ``N̄ = −k_h`` = 0.0010 per ft of r (module docstring: r moves Eq. 5.7's h to −r)."""


def autopilot_controller(params=altitude.DEFAULT_PARAMS, rounded: bool = True, reference: float = 0.0
                         ) -> Callable[[np.ndarray], float]:
    """``obs → δ_e`` (rad) of the text's classical autopilot: ``−K_INNER·X − K_OUTER·X + N_BAR·reference``.

    ``reference``: Franklin's r (0: hold the assigned altitude, the task's); ``rounded``: the nearest of the 15
    angles (:func:`nearest_action`), else as computed.
    """
    gain = K_INNER + K_OUTER
    feedforward = N_BAR * float(reference)
    angles = altitude.elevator_angles(params)

    def control(obs):
        delta = feedforward - float(gain @ obs)
        return float(angles[nearest_action(params, delta)]) if rounded else delta

    return control


def autopilot_poles(params=altitude.DEFAULT_PARAMS) -> np.ndarray:
    """The closed-loop poles of the autopilot on the continuous model of ``params``: eig(A − B·(k_in + k))."""
    A, B = altitude.system_matrices(params)
    return np.linalg.eigvals(A - B @ (K_INNER + K_OUTER)[None, :])


def least_damping(poles) -> float:
    """The smallest damping ratio ``−Re p / |p|`` of a set of poles (the least damped mode)."""
    poles = np.asarray(poles)
    return float(np.min(-poles.real / np.abs(poles)))


class LQRDesign(NamedTuple):
    """``K`` (1×5, or 1×6 with the integral of h last), ``poles`` of the closed loop, ``Q``, ``R``, ``integral``."""

    K: np.ndarray
    poles: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    integral: bool

    @property
    def damping_ratio(self) -> float:
        """The smallest damping ratio of the closed-loop poles (the least damped mode)."""
        return least_damping(self.poles)


def lqr_design(params=altitude.DEFAULT_PARAMS, integral: bool = False, h_max: float = H_MAX,
               delta_max: float = DELTA_MAX) -> LQRDesign:
    """The Bryson-rule LQR (or LQI) of the module docstring on the model of ``params`` (nominal or changed A)."""
    if not (h_max > 0 and delta_max > 0 and math.isfinite(h_max) and math.isfinite(delta_max)):
        raise ValueError(f"h_max and delta_max must be positive and finite, got {h_max}, {delta_max}")
    control = control_module()
    A, B = altitude.system_matrices(params)
    maxima = altitude.state_limits(params)
    maxima[4] = h_max
    if integral:
        n = altitude.N_STATE
        A = np.block([[A, np.zeros((n, 1))], [np.eye(1, n, n - 1), np.zeros((1, 1))]])  # ż = h
        B = np.vstack([B, np.zeros((1, 1))])
        maxima = np.append(maxima, h_max * INTEGRAL_SECONDS)
    Q, R = np.diag(1.0 / maxima ** 2), np.array([[1.0 / delta_max ** 2]])
    K, _, poles = control.lqr(A, B, Q, R)
    return LQRDesign(np.asarray(K, dtype=np.float64), np.asarray(poles), Q, R, integral)


def nearest_action(params, delta: float) -> int:
    """The action whose elevator angle (Eq. 5.8) is nearest ``delta`` (rad); the lower one on a tie."""
    return int(np.argmin(np.abs(altitude.elevator_angles(params) - delta)))


def lqr_controller(design: LQRDesign, params=altitude.DEFAULT_PARAMS, rounded: bool = True
                   ) -> Callable[[np.ndarray], float]:
    """``obs → δ_e`` (rad) of ``δ_e = −K·[X, z]``; a new controller (z = 0) for every flight.

    ``rounded``: the nearest of the 15 angles (:func:`nearest_action`); else as computed.
    """
    k = design.K[0]
    tau = float(params.tau)
    angles = altitude.elevator_angles(params)
    z = [0.0]  # ∫ h dt, by Euler as the model

    def control(obs):
        delta = -float(k[:altitude.N_STATE] @ obs)
        if design.integral:
            delta -= k[altitude.N_STATE] * z[0]
            z[0] += tau * obs[4]
        return float(angles[nearest_action(params, delta)]) if rounded else delta

    return control


class Rollout(NamedTuple):
    """A closed-loop flight, sampled every τ from t = 0 (:func:`amrls.envs.flight.simulate`).

    ``states (n + 1, 5)``: u, w, q, θ, h in the model's units; ``delta (n,)``
    the elevator angle applied from ``t[k]`` to ``t[k+1]``; ``failed_at`` the
    time of the first state the task calls a failure (NaN: none).
    """

    t: np.ndarray
    states: np.ndarray
    delta: np.ndarray
    failed_at: float

    @property
    def h(self) -> np.ndarray:
        return self.states[:, 4]


def rollout(params, controller: Callable[[np.ndarray], float], seconds: float) -> Rollout:
    """Fly ``controller`` (``obs → δ_e`` in rad) from the task's start (h = h0) for ``seconds``."""
    t, states, delta, failed_at = simulate(altitude, params, controller, seconds)
    return Rollout(t, states[:, :altitude.N_STATE], delta, failed_at)


def step_response(result: Rollout, params) -> tuple[np.ndarray, float]:
    """The step response a flight from the disturbance is: ``y = h − h0`` towards ``−h0`` (the altitude hold)."""
    h0 = float(result.h[0])
    if h0 == 0.0:
        raise ValueError("a flight from h0 = 0 is no step response; start from a disturbance")
    return result.h - h0, -h0


def rollout_metrics(result: Rollout, params) -> StepMetrics:
    """:func:`amrls.envs.flight.step_metrics` of a flight's step response (:func:`step_response`), to the target."""
    y, reference = step_response(result, params)
    return step_metrics(result.t, y, reference, result.delta, params.tau, to_target=True)


G = 32.174
"""Standard gravity, ft/s² (the model's units)."""


def peak_demands(result: Rollout, params) -> tuple[float, float]:
    """The largest ``|δ_e|`` of a flight (deg) and its largest vertical acceleration ``|ḧ|`` (g).

    ``ḣ`` is Eq. 5.6's row of A·X + B·δ_e at every step, ``ḧ`` its difference over τ: how hard a controller
    flies the aircraft, which the step metrics do not say.
    """
    A, B = altitude.system_matrices(params)
    states = result.states[:len(result.delta)]
    h_dot = states @ A[4] + B[4, 0] * result.delta
    h_ddot = np.diff(h_dot) / float(params.tau)
    return float(np.degrees(np.abs(result.delta).max())), float(np.abs(h_ddot).max() / G) if h_ddot.size else 0.0
