"""The one compiled single-agent loop, for any task of the task protocol (§5.1, §5.3, §5.4, §5.5, a user's own).

One loop serves every registered task (:mod:`amrls.envs.protocol`: the maze
of §5.1 (:mod:`amrls.envs.maze_task`, :func:`run_maze`), the cart-pole, the
mountain car, the flight tasks, the slippery grid, Gymnasium's toy-text
tables, a user's own), and every way they are run: episodes until a success
or a count, a budget of steps (:mod:`amrls.runner.budget`), the greedy path
after a run, exploration-free evaluations (:func:`run_greedy`). Only the
pursuit domain, several agents stepping together, has its own loop
(:mod:`amrls.runner.pursuit`; docs/contributing.md says why). The task travels in as a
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
learners still bootstrap — at ``episode_cap`` steps. A task's ``episode_start``
event (the maze's noise obstacle) runs before each episode, on the run's own
copies of the task's ``RUN_ARRAYS``.

What the loop specialises on at compile time, so the maze's few-instruction
step costs what its own loop's did: the action count (the task type's
constant, :func:`~amrls.envs.protocol.task_sizes`: the loops over the actions
unroll), the episode's step loop in a function of its own
(:func:`_run_episode`), and, for a task that observes a cell with every
learner on a tabular map, a direct write of the cell instead of the encoder
(``feature_maps`` ``None``, :func:`loop_features`) — other tasks compile as before.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import types
from numba.extending import overload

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
from amrls.envs.maze import GOAL_REWARD, STEP_REWARD, MazeLayout
from amrls.envs.protocol import Task, get_task, task_episode_start, task_reset, task_sizes, task_step
from amrls.exploration.rules import EPSILON_GREEDY, exploration_parameter
from amrls.features.encoders import encode_learners
from amrls.features.maps import FeatureMap, compile_feature_maps
from amrls.runner.threads import run_compiled, run_slice
from amrls.utils.jit import kernel


def _observe(feature_maps, obs, buffers, now):
    """Every learner's features of ``obs`` into ``buffers.features[now]`` (:func:`encode_learners`).

    The body runs only with ``NUMBA_DISABLE_JIT=1``; compiled code uses the overload below. ``feature_maps``
    ``None`` (:func:`loop_features`: the task observes one cell and every map is a table over the cells)
    compiles to a direct write of the cell, the count already 1 (``buffers.counts``): no call, no dispatch on
    the map's kind — the maze's step is a few loads and stores, and encoding would be a fifth of it.
    """
    if feature_maps is None:
        for i in range(buffers.features.shape[1]):
            buffers.features[now, i, 0] = int(obs[0])
    else:
        encode_learners(feature_maps, obs, buffers.features[now], buffers.counts[now])


@overload(_observe, inline="always")
def _observe_overload(feature_maps, obs, buffers, now):
    if isinstance(feature_maps, types.NoneType):
        def cell(feature_maps, obs, buffers, now):
            for i in range(buffers.features.shape[1]):
                buffers.features[now, i, 0] = int(obs[0])

        return cell

    def encoded(feature_maps, obs, buffers, now):
        encode_learners(feature_maps, obs, buffers.features[now], buffers.counts[now])

    return encoded


@kernel
def _run_episode(task, episode_cap, feature_maps, ensemble, state, buffers, states, obs, explore_kind,
                 explore_param):
    """One episode of §3.2.2's learning procedure; returns ``(steps, return, terminated)``.

    Its own (not inlined) function, so the step loop has the registers to itself (measured on the maze 5–15 %
    faster than the same loop inside :func:`_run_one`). The action count is the task's compile-time constant
    (:func:`~amrls.envs.protocol.task_sizes`), so the loops over the actions (Q(s, ·), the tie-breaking argmax)
    are compiled for exactly that many.
    """
    n_actions = task_sizes(task)[2]
    current, following = states[0], states[1]  # swapped every step: no view of ``states`` made per step
    task_reset(task, state.rng, current, obs)
    now = 0
    _observe(feature_maps, obs, buffers, now)
    a = select_action(ensemble, state, buffers, now, explore_kind, explore_param, n_actions)
    steps = 0
    total = 0.0
    while True:
        reward, terminated = task_step(task, current, a, following, obs, state.rng)
        current, following = following, current
        steps += 1
        total += reward
        if not terminated:
            _observe(feature_maps, obs, buffers, 1 - now)
        a = ensemble_step(ensemble, state, buffers, now, a, reward, terminated, explore_kind, explore_param, n_actions)
        now = 1 - now
        if terminated or steps >= episode_cap:
            return steps, total, terminated


@kernel
def _greedy_episode(task, cap, feature_maps, ensemble, state, buffers, states, obs, total):
    """One exploration-free episode without learning (ε = 0, ties at random from ``state.rng``), at most ``cap``
    steps; returns ``(steps, total, terminated)``, its rewards added to ``total`` one by one (so a mean over
    episodes sums the rewards in the order they came)."""
    n_actions = task_sizes(task)[2]
    # ε-greedy as an int64 value, not a compile-time constant, so that this call has the types of an episode's
    # selection and shares its compiled select_action (a constant compiled a second one: ~7 s of CPU cold).
    greedy = np.int64(EPSILON_GREEDY)
    cur = 0
    task_reset(task, state.rng, states[cur], obs)
    for steps in range(1, cap + 1):
        _observe(feature_maps, obs, buffers, 0)
        a = select_action(ensemble, state, buffers, 0, greedy, 0.0, n_actions)
        reward, terminated = task_step(task, states[cur], a, states[1 - cur], obs, state.rng)
        cur = 1 - cur
        total += reward
        if terminated:
            return steps, total, True
    return cap, total, False


@kernel(nogil=True)
def _run_one(task, greedy_task, first_episode, max_episodes, episode_cap, success_steps, budget, greedy_cap,
             feature_maps, ensemble, state, buffers, states, obs, out_steps, out_return, out_terminated, out_greedy):
    """One run (§3.2.2's learning procedure, episode after episode); returns the number of episodes run.

    The episodes are numbered from ``first_episode`` (the exploration schedule
    and staged weights read the number): a run that goes on from a saved agent.
    The run stops after an episode of ``success_steps`` steps (if > 0) or once
    it has used ``budget`` steps (if > 0; the episode that crosses it is
    finished). Then, if ``greedy_cap`` > 0, ``out_greedy[0]`` is the length of
    one exploration-free episode of ``greedy_task`` (the task from its fixed
    start), −1 if it has not terminated after ``greedy_cap`` steps.
    ``states`` holds the task's state at t and t+1 (rows that swap roles every
    step), ``obs`` what the learners see. The task draws its start, its
    transitions and its episode events from the run's stream ``state.rng``, the
    learners' stream (:mod:`amrls.envs.protocol`); ``task`` is the run's own
    (its ``RUN_ARRAYS`` copied).
    """
    explore_kind = int(ensemble.explore[0])
    episodes = max_episodes
    used = 0
    for k in range(max_episodes):
        episode = first_episode + k
        task_episode_start(task, state.rng, episode)
        begin_episode(ensemble, state, episode)
        explore_param = exploration_parameter(ensemble.explore, episode)
        steps, total, terminated = _run_episode(task, episode_cap, feature_maps, ensemble, state, buffers, states,
                                                obs, explore_kind, explore_param)
        end_episode(ensemble, state, total)
        out_steps[k] = steps
        out_return[k] = total
        out_terminated[k] = terminated
        used += steps
        if (success_steps > 0 and steps >= success_steps) or (budget > 0 and used >= budget):
            episodes = k + 1
            break
    if greedy_cap > 0:
        steps, _, terminated = _greedy_episode(greedy_task, greedy_cap, feature_maps, ensemble, state, buffers,
                                               states, obs, 0.0)
        out_greedy[0] = steps if terminated else -1
    return episodes


@kernel(nogil=True)
def _greedy_run(task, episodes, episode_cap, feature_maps, ensemble, state, buffers, states, obs, out_steps):
    """The mean return of ``episodes`` exploration-free episodes (:func:`_greedy_episode`); their mean length into
    ``out_steps[0]``."""
    total = 0.0
    length = 0.0
    for _ in range(episodes):
        steps, total, _ = _greedy_episode(task, episode_cap, feature_maps, ensemble, state, buffers, states, obs,
                                          total)
        length += steps
    out_steps[0] = length / episodes
    return total / episodes


@dataclass
class ControlRecords:
    """What R runs produced.

    ``steps``, ``returns``, ``terminated`` are ``(runs, max_episodes)``; only
    the first ``episodes[r]`` entries of run r are real (the rest are 0).
    ``success[r]``: the run's last episode reached ``success_steps``.
    ``task`` and ``success_steps`` say what an episode's success is (the
    task's ``SUCCESS``, :data:`amrls.envs.protocol.SUCCESS_KINDS`): reaching
    the goal (mountain car) or lasting ``success_steps`` steps (cart-pole).
    ``greedy_steps[r]`` (when ``run_control(greedy_cap=…)`` asked for it): the
    length of the exploration-free episode from the task's fixed start after
    the run, −1 if it did not terminate within the cap.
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
    greedy_steps: np.ndarray | None = None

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


