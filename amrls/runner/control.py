"""The compiled loop for continuous-state control: cart-pole (§5.3) and mountain car (§5.4).

One loop serves both tasks (and later the flight-control tasks): the task is
an integer code dispatched inside the kernels :func:`control_reset` and
:func:`control_step`, and each learner featurizes the observation with its own
feature map through :func:`amrls.features.encoders.encode` — so "aggregation
based on featurization" (§3.4.9) is learners with different maps. (numba
cannot cache a function passed as an argument, hence codes, not callables.)

A run is a sequence of episodes. It stops early, successfully, when an
episode lasts ``success_steps`` steps (cart-pole: the pole stays up for
100,000 consecutive steps), otherwise after ``max_episodes`` episodes
(cart-pole: 1,000 failures). Episodes are truncated — not terminated, so the
learners still bootstrap — at ``episode_cap`` steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from amrls.ensemble import (
    AgentState,
    EnsembleSpec,
    allocate_state,
    begin_episode,
    ensemble_learn,
    ensemble_select,
)
from amrls.envs.cartpole import cartpole_random_start, cartpole_reward, cartpole_step
from amrls.envs.mountain_car import (
    mountain_car_anywhere_start,
    mountain_car_reward,
    mountain_car_start,
    mountain_car_step,
)
from amrls.features.encoders import encode
from amrls.features.maps import FeatureMap, compile_feature_maps
from amrls.exploration.rules import exploration_parameter
from amrls.runner.threads import numba_threads
from amrls.utils.clock import thread_cpu_time
from amrls.utils.jit import kernel
from amrls.utils.rng import uniform
from amrls.weights.online import end_episode_weights, update_weights

CARTPOLE = 0
MOUNTAIN_CAR = 1
TASKS = {"cartpole": CARTPOLE, "mountain_car": MOUNTAIN_CAR}
OBS_DIM = {CARTPOLE: 4, MOUNTAIN_CAR: 2}
N_ACTIONS = {CARTPOLE: 2, MOUNTAIN_CAR: 3}


@kernel
def control_reset(task, random_start, obs, rng):
    """The start state of an episode into ``obs``.

    Cart-pole: at rest (§5.3.1), or Gymnasium's ±0.05 with ``random_start``.
    Mountain car: Gymnasium's x ~ U[−0.6, −0.4), v = 0, or anywhere in the
    state box with ``random_start``.
    """
    if task == CARTPOLE:
        if random_start:
            x, x_dot, theta, theta_dot = cartpole_random_start(uniform(rng), uniform(rng), uniform(rng), uniform(rng))
        else:
            x, x_dot, theta, theta_dot = 0.0, 0.0, 0.0, 0.0  # §5.3.1
        obs[0], obs[1], obs[2], obs[3] = x, x_dot, theta, theta_dot
    elif random_start:
        obs[0], obs[1] = mountain_car_anywhere_start(uniform(rng), uniform(rng))
    else:
        obs[0], obs[1] = mountain_car_start(uniform(rng))


@kernel
def control_step(task, obs, action):
    """Advance ``obs`` in place by one step of ``action``; returns ``(reward, terminated)``."""
    if task == CARTPOLE:
        x, x_dot, theta, theta_dot, failed = cartpole_step(obs[0], obs[1], obs[2], obs[3], action)
        obs[0], obs[1], obs[2], obs[3] = x, x_dot, theta, theta_dot
        return cartpole_reward(failed), failed
    x, v, reached = mountain_car_step(obs[0], obs[1], action)
    obs[0], obs[1] = x, v
    return mountain_car_reward(reached), reached


@kernel
def _featurize(feature_kinds, feature_ints, feature_floats, obs, features, counts):
    for i in range(feature_kinds.shape[0]):
        counts[i] = encode(feature_kinds[i], feature_ints[i], feature_floats[i], obs, features[i])


@kernel
def _run_one(task, random_start, max_episodes, episode_cap, success_steps, feature_kinds, feature_ints,
             feature_floats, int_params, float_params, rule, weighted, explore, weight_method, weight_params,
             stage_starts, stage_weights, W, rho, trace_slot, trace_value, trace_count, pos, weights,
             weight_memory, rng, obs, values, probs, votes, scores, ones, work, features, counts, out_steps,
             out_return, out_terminated):
    """One run (§3.2.2's learning procedure, episode after episode); returns the number of episodes run.

    ``values``, ``features`` and ``counts`` hold two time slices (t and t+1)
    that swap roles every step.
    """
    m = int_params.shape[0]
    n_actions = values.shape[2] - 1
    explore_kind = int(explore[0])
    for episode in range(max_episodes):
        begin_episode(int_params, trace_slot, trace_count, pos, weight_method, stage_starts,
                      stage_weights, weights, episode)
        epsilon = exploration_parameter(explore, episode)
        control_reset(task, random_start, obs, rng)
        now = 0
        _featurize(feature_kinds, feature_ints, feature_floats, obs, features[now], counts[now])
        a = ensemble_select(int_params, float_params, rule, weighted, weights, explore_kind, epsilon, W,
                            features[now], counts[now], n_actions, rng, values[now], probs, votes, scores, ones, work)
        steps = 0
        total = 0.0
        terminated = False
        while True:
            reward, terminated = control_step(task, obs, a)
            steps += 1
            total += reward
            update_weights(weight_method, weight_params, weights, votes, a, reward, weight_memory, m)
            after = 1 - now
            a_next = 0
            if not terminated:
                _featurize(feature_kinds, feature_ints, feature_floats, obs, features[after], counts[after])
                a_next = ensemble_select(int_params, float_params, rule, weighted, weights, explore_kind, epsilon,
                                         W, features[after], counts[after], n_actions, rng, values[after], probs,
                                         votes, scores, ones, work)
            ensemble_learn(int_params, float_params, W, rho, trace_slot, trace_value, trace_count, pos,
                           features[now], counts[now], a, reward, values[after], a_next, terminated, n_actions)
            if terminated or steps >= episode_cap:
                break
            a, now = a_next, after
        end_episode_weights(weight_method, weight_params, weights, weight_memory, total, m)
        out_steps[episode] = steps
        out_return[episode] = total
        out_terminated[episode] = terminated
        if success_steps > 0 and steps >= success_steps:
            return episode + 1
    return max_episodes


@njit(cache=True, parallel=True)
def _run_batch(task, random_start, max_episodes, episode_cap, success_steps, feature_kinds, feature_ints,
               feature_floats, max_active, int_params, float_params, rule, weighted, explore, weight_method,
               weight_params, stage_starts, stage_weights, W, rho, trace_slot, trace_value,
               trace_count, pos, weights, weight_memory, rng, n_actions, obs_dim, out_steps, out_return,
               out_terminated, out_episodes, out_cpu):
    m = int_params.shape[0]
    for r in prange(W.shape[0]):
        t0 = thread_cpu_time()
        out_episodes[r] = _run_one(
            task, random_start, max_episodes, episode_cap, success_steps, feature_kinds, feature_ints,
            feature_floats, int_params, float_params, rule, weighted, explore, weight_method, weight_params,
            stage_starts, stage_weights, W[r], rho[r], trace_slot[r], trace_value[r],
            trace_count[r], pos[r], weights[r], weight_memory[r], rng[r], np.zeros(obs_dim),
            np.zeros((2, m, n_actions + 1)), np.zeros((m, n_actions)), np.zeros(m, dtype=np.int64),
            np.zeros(n_actions), np.ones(m), np.zeros((3, n_actions)), np.zeros((2, m, max_active), dtype=np.int64),
            np.zeros((2, m), dtype=np.int64), out_steps[r], out_return[r], out_terminated[r])
        out_cpu[r] = thread_cpu_time() - t0


@dataclass
class ControlRecords:
    """What R runs produced.

    ``steps``, ``returns``, ``terminated`` are ``(runs, max_episodes)``; only
    the first ``episodes[r]`` entries of run r are real (the rest are 0).
    ``success[r]``: the run's last episode reached ``success_steps``.
    ``task`` and ``success_steps`` say what an episode's success is: reaching
    the goal (mountain car) or lasting ``success_steps`` steps (cart-pole).
    """

    task: str
    success_steps: int
    steps: np.ndarray
    returns: np.ndarray
    terminated: np.ndarray
    episodes: np.ndarray
    success: np.ndarray
    cpu_seconds: np.ndarray
    run_index: np.ndarray
    state: AgentState | None = None

    @property
    def total_steps(self) -> np.ndarray:
        return self.steps.sum(axis=1)

    def episode_success(self, k: int, e: int) -> bool:
        """Whether episode ``e`` of run ``k`` succeeded: reached the goal, or lasted ``success_steps`` steps."""
        if self.task == "cartpole":
            return bool(self.success_steps > 0 and self.steps[k, e] >= self.success_steps)
        return bool(self.terminated[k, e])

    def episode_rows(self):
        """``(run, episode, steps, return, success, cpu_seconds)`` for every episode that ran (from 1)."""
        for k, run in enumerate(self.run_index):
            for e in range(int(self.episodes[k])):
                yield (int(run), e + 1, int(self.steps[k, e]), float(self.returns[k, e]), self.episode_success(k, e),
                       round(float(self.cpu_seconds[k]), 6))

    @staticmethod
    def concatenate(parts: list["ControlRecords"]) -> "ControlRecords":
        return ControlRecords(parts[0].task, parts[0].success_steps,
                              *(np.concatenate([getattr(p, f) for p in parts]) for f in
                                ("steps", "returns", "terminated", "episodes", "success", "cpu_seconds",
                                 "run_index")))


def run_control(spec: EnsembleSpec, task: str, feature_maps, *, runs: int, max_episodes: int, episode_cap: int,
                success_steps: int = 0, seed: int = 0, stream: int | None = None, first_run: int = 0,
                random_start: bool = False, jobs: int | None = None, keep_state: bool = False) -> ControlRecords:
    """Train ``runs`` independent copies of ``spec`` on ``task`` (``cartpole`` or ``mountain_car``).

    ``feature_maps`` is one :class:`FeatureMap` for every learner, or one per
    learner (aggregation based on featurization).
    """
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; choose one of {', '.join(TASKS)}")
    if min(runs, max_episodes, episode_cap) < 1 or success_steps < 0 or first_run < 0:
        raise ValueError("runs, max_episodes and episode_cap must be ≥ 1; success_steps and first_run ≥ 0")
    code = TASKS[task]
    maps = (feature_maps,) * spec.m if isinstance(feature_maps, FeatureMap) else tuple(feature_maps)
    if len(maps) != spec.m:
        raise ValueError(f"give one feature map, or one per learner ({spec.m}); got {len(maps)}")
    compiled_features = compile_feature_maps(maps)
    compiled = spec.compile()
    n_actions = N_ACTIONS[code]
    state = allocate_state(compiled, runs, int(compiled_features.n_features.max()), n_actions, seed, first_run,
                           stream=stream)
    out_steps = np.zeros((runs, max_episodes), dtype=np.int64)
    out_return = np.zeros((runs, max_episodes))
    out_terminated = np.zeros((runs, max_episodes), dtype=np.bool_)
    out_episodes = np.zeros(runs, dtype=np.int64)
    out_cpu = np.zeros(runs)
    with numba_threads(jobs):
        _run_batch(code, random_start, max_episodes, episode_cap, success_steps, compiled_features.kinds,
                   compiled_features.int_params, compiled_features.float_params,
                   int(compiled_features.n_active.max()), compiled.int_params, compiled.float_params, compiled.rule,
                   compiled.weighted, compiled.explore, compiled.weight_method, compiled.weight_params,
                   compiled.stage_starts, compiled.stage_weights, *state, n_actions, OBS_DIM[code], out_steps,
                   out_return, out_terminated, out_episodes, out_cpu)
    last = out_steps[np.arange(runs), np.maximum(out_episodes - 1, 0)]
    success = (last >= success_steps) if success_steps > 0 else np.zeros(runs, dtype=bool)
    return ControlRecords(task, success_steps, out_steps, out_return, out_terminated, out_episodes, success, out_cpu,
                          np.arange(first_run, first_run + runs), state if keep_state else None)
