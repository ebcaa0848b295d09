"""The compiled loop for any task of the task protocol (§5.3, §5.4, §5.5, a stochastic or tabular task, …).

One loop serves every registered task (:mod:`amrls.envs.protocol`: the
cart-pole, the mountain car, the flight tasks, the slippery grid, Gymnasium's
toy-text tables, a user's own): the task travels in as a
:class:`~amrls.envs.protocol.Task`, whose numba type selects the task's
compiled functions at compile time; the task draws its start and its
transitions from the run's stream; and each learner featurizes the
observation with its own feature map through
:func:`amrls.features.encoders.encode` (a tabular map for a task whose
observation is a cell number) — so "aggregation based on featurization"
(§3.4.9) is learners with different maps.

A run is a sequence of episodes. It stops early, successfully, when an
episode lasts ``success_steps`` steps (cart-pole: the pole stays up for
100,000 consecutive steps), otherwise after ``max_episodes`` episodes
(cart-pole: 1,000 failures). Episodes are truncated — not terminated, so the
learners still bootstrap — at ``episode_cap`` steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from amrls.ensemble import (
    AgentState,
    EnsembleSpec,
    allocate_buffers,
    allocate_state,
    begin_episode,
    end_episode,
    ensemble_step,
    select_action,
)
from amrls.envs.protocol import Task, get_task, task_reset, task_step
from amrls.exploration.rules import exploration_parameter
from amrls.features.encoders import encode_learners
from amrls.features.maps import FeatureMap, compile_feature_maps
from amrls.runner.threads import run_compiled, run_slice
from amrls.utils.jit import kernel


@kernel(nogil=True)
def _run_one(task, first_episode, max_episodes, episode_cap, success_steps, feature_maps, ensemble, state, buffers,
             states, obs, out_steps, out_return, out_terminated):
    """One run (§3.2.2's learning procedure, episode after episode); returns the number of episodes run.

    The episodes are numbered from ``first_episode`` (the exploration schedule
    and staged weights read the number): a run that goes on from a saved agent.
    ``states`` holds the task's state at t and t+1 (rows that swap roles every
    step), ``obs`` what the learners see. The task draws its start and its transitions from the run's
    stream ``state.rng``, the learners' stream (:mod:`amrls.envs.protocol`).
    """
    n_actions = buffers.values.shape[2] - 1
    explore_kind = int(ensemble.explore[0])
    for k in range(max_episodes):
        episode = first_episode + k
        begin_episode(ensemble, state, episode)
        explore_param = exploration_parameter(ensemble.explore, episode)
        cur = 0
        task_reset(task, state.rng, states[cur], obs)
        now = 0
        encode_learners(feature_maps, obs, buffers.features[now], buffers.counts[now])
        a = select_action(ensemble, state, buffers, now, explore_kind, explore_param, n_actions)
        steps = 0
        total = 0.0
        terminated = False
        while True:
            reward, terminated = task_step(task, states[cur], a, states[1 - cur], obs, state.rng)
            cur = 1 - cur
            steps += 1
            total += reward
            if not terminated:
                encode_learners(feature_maps, obs, buffers.features[1 - now], buffers.counts[1 - now])
            a = ensemble_step(ensemble, state, buffers, now, a, reward, terminated, explore_kind, explore_param, n_actions)
            now = 1 - now
            if terminated or steps >= episode_cap:
                break
        end_episode(ensemble, state, total)
        out_steps[k] = steps
        out_return[k] = total
        out_terminated[k] = terminated
        if success_steps > 0 and steps >= success_steps:
            return k + 1
    return max_episodes


@dataclass
class ControlRecords:
    """What R runs produced.

    ``steps``, ``returns``, ``terminated`` are ``(runs, max_episodes)``; only
    the first ``episodes[r]`` entries of run r are real (the rest are 0).
    ``success[r]``: the run's last episode reached ``success_steps``.
    ``task`` and ``success_steps`` say what an episode's success is (the
    task's ``SUCCESS``, :data:`amrls.envs.protocol.SUCCESS_KINDS`): reaching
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
        """Whether episode ``e`` of run ``k`` succeeded, by the task's criterion."""
        if get_task(self.task).success == "balance":
            return bool(self.success_steps > 0 and self.steps[k, e] >= self.success_steps)
        return bool(self.terminated[k, e])

    def episode_rows(self):
        """``(run, episode, steps, return, success, cpu_seconds)`` for every episode that ran (from 1)."""
        for k, run in enumerate(self.run_index):
            for e in range(int(self.episodes[k])):
                yield (int(run), e + 1, int(self.steps[k, e]), float(self.returns[k, e]), self.episode_success(k, e),
                       round(float(self.cpu_seconds[k]), 6))