def loop_features(spec: EnsembleSpec, task: Task, feature_maps=None):
    """``(features, n_features, max_active)`` for the compiled loop: the learners' compiled maps
    (:func:`task_feature_maps`), or ``None`` when the task observes one cell and every map is a table over the
    cells (then the loop writes the cell itself: :func:`_observe`), the table size, the most active features."""
    maps = task_feature_maps(spec, task, feature_maps)
    compiled = compile_feature_maps(maps)
    direct = task.info.discrete and all(fm.kind == "tabular" for fm in maps)
    return (None if direct else compiled), int(compiled.n_features.max()), int(compiled.n_active.max())


def _buffers(spec: EnsembleSpec, n_actions: int, features, max_active: int):
    buffers = allocate_buffers(spec.m, n_actions, max_active)
    if features is None:
        buffers.counts[:] = 1  # one active feature, the cell (_observe writes it)
    return buffers


def run_control(spec: EnsembleSpec, task: str | Task, feature_maps=None, *, runs: int, max_episodes: int,
                episode_cap: int, success_steps: int = 0, seed: int = 0, stream: int | None = None,
                first_run: int = 0, random_start: bool = False, jobs: int | None = None,
                keep_state: bool = False, state: AgentState | None = None,
                first_episode: int = 0, budget: int = 0, greedy_cap: int = 0) -> ControlRecords:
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
    ``budget`` > 0 stops a run once it has used that many steps (the episode
    that crosses it is finished; :func:`amrls.runner.budget.run_control_budget`);
    ``greedy_cap`` > 0 ends each run with one exploration-free episode from the
    task's fixed start (``records.greedy_steps``, −1: not terminated in
    ``greedy_cap`` steps) on the run's stream.
    """
    task = task if isinstance(task, Task) else get_task(task).make()
    info = task.info
    greedy_task = info.random_start_task(task, 0.0) if info.random_start else task
    if random_start:
        task = info.random_start_task(task)
    if min(runs, max_episodes, episode_cap) < 1 or min(success_steps, first_run, budget, greedy_cap) < 0:
        raise ValueError("runs, max_episodes and episode_cap must be ≥ 1; success_steps, first_run, budget and "
                         "greedy_cap ≥ 0")
    features, n_features, max_active = loop_features(spec, task, feature_maps)
    compiled = spec.compile()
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
    out_greedy = np.full(runs, -1, dtype=np.int64)
    out_cpu = np.zeros(runs)

    def arguments(r):
        return (info.run_task(task), greedy_task, first_episode, max_episodes, episode_cap, success_steps, budget,
                greedy_cap, features, compiled, run_slice(state, r), _buffers(spec, info.n_actions, features, max_active),
                np.zeros((2, info.state_size)), np.zeros(info.obs_size), out_steps[r], out_return[r],
                out_terminated[r], out_greedy[r:r + 1])

    run_compiled(_run_one, arguments, runs, jobs, out_episodes, out_cpu)
    last = out_steps[np.arange(runs), np.maximum(out_episodes - 1, 0)]
    success = (last >= success_steps) if success_steps > 0 else np.zeros(runs, dtype=bool)
    return ControlRecords(info.name, success_steps, out_steps, out_return, out_terminated, out_episodes, success,
                          out_cpu, np.arange(first_run, first_run + runs), state if keep_state else None,
                          out_greedy if greedy_cap > 0 else None)


def run_greedy(spec: EnsembleSpec, task: str | Task, feature_maps, state: AgentState, *, episodes: int,
               episode_cap: int, jobs: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Each run's (mean return, mean steps) of ``episodes`` exploration-free episodes of ``state`` on ``task``,
    without learning, ties and the task's draws from ``state.rng`` (which they advance; nothing else changes)."""
    task = task if isinstance(task, Task) else get_task(task).make()
    info = task.info
    features, _, max_active = loop_features(spec, task, feature_maps)
    compiled = spec.compile()
    runs = state.W.shape[0]
    out, out_steps, out_cpu = np.zeros(runs), np.zeros((runs, 1)), np.zeros(runs)

    def arguments(r):
        return (task, episodes, episode_cap, features, compiled, run_slice(state, r),
                _buffers(spec, info.n_actions, features, max_active), np.zeros((2, info.state_size)),
                np.zeros(info.obs_size), out_steps[r])

    run_compiled(_greedy_run, arguments, runs, jobs, out, out_cpu)
    return out, out_steps[:, 0]


