"""GARL's ``evaluation()`` (§4.1.5): a whole population × start states in one compiled loop over ``prange``.

Each (policy, start state) pair is one episode of the task protocol
(:mod:`amrls.envs.protocol`): the start state is copied in, the observation
made (``task_observe``), then ``task_step`` with the policy's action
(:func:`amrls.evolution.policies.policy_action`) until the task terminates or
``max_steps`` steps have run. A *fitness function* turns the episode into a
number; a policy's fitness is the mean over its start states.

Fitness functions are compiled functions ``fitness(steps, total_reward,
terminated, final_obs, fit_params) -> float``, passed to the loop as an
argument (numba compiles the loop once per function and caches it):

* :func:`balance_fitness` — Eqs. (4.8)–(4.10) for the cart-pole:
  ``0.1·i`` for an episode that fails after ``i`` steps; an episode that lasts
  its ``max_steps`` (100,000 in §4.2.1) without failing scores
  ``0.1·max_steps + 50(1 − |x/2.4|)``, ``x`` the cart's final position. The
  constants are ``fit_params`` = ``(per-step reward 0.1, bonus 50, limit
  2.4, index of x in the observation 0)``, so the same rule serves any task
  whose success is balancing (``SUCCESS == "balance"``).
* :func:`return_fitness` — the episode's return, the sum of the task's
  rewards (any task; :mod:`amrls.evolution.operators` says how a non-positive
  fitness enters Eq. 4.6).
* any user function of the same signature, compiled with ``numba.njit``.

What an episode's ``total_reward`` sums is a *step value*, also a compiled
argument, ``step_value(reward, obs, terminated, fit_params) -> float`` of each
step (``obs`` the observation after it): by default :func:`task_reward`, the
task's reward itself; :func:`error_reward` is Eq. (4.1)'s
``REWARD·(1 − |h/h_limit|)``, a fitness that sees every step's error and not
only the episode's end.

Nothing here is random: the dynamics and the policies are deterministic, and
the start states come from the caller (:mod:`amrls.evolution.garl` draws
them from streams of (seed, generation)), so the fitness of a population
does not depend on how its episodes are spread over threads.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from numba import njit, prange

from amrls.envs.protocol import Task, task_observe, task_step
from amrls.evolution.policies import ACTIONS, EBP, KIND_NAMES, genome_size, kind_code, n_terms, prepare_ebp
from amrls.runner.threads import numba_threads
from amrls.utils.jit import kernel

# fit_params of balance_fitness
STEP_REWARD, SUCCESS_BONUS, POSITION_LIMIT, POSITION_INDEX = range(4)
CARTPOLE_FIT_PARAMS = (0.1, 50.0, 2.4, 0.0)
"""Eqs. (4.8)–(4.10): 0.1 per balanced step; on success the bonus 50(1 − |x/2.4|), x = observation 0."""


@njit(cache=True)
def balance_fitness(steps, total_reward, terminated, final_obs, fit_params):
    """Eq. (4.10): ``0.1·i`` if the episode failed after ``i`` steps, else ``0.1·steps + 50(1 − |x/2.4|)``."""
    value = fit_params[STEP_REWARD] * steps
    if not terminated:
        x = final_obs[int(fit_params[POSITION_INDEX])]
        value += fit_params[SUCCESS_BONUS] * (1.0 - abs(x / fit_params[POSITION_LIMIT]))
    return value


@njit(cache=True)
def task_reward(reward, obs, terminated, fit_params):
    """The default step value: the task's own reward."""
    return reward


# fit_params of error_reward (Eq. 4.1)
ERROR_REWARD, ERROR_LIMIT, ERROR_INDEX = range(3)


@njit(cache=True)
def error_reward(reward, obs, terminated, fit_params):
    """Eq. (4.1)'s step value: ``REWARD·(1 − |e/e_limit|)`` for a step that does not fail, 0 for one that fails.

    ``fit_params`` = ``(REWARD, e_limit, index of e in the observation)``: e is
    the altitude perturbation h and e_limit its limit in §5.5.2; any task's
    error variable (the pitch error, the cart's position) fits the same rule.
    The failing step scores 0, since Eq. (4.1) sums a *positive* reward.
    """
    if terminated:
        return 0.0
    e = obs[int(fit_params[ERROR_INDEX])]
    return fit_params[ERROR_REWARD] * (1.0 - abs(e / fit_params[ERROR_LIMIT]))


@njit(cache=True)
def return_fitness(steps, total_reward, terminated, final_obs, fit_params):
    """The episode's return (the sum of the task's rewards)."""
    return total_reward


