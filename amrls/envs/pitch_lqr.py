"""A control engineer's baseline for the pitch task of §5.5.1: LQR state feedback, closed-loop rollouts, step metrics.

The design is the CTMS one (Control Tutorials for MATLAB & Simulink, "Aircraft Pitch"): an
LQR on the *continuous* model ``Ẋ = A·X + B·δ_e`` of §5.5.1 with
``Q = p·CᵀC`` (``C = [0 0 1]``, the pitch angle), ``R = 1``, ``p = 50``, and
the precompensator ``N̄ = −1 / (C·(A − B·K)⁻¹·B)`` that makes the step
command's steady state exact::

    δ_e = −K·X + N̄·θ_ref          (K ≈ [−0.6435, 169.6950, 7.0711], N̄ ≈ 7.0711)

:func:`lqr_design` computes K with python-control's ``control.lqr`` (a
dependency of the base install). The controller is then
simulated on the *same* Euler discretisation as the learners
(:func:`amrls.envs.pitch.pitch_step`, TAU = 0.02 s), two ways:

* ``rounded``: δ_e rounded to the nearest of the 11 elevator angles
  (−10°…10° in 2° steps; beyond ±10° the end angle), the learners' actions;
* ``unsaturated``: δ_e as computed, any size (the reference design).

:func:`rollout` runs any controller — a learned greedy policy, LQR, no input,
random actions — from the task's start for a fixed time
(:func:`amrls.envs.flight.simulate`), and :func:`step_metrics`
(:mod:`amrls.envs.flight`, shared with the altitude task) measures every
response the same way, with python-control's ``step_info`` conventions.
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple

import numpy as np

from amrls.envs import pitch
from amrls.envs.flight import (  # noqa: F401  (StepMetrics, step_metrics and the constants are this module's API too)
    FINAL_WINDOW,
    RISE_LIMITS,
    SETTLING_THRESHOLD,
    StepMetrics,
    control_module,
    simulate,
    step_metrics,
)

LQR_P = 50.0
"""CTMS's weight on θ² (``Q = p·CᵀC``)."""
LQR_R = 1.0
"""Weight on δ_e²."""
C_THETA = np.array([[0.0, 0.0, 1.0]])
"""The output θ."""


class LQRDesign(NamedTuple):
    """``K`` (1×3 gain on [α, q, θ]), ``nbar`` the precompensator, ``poles`` of ``A − B·K``, and ``Q``, ``R``."""

    K: np.ndarray
    nbar: float
    poles: np.ndarray
    Q: np.ndarray
    R: np.ndarray


def lqr_design(params=pitch.DEFAULT_PARAMS, p: float = LQR_P, r: float = LQR_R) -> LQRDesign:
    """The continuous LQR of the module docstring: ``control.lqr(A, B, p·CᵀC, r)`` and N̄."""
    if not (p > 0 and r > 0 and math.isfinite(p) and math.isfinite(r)):
        raise ValueError(f"the LQR weights p and r must be positive and finite, got p={p}, r={r}")
    control = control_module()
    A, B = pitch.system_matrices(params)
    Q, R = p * C_THETA.T @ C_THETA, np.array([[r]])
    K, _, poles = control.lqr(A, B, Q, R)
    K = np.asarray(K, dtype=np.float64)
    nbar = float(-1.0 / (C_THETA @ np.linalg.solve(A - B @ K, B))[0, 0])
    return LQRDesign(K, nbar, np.asarray(poles), Q, R)


def lqr_controller(design: LQRDesign, params=pitch.DEFAULT_PARAMS, rounded: bool = True
                   ) -> Callable[[np.ndarray], float]:
    """``obs → δ_e`` (rad) of ``δ_e = −K·X + N̄·θ_ref`` from the observation ``(α, q, e)`` (θ = e + θ_ref).

    ``rounded``: the nearest of the 11 elevator angles (:func:`nearest_action`); else unsaturated.
    """
    k1, k2, k3 = (float(v) for v in design.K[0])
    ref = float(params.theta_ref)

    def unsaturated(obs):
        return -k1 * obs[0] - k2 * obs[1] - k3 * (obs[2] + ref) + design.nbar * ref

    if not rounded:
        return unsaturated
    return lambda obs: pitch.elevator(params, nearest_action(params, unsaturated(obs)))


def nearest_action(params, delta: float) -> int:
    """The action whose elevator angle is nearest ``delta`` (rad): ``clip(round(δ/2°) + 5, 0, 10)``."""
    step = params.elevator_step
    return int(min(max(round(delta / step) + pitch.NEUTRAL, 0), pitch.N_ACTIONS - 1))


class Rollout(NamedTuple):
    """A closed-loop response, sampled every TAU from t = 0.

    ``t``, ``alpha``, ``q``, ``theta`` have ``n + 1`` samples; ``delta[k]``
    (``n`` samples) is the elevator angle applied from ``t[k]`` to ``t[k+1]``.
    ``failed_at``: the time of the first state the task calls a failure
    (:func:`amrls.envs.pitch.failed`; NaN if none). The rollout goes on past it,
    so a figure can show what follows; the task's episode would end there.
    """

    t: np.ndarray
    alpha: np.ndarray
    q: np.ndarray
    theta: np.ndarray
    delta: np.ndarray
    failed_at: float


def rollout(params, controller: Callable[[np.ndarray], float], seconds: float) -> Rollout:
    """Run ``controller`` (``obs → δ_e`` in rad) from the task's start (θ = theta0) for ``seconds`` (:func:`simulate`)."""
    t, states, delta, failed_at = simulate(pitch, params, controller, seconds)
    return Rollout(t, states[:, 0], states[:, 1], states[:, 2], delta, failed_at)


def step_response(result: Rollout, params) -> tuple[np.ndarray, float]:
    """The step response a rollout from the disturbance is: ``y = θ − θ0`` towards ``θ_ref − θ0``.

    The step-command variant (θ0 = 0, θ_ref = 0.2) and the default disturbance
    (θ0 = −0.2, θ_ref = 0) have the same error dynamics (``tests/test_pitch.py``),
    so one rollout gives both the figure and the step metrics.
    """
    theta0, ref = params.theta0, params.theta_ref
    return result.theta - theta0, float(ref - theta0)


def rollout_metrics(result: Rollout, params) -> StepMetrics:
    """:func:`step_metrics` of a rollout's step response (:func:`step_response`)."""
    y, reference = step_response(result, params)
    return step_metrics(result.t, y, reference, result.delta, params.tau)
