"""Pieces shared by the aircraft tasks of §5.5: pitch (§5.5.1, :mod:`amrls.envs.pitch`) and altitude (§5.5.2,
:mod:`amrls.envs.altitude`).

* :func:`approach_reward` — the reward listing after Eq. 5.9 for a task's error e
  and its rate ė (the altitude h and ḣ; the pitch task's θ − θ_ref and θ̇).
* :func:`simulate` — any controller ``obs → δ_e`` flown on a task's Euler model
  from its start (learned greedy policies, LQR, no input, random actions).
* :func:`step_metrics` — every response measured the same way, with
  python-control's ``step_info`` conventions (overshoot, rise, 2 % settling,
  steady-state error, effort, damping ratio).
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple

import numpy as np

from amrls.envs.protocol import drawn
from amrls.utils.jit import kernel

GRAD = math.pi / 180
"""The dissertation's "grad": one degree in radians."""


@kernel
def approach_reward(error, rate, base, toward, band, band_reward):
    """§5.5.2's listing, the non-failing branch: ``base ± toward`` by the sign of ``e·ė``, ``+ band_reward`` in the band.

    ``REWARD`` (``base``), ``+ REWARD1`` (``toward``) when ``e·ė < 0`` (|e| is
    shrinking) and ``− REWARD1`` otherwise, ``+ REWARD2`` (``band_reward``) when
    ``|e| < band`` (h_ideal). The failing branch (``PUNISHMENT``) is the task's.
    """
    r = base
    if error * rate < 0.0:
        r += toward
    else:
        r -= toward
    if abs(error) < band:
        r += band_reward
    return r


# --------------------------------------------------------------------------- closed-loop flights and step metrics

SETTLING_THRESHOLD = 0.02
"""2 % settling band (python-control's default)."""
RISE_LIMITS = (0.1, 0.9)
"""10–90 % rise time (python-control's default)."""
FINAL_WINDOW = 1.0
"""Seconds at the end of a response averaged for its final value (so a small limit cycle does not move it)."""


def control_module():
    """python-control (a dependency of the base install), imported when first needed: it takes a second."""
    import control

    return control


def simulate(module, params, controller: Callable[[np.ndarray], float], seconds: float
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Fly ``controller`` (``obs → δ_e`` in rad, any value) on a task from its start for ``seconds``.

    ``module`` is an aircraft task module (:mod:`amrls.envs.pitch`,
    :mod:`amrls.envs.altitude`): its ``initial``, ``observation`` and ``failed``,
    and ``continuous_transition(params, state, delta, next_state)``, the task's
    Euler step under an elevator angle δ_e that need not be one of its actions
    (the task's ``transition`` is it under the action's angle). Returns
    ``(t, states, delta, failed_at)``: ``t`` and ``states`` (``STATE_SIZE``
    columns) with ``n + 1`` samples every τ from t = 0, ``delta[k]`` (``n``)
    applied from ``t[k]`` to ``t[k+1]``, and the time of the first state the task
    calls a failure (NaN if none). The flight goes on past a failure, so a figure
    can show what follows; the task's episode would end there.
    """
    tau = params.tau
    n = int(round(seconds / tau))
    states = np.zeros((n + 1, module.STATE_SIZE))
    delta = np.zeros(n)
    module.initial(params, drawn([0.0]), states[0])  # a fixed start: the one number is not read
    obs = np.zeros(module.OBS_SIZE)
    failed_at = math.nan
    for k in range(n):
        module.observation(params, states[k], obs)
        delta[k] = controller(obs)
        module.continuous_transition(params, states[k], delta[k], states[k + 1])
        if math.isnan(failed_at) and module.failed(params, states[k + 1]):
            failed_at = (k + 1) * tau
    return np.arange(n + 1) * tau, states, delta, failed_at


class StepMetrics(NamedTuple):
    """What :func:`step_metrics` measures (times in s, overshoot and error in %, effort in rad²·s, ζ no unit)."""

    overshoot: float
    rise_time: float
    settling_time: float
    steady_state_error: float
    effort: float
    damping_ratio: float
    in_band: float = math.nan
    """1.0 if the response ever comes within the settling band of the target (``to_target``), else 0.0; NaN when
    measured to the response's own final value."""


def damping_from_overshoot(overshoot: float) -> float:
    """The damping ratio of the second-order system with this overshoot (%): ``ζ = −ln M / √(π² + ln² M)``, M = OS/100.

    1.0 for no overshoot (the response is then at least critically damped, ζ ≥ 1);
    NaN for a NaN overshoot.
    """
    if not math.isfinite(overshoot):
        return math.nan
    if overshoot <= 0.0:
        return 1.0
    log_m = math.log(overshoot / 100.0)
    return -log_m / math.sqrt(math.pi ** 2 + log_m ** 2)


def step_metrics(t: np.ndarray, y: np.ndarray, reference: float, delta: np.ndarray, tau: float, *,
                 to_target: bool = False) -> StepMetrics:
    """Overshoot, 10–90 % rise time, 2 % settling time (``control.step_info``), steady-state error, effort, ζ.

    ``y`` is a step response towards ``reference`` from 0 (either sign). Its
    final value is the mean of its last :data:`FINAL_WINDOW` s; the steady-state
    error is ``|reference − final| / |reference|`` in %, the control effort
    ``∫ δ_e² dt = Σ δ_e² · TAU``, and the damping ratio that of the
    second-order system with the measured overshoot
    (:func:`damping_from_overshoot`; 1.0: no overshoot). ``step_info`` is given
    as ``yfinal`` that final value, or with ``to_target`` the ``reference``
    itself: overshoot, rise and settling are then measured against the target,
    so a response that stops 3 % short never settles in 2 % (NaN) and one that
    never reaches 90 % of the step has no rise time (NaN); ``in_band`` then says
    whether it ever comes within the 2 % band at all.
    """
    if reference == 0 or not math.isfinite(reference):
        raise ValueError(f"a step response needs a nonzero finite step, got {reference}")
    control = control_module()
    t, y = np.asarray(t, dtype=np.float64), np.asarray(y, dtype=np.float64)
    window = max(1, int(round(FINAL_WINDOW / tau)))
    final = float(y[-window:].mean())
    error = abs(reference - final) / abs(reference) * 100.0
    effort = float(np.sum(np.asarray(delta, dtype=np.float64) ** 2) * tau)
    if not to_target:
        info = control.step_info(y, T=t, yfinal=final, SettlingTimeThreshold=SETTLING_THRESHOLD,
                                 RiseTimeLimits=RISE_LIMITS)
        overshoot = float(info["Overshoot"])
        return StepMetrics(overshoot, float(info["RiseTime"]), float(info["SettlingTime"]), error, effort,
                           damping_from_overshoot(overshoot))
    progress = y / reference  # 1 at the target, whichever way the step goes
    if progress.max() < RISE_LIMITS[1]:  # step_info cannot time a rise that never happens
        rise, settling = math.nan, math.nan
        overshoot = 0.0
    else:
        info = control.step_info(y, T=t, yfinal=reference, SettlingTimeThreshold=SETTLING_THRESHOLD,
                                 RiseTimeLimits=RISE_LIMITS)
        rise, settling, overshoot = float(info["RiseTime"]), float(info["SettlingTime"]), float(info["Overshoot"])
    in_band = float(np.any(np.abs(progress - 1.0) < SETTLING_THRESHOLD))
    return StepMetrics(overshoot, rise, settling, error, effort, damping_from_overshoot(overshoot), in_band)