@kernel
def run_episode(task, action, genome, scale, prep, n_actions, start, max_steps, states, obs, work, step_value,
                fit_params):
    """One episode of a policy from ``start``; returns ``(steps, Σ step_value, terminated)``.

    ``action`` is the kind's step function (:data:`~amrls.evolution.policies.ACTIONS`), ``prep`` the
    EBP's prepared exemplars (:func:`~amrls.evolution.policies.prepare_ebp`). ``states`` (2 × state
    size) holds the state at t and t+1 (rows swap roles each step); on return ``obs`` is the last
    observation.
    """
    cur = 0
    for j in range(start.shape[0]):
        states[0, j] = start[j]
    task_observe(task, states[0], obs)
    steps = 0
    total = 0.0
    terminated = False
    while steps < max_steps and not terminated:
        a = action(genome, obs, scale, prep, n_actions, work)
        reward, terminated = task_step(task, states[cur], a, states[1 - cur], obs)
        cur = 1 - cur
        total += step_value(reward, obs, terminated, fit_params)
        steps += 1
    return steps, total, terminated


@njit(cache=True, parallel=True)
def _evaluate(task, kind, action, genomes, scale, n_actions, starts, max_steps, fitness, step_value, fit_params,
              work_size, out_fitness, out_steps):
    n_policies, n_starts = out_fitness.shape
    state_size = starts.shape[1]
    obs_size = scale.shape[0]
    n_exemplars = genomes.shape[1] // (obs_size + 1) if kind == EBP else 1
    for k in prange(n_policies * n_starts):
        p = k // n_starts
        s = k % n_starts
        states = np.empty((2, state_size))
        obs = np.empty(obs_size)
        work = np.empty(work_size)
        prep = np.empty((obs_size + 1, n_exemplars))
        if kind == EBP:
            prepare_ebp(genomes[p], scale, prep)
        steps, total, terminated = run_episode(task, action, genomes[p], scale, prep, n_actions, starts[s],
                                               max_steps, states, obs, work, step_value, fit_params)
        out_steps[p, s] = steps
        out_fitness[p, s] = fitness(steps, total, terminated, obs, fit_params)


def default_fitness(task: Task) -> tuple[Callable, np.ndarray]:
    """The fitness a task is searched with when none is given: Eq. (4.10) for a balancing task (its position
    limit the task's ``x_threshold`` when it has one), else the episode return."""
    info = task.info
    if info.success == "balance":
        params = np.array(CARTPOLE_FIT_PARAMS)
        if "x_threshold" in info.parameter_names:
            params[POSITION_LIMIT] = task.params[info.parameter_names.index("x_threshold")]
        return balance_fitness, params
    return return_fitness, np.zeros(1)


def evaluate_population(task: Task, kind, genomes, starts, *, max_steps: int, scale=None, fitness=None,
                        fit_params=None, step_value=None, jobs: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Fitness of every policy on every start state: ``(fitness (P, S), steps (P, S))``.

    ``genomes`` is ``(P, genome size)``, ``starts`` ``(S, state size)`` task
    states; ``scale`` the EBP distance scaling (default ones); ``fitness`` a
    compiled fitness function (module docstring; default
    :func:`default_fitness` of the task) with its ``fit_params``; ``step_value``
    what the episode's return sums (default :func:`task_reward`; it reads the
    same ``fit_params``).
    """
    info = task.info
    code = kind_code(kind)
    genomes = np.ascontiguousarray(np.atleast_2d(genomes), dtype=np.float64)
    starts = np.ascontiguousarray(np.atleast_2d(starts), dtype=np.float64)
    if starts.shape[1] != info.state_size:
        raise ValueError(f"start states have {starts.shape[1]} variables; task {info.name!r} has {info.state_size}")
    if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or max_steps < 1:
        raise ValueError(f"max_steps must be an integer ≥ 1, got {max_steps!r}")
    width = info.obs_size + 1
    size = genome_size(code, info.obs_size, info.n_actions, max(genomes.shape[1] // width, 1))
    if (genomes.shape[1] != size) if code != EBP else (genomes.shape[1] % width or not genomes.shape[1]):
        need = f"a multiple of {width} (N_g exemplars of {info.obs_size} + 1)" if code == EBP else str(size)
        raise ValueError(f"{KIND_NAMES[code]} policies on task {info.name!r} have genomes of {need} numbers; "
                         f"got {genomes.shape[1]}")
    scale = np.ones(info.obs_size) if scale is None else np.ascontiguousarray(scale, dtype=np.float64)
    if scale.shape != (info.obs_size,):
        raise ValueError(f"scale must have {info.obs_size} entries, got shape {scale.shape}")
    if fitness is None:
        fitness, default_params = default_fitness(task)
        fit_params = default_params if fit_params is None else fit_params
    fit_params = np.ascontiguousarray(np.atleast_1d(np.zeros(1) if fit_params is None else fit_params),
                                      dtype=np.float64)
    out_fitness = np.zeros((genomes.shape[0], starts.shape[0]))
    out_steps = np.zeros((genomes.shape[0], starts.shape[0]), dtype=np.int64)
    work_size = max(n_terms(info.obs_size), genomes.shape[1] // width, 1)
    with numba_threads(jobs):
        _evaluate(task, code, ACTIONS[code], genomes, scale, info.n_actions, starts, int(max_steps), fitness,
                  task_reward if step_value is None else step_value, fit_params, work_size, out_fitness, out_steps)
    return out_fitness, out_steps