def task_feature_maps(spec: EnsembleSpec, task: Task, feature_maps=None) -> tuple[FeatureMap, ...]:
    """One feature map per learner of ``spec`` for ``task`` (one for all, one each, or the task's default),
    each checked to read what the task observes: as many numbers, or its cells for a tabular map."""
    info = task.info
    if feature_maps is None:
        feature_maps = info.default_features()
    maps = (feature_maps,) * spec.m if isinstance(feature_maps, FeatureMap) else tuple(feature_maps)
    if len(maps) != spec.m:
        raise ValueError(f"give one feature map, or one per learner ({spec.m}); got {len(maps)}")
    cells = info.observation_cells(task)
    for fm in maps:  # a map reading more numbers than the task shows would read past the observation
        if fm.kind == "tabular":
            if cells is None:
                raise ValueError(f"feature map {fm.label} reads a cell number, but task {info.name!r} observes "
                                 f"{info.obs_size} continuous numbers (it declares no observation_cells): use a "
                                 f"map over its box (grid, tiles)")
            if fm.n_states < cells:
                raise ValueError(f"feature map {fm.label} has {fm.n_states} states; task {info.name!r} observes "
                                 f"{cells} cells: use FeatureMap.tabular({cells})")
        elif fm.dim != info.obs_size:
            raise ValueError(f"feature map {fm.label} reads {fm.dim} numbers; task {info.name!r} observes "
                             f"{info.obs_size}")
    return maps


def run_control(spec: EnsembleSpec, task: str | Task, feature_maps=None, *, runs: int, max_episodes: int,
                episode_cap: int, success_steps: int = 0, seed: int = 0, stream: int | None = None,
                first_run: int = 0, random_start: bool = False, jobs: int | None = None,
                keep_state: bool = False, state: AgentState | None = None,
                first_episode: int = 0) -> ControlRecords:
    """Train ``runs`` independent copies of ``spec`` on ``task``, a registered task's name or a :class:`Task`.

    ``feature_maps`` is one :class:`FeatureMap` for every learner, or one per
    learner (aggregation based on featurization); default: the task's
    ``default_features()``. ``random_start`` switches on the random start the
    task declares (its ``RANDOM_START`` parameter; cart-pole: Gymnasium's ±0.05
    start; mountain car: anywhere in the state box); a task that declares none
    is an error. ``state`` (an :class:`AgentState` of ``runs`` runs, e.g. an
    :class:`~amrls.ensemble.AMRLSAgent`'s) goes on learning in place instead of
    fresh learners, its episodes numbered from ``first_episode``
    (``seed``, ``stream`` and ``first_run`` are then unused: the streams are the state's).
    """
    task = task if isinstance(task, Task) else get_task(task).make()
    info = task.info
    if random_start:
        task = info.random_start_task(task)
    if min(runs, max_episodes, episode_cap) < 1 or success_steps < 0 or first_run < 0:
        raise ValueError("runs, max_episodes and episode_cap must be ≥ 1; success_steps and first_run ≥ 0")
    compiled_features = compile_feature_maps(task_feature_maps(spec, task, feature_maps))
    compiled = spec.compile()
    n_features = int(compiled_features.n_features.max())
    if state is None:
        state = allocate_state(compiled, runs, n_features, info.n_actions, seed, first_run, stream=stream)
    elif state.W.shape[:3] != (runs, spec.m, info.n_actions + 1) or state.W.shape[3] < n_features:
        raise ValueError(f"the given state has W of shape {state.W.shape}; this run needs "
                         f"({runs}, {spec.m}, {info.n_actions + 1}, ≥ {n_features})")
    if first_episode < 0:
        raise ValueError(f"first_episode must be ≥ 0, got {first_episode}")
    out_steps = np.zeros((runs, max_episodes), dtype=np.int64)
    out_return = np.zeros((runs, max_episodes))
    out_terminated = np.zeros((runs, max_episodes), dtype=np.bool_)
    out_episodes = np.zeros(runs, dtype=np.int64)
    out_cpu = np.zeros(runs)
    max_active = int(compiled_features.n_active.max())

    def arguments(r):
        return (task, first_episode, max_episodes, episode_cap, success_steps, compiled_features, compiled,
                run_slice(state, r), allocate_buffers(spec.m, info.n_actions, max_active),
                np.zeros((2, info.state_size)), np.zeros(info.obs_size), out_steps[r],
                out_return[r], out_terminated[r])

    run_compiled(_run_one, arguments, runs, jobs, out_episodes, out_cpu)
    last = out_steps[np.arange(runs), np.maximum(out_episodes - 1, 0)]
    success = (last >= success_steps) if success_steps > 0 else np.zeros(runs, dtype=bool)
    return ControlRecords(info.name, success_steps, out_steps, out_return, out_terminated, out_episodes, success,
                          out_cpu, np.arange(first_run, first_run + runs), state if keep_state else None)