# --------------------------------------------------------------------------- the maze (§5.1)


@dataclass
class MazeRecords:
    """What R runs of one ensemble on one maze produced.

    ``steps``, ``returns`` and ``success`` are ``(runs, episodes)``; ``greedy_steps``
    is the length of the exploration-free path from the start after the last
    episode (−1: it does not reach the goal); ``cpu_seconds`` is the CPU time of
    each run's thread; ``run_index`` the runs' indices under the seed.
    """

    steps: np.ndarray
    returns: np.ndarray
    success: np.ndarray
    greedy_steps: np.ndarray
    cpu_seconds: np.ndarray
    run_index: np.ndarray
    state: AgentState | None = None

    def episode_rows(self):
        """``(run, episode, steps, return, success, cpu_seconds)`` for every run and episode (episodes from 1)."""
        for k, run in enumerate(self.run_index):
            for e in range(self.steps.shape[1]):
                yield (int(run), e + 1, int(self.steps[k, e]), float(self.returns[k, e]), bool(self.success[k, e]),
                       round(float(self.cpu_seconds[k]), 6))


def run_maze(spec: EnsembleSpec, maze: MazeLayout, *, runs: int, episodes: int, seed: int = 0, first_run: int = 0,
             random_start: bool = False, noise: tuple[int, int] | None = None, max_steps: int = 10_000,
             rewards: tuple[float, float] = (STEP_REWARD, GOAL_REWARD), stream: int | None = None,
             jobs: int | None = None, keep_state: bool = False) -> MazeRecords:
    """Train ``runs`` independent copies of ``spec`` on ``maze`` for ``episodes`` episodes each.

    The maze is a task of the protocol (:func:`amrls.envs.maze_task.maze_task`)
    run by :func:`run_control`, its greedy path after the run capped at 4 × the
    maze's cells. ``noise=(first_episode, duration)`` adds the moving obstacle
    of Fig. 5.3; ``rewards=(step, goal)`` sets the maze's rewards; ``stream``
    selects an independent family of run streams under the same seed (one per
    condition). ``jobs`` threads (default: all cores) share the runs; the
    records are the same for any ``jobs``.
    """
    from amrls.envs.maze_task import maze_task

    if runs < 1 or episodes < 1 or max_steps < 1:
        raise ValueError(f"runs, episodes and max_steps must be ≥ 1, got {runs}, {episodes}, {max_steps}")
    if first_run < 0:
        raise ValueError(f"first_run must be ≥ 0, got {first_run}")
    if jobs is not None and jobs < 1:
        raise ValueError(f"jobs must be ≥ 1, got {jobs}")
    if noise is not None and (len(noise) != 2 or noise[0] < 0 or noise[1] < 1):
        raise ValueError(f"noise must be (first_episode ≥ 0, duration ≥ 1), got {noise!r}")
    if not all(np.isfinite(rewards)):
        raise ValueError(f"rewards must be finite, got {rewards!r}")
    task = maze_task(maze, random_start=random_start, noise=noise, rewards=rewards)
    records = run_control(spec, task, FeatureMap.tabular(maze.n_states), runs=runs, max_episodes=episodes,
                          episode_cap=max_steps, seed=seed, stream=stream, first_run=first_run, jobs=jobs,
                          keep_state=keep_state, greedy_cap=4 * maze.n_states)
    return MazeRecords(records.steps, records.returns, records.terminated, records.greedy_steps, records.cpu_seconds,
                       records.run_index, records.state)
