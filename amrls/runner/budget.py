"""Runs measured in environment steps, and the final greedy policy on a stream of its own.

What the league needs (docs/ensemble-quality.md), in the one control loop
(:func:`amrls.runner.control.run_control` with ``budget``, and
:func:`~amrls.runner.control.run_greedy`):

* **A budget of environment steps.** A user compares learners (and searches
  over them: successive halving, :mod:`amrls.selection`) at equal environment
  steps, not at equal episodes. :func:`run_tabular` and :func:`run_control_budget`
  run episode after episode until a run has used ``budget`` steps (the
  episode that crosses the budget is finished, so a run uses at most one
  episode's steps more), and can go on from a saved state (a search advances
  each candidate a little at a time).
* **The final greedy policy.** After training, the ensemble acts with
  exploration off (ε = 0, ties at random) and without learning, on a random
  stream that is not the training stream (:func:`greedy_stream`): the
  environment's draws and the tie-breaks of the evaluation come from it, so
  evaluating changes nothing the run learned, and the same trained agent gives
  the same score. :func:`greedy_tabular` and :func:`greedy_control`.

Tabular tasks (:class:`TabularMDP`) are Gymnasium's toy-text models read from
their own transition tables (``env.unwrapped.P``: FrozenLake, Taxi,
CliffWalking) and run as tasks of the task protocol (:mod:`amrls.envs.tabular`,
the tables as parameters) in the control loop: an episode starts from a draw of
the task's ``initial_state_distrib`` and each step draws the outcome of
``P[s][a]`` — what Gymnasium's ``step`` does (``categorical_sample`` of the same
table), with amrls's random streams instead of NumPy's, so the runs agree with
Gymnasium's in distribution, not draw for draw (``tests/test_league.py`` checks
the tables and a deterministic task step for step).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from amrls.ensemble import AgentState, EnsembleSpec
from amrls.envs.protocol import Task, get_task
from amrls.features.maps import FeatureMap
from amrls.runner.control import run_control, run_greedy
from amrls.utils.rng import make_states
from amrls.weights.online import WeightSpec, memory_size

GREEDY_EVAL_STREAM = 0x6576616C  # "eval": the evaluation streams' family (greedy_stream)


def greedy_stream(seed: int, stream: int, first_run: int, runs: int) -> np.ndarray:
    """The evaluation streams of runs ``first_run ..`` of the condition ``stream``: children of
    ``SeedSequence([seed, stream ^ GREEDY_EVAL_STREAM])``, never the training streams (``[seed, stream]``)."""
    return make_states(seed, runs, first_run, stream=(stream ^ GREEDY_EVAL_STREAM) & ((1 << 64) - 1))


# --------------------------------------------------------------------------- tabular models


@dataclass(frozen=True)
class TabularMDP:
    """A finite MDP as arrays: outcome ``k`` of action ``a`` in state ``s`` has cumulative probability
    ``cum[s, a, k]``, next state ``nxt``, reward ``rew`` and ``done`` (terminated); ``n_out[s, a]`` outcomes;
    starts drawn from ``start_cum`` (cumulative); ``cap`` steps truncate an episode (Gymnasium's TimeLimit)."""

    name: str
    cum: np.ndarray
    nxt: np.ndarray
    rew: np.ndarray
    done: np.ndarray
    n_out: np.ndarray
    start_cum: np.ndarray
    cap: int

    @property
    def n_states(self) -> int:
        return int(self.cum.shape[0])

    @property
    def n_actions(self) -> int:
        return int(self.cum.shape[1])

    @classmethod
    def from_gymnasium(cls, env_id: str, cap: int | None = None, **kwargs) -> "TabularMDP":
        """The model of a Gymnasium toy-text task whose ``step`` samples ``env.unwrapped.P`` (FrozenLake, Taxi,
        CliffWalking); ``cap``: the episode limit (default the registered ``max_episode_steps``)."""
        import gymnasium as gym

        env = gym.make(env_id, **kwargs)
        inner = env.unwrapped
        if not hasattr(inner, "P") or not hasattr(inner, "initial_state_distrib"):
            raise ValueError(f"{env_id} has no transition table (env.unwrapped.P); run it on the step-at-a-time "
                             "path (amrls.training)")
        if getattr(inner, "fickle_passenger", False):
            raise ValueError(f"{env_id} with fickle_passenger changes the state outside its table P")
        n_s, n_a = int(env.observation_space.n), int(env.action_space.n)
        width = max(len(inner.P[s][a]) for s in range(n_s) for a in range(n_a))
        cum, nxt = np.ones((n_s, n_a, width)), np.zeros((n_s, n_a, width), dtype=np.int64)
        rew, done = np.zeros((n_s, n_a, width)), np.zeros((n_s, n_a, width), dtype=np.bool_)
        n_out = np.zeros((n_s, n_a), dtype=np.int64)
        for s in range(n_s):
            for a in range(n_a):
                outcomes = inner.P[s][a]
                n_out[s, a] = len(outcomes)
                cum[s, a, :len(outcomes)] = np.cumsum([p for p, *_ in outcomes])
                for k, (_, s2, r, t) in enumerate(outcomes):
                    nxt[s, a, k], rew[s, a, k], done[s, a, k] = s2, r, t
        limit = cap if cap is not None else env.spec.max_episode_steps
        if limit is None:
            raise ValueError(f"{env_id} has no time limit; give cap (the steps that truncate an episode)")
        env.close()
        return cls(env_id, cum, nxt, rew, done, n_out, np.cumsum(inner.initial_state_distrib), int(limit))

    def task(self) -> Task:
        """This model as a task of the task protocol (:mod:`amrls.envs.tabular`): its tables as parameters."""
        from amrls.envs.tabular import tabular_task

        return tabular_task(self.n_actions).make(cum=self.cum, nxt=self.nxt, rew=self.rew, done=self.done,
                                                 n_out=self.n_out, start_cum=self.start_cum)

    def features(self) -> FeatureMap:
        """The table over its states."""
        return FeatureMap.tabular(self.n_states)


# --------------------------------------------------------------------------- records and entry points


@dataclass
class BudgetRecords:
    """What R runs of a step budget produced.

    ``steps``, ``returns``, ``terminated`` are ``(runs, max_episodes)``; only the first ``episodes[r]`` entries of
    run r are real. ``greedy[r]`` is the mean return of the final greedy policy over ``greedy_episodes``
    episodes on its own stream (NaN when none were asked for); ``greedy_steps[r]`` their mean length.
    """

    task: str
    budget: int
    steps: np.ndarray
    returns: np.ndarray
    terminated: np.ndarray
    episodes: np.ndarray
    greedy: np.ndarray
    greedy_steps: np.ndarray
    cpu_seconds: np.ndarray
    run_index: np.ndarray
    state: AgentState | None = None

    @property
    def total_steps(self) -> np.ndarray:
        return self.steps.sum(axis=1)

    def episode_rows(self):
        """``(run, episode, steps, return, terminated, cpu_seconds)`` for every episode that ran (from 1)."""
        for k, run in enumerate(self.run_index):
            for e in range(int(self.episodes[k])):
                yield (int(run), e + 1, int(self.steps[k, e]), float(self.returns[k, e]),
                       bool(self.terminated[k, e]), round(float(self.cpu_seconds[k]), 6))


def _check(runs, budget, max_episodes, first_run):
    if min(runs, budget, max_episodes) < 1 or first_run < 0:
        raise ValueError(f"runs, budget and max_episodes must be ≥ 1 and first_run ≥ 0; got {runs}, {budget}, "
                         f"{max_episodes}, {first_run}")


def _eval_state(state: AgentState, seed: int, stream: int, first_run: int) -> AgentState:
    """A copy of ``state`` whose streams are the evaluation's (:func:`greedy_stream`): evaluating leaves the
    trained state as it was."""
    runs = state.W.shape[0]
    return AgentState(*(np.array(field) for field in state))._replace(
        rng=greedy_stream(seed, stream, first_run, runs))


def member_view(spec: EnsembleSpec, state: AgentState, k: int) -> tuple[EnsembleSpec, AgentState]:
    """Member ``k`` of a trained ensemble as a one-learner agent: its spec and a copy of its slice of ``state``.

    The slice is learner k's part of every per-learner field (``W``, ``rho``, the traces and ``pos``), as the
    only learner; its weight is 1 under fixed weights (weight method "fixed", memory fresh), so the member acts
    on its own values whatever weight the ensemble gave it: greedy, it takes the action of highest Q(s, ·),
    ties at random as the ensemble's rule (kept, so a one-member ensemble's member is that ensemble, draw for
    draw) breaks them with one learner. With
    :func:`greedy_tabular` / :func:`greedy_control` this scores the policy a member learned from the actions the
    ensemble chose (§3.2.2 step (4): every learner updates from the executed transition), beside the same
    member trained alone. ``rng`` is copied; the greedy evaluations replace it with their own stream.
    """
    if not 0 <= k < spec.m:
        raise ValueError(f"member {k} is not one of the ensemble's {spec.m} learners (0 .. {spec.m - 1})")
    one = EnsembleSpec((spec.learners[k],), rule=spec.rule, weights=WeightSpec("fixed"),
                       exploration=spec.exploration)
    compiled = one.compile()
    runs = state.W.shape[0]
    per_learner = {name: np.ascontiguousarray(getattr(state, name)[:, k:k + 1])
                   for name in ("W", "rho", "trace_slot", "trace_value", "trace_count", "pos")}
    return one, AgentState(**per_learner, weights=np.tile(compiled.initial_weights, (runs, 1)),
                           weight_memory=np.zeros((runs, memory_size(1))),
                           rng=np.array(state.rng))


def greedy_tabular(spec: EnsembleSpec, mdp: TabularMDP, state: AgentState, *, episodes: int, seed: int,
                   stream: int, first_run: int = 0, jobs: int | None = None) -> np.ndarray:
    """Each run's mean return of ``episodes`` exploration-free episodes of the trained ``state`` (module docstring):
    :func:`greedy_control` on the model's task (:meth:`TabularMDP.task`)."""
    return greedy_control(spec, mdp.task(), mdp.features(), state, episodes=episodes, episode_cap=mdp.cap, seed=seed,
                          stream=stream, first_run=first_run, jobs=jobs)[0]


def run_tabular(spec: EnsembleSpec, mdp: TabularMDP, *, runs: int, budget: int, max_episodes: int,
                greedy_episodes: int = 0, seed: int = 0, stream: int | None = None, first_run: int = 0,
                jobs: int | None = None, state: AgentState | None = None, first_episode: int = 0,
                keep_state: bool = False) -> BudgetRecords:
    """Train ``runs`` copies of ``spec`` on ``mdp`` for ``budget`` steps each (at most ``max_episodes``
    episodes), then score the greedy policy over ``greedy_episodes`` episodes (:func:`greedy_tabular`).

    ``state`` (of ``runs`` runs) goes on learning in place, its episodes numbered from ``first_episode``.
    The model's task (:meth:`TabularMDP.task`) runs in the control loop (:func:`run_control_budget`), episodes cut
    at the model's ``cap``; ``greedy_steps`` stays NaN, as the league's tabular tables have it.
    """
    records = run_control_budget(spec, mdp.task(), mdp.features(), runs=runs, budget=budget,
                                 max_episodes=max_episodes, episode_cap=mdp.cap, greedy_episodes=greedy_episodes,
                                 seed=seed, stream=stream, first_run=first_run, jobs=jobs, state=state,
                                 first_episode=first_episode, keep_state=keep_state)
    return replace(records, task=mdp.name, greedy_steps=np.full(runs, np.nan))


def greedy_control(spec: EnsembleSpec, task: str | Task, feature_maps, state: AgentState, *, episodes: int,
                   episode_cap: int, seed: int, stream: int, first_run: int = 0,
                   jobs: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Each run's (mean return, mean steps) of ``episodes`` exploration-free episodes of the trained ``state``
    on ``task`` (module docstring; :func:`amrls.runner.control.run_greedy` on the evaluation's streams);
    ``feature_maps`` as in :func:`~amrls.runner.control.run_control`."""
    return run_greedy(spec, task, feature_maps, _eval_state(state, seed, stream, first_run), episodes=episodes,
                      episode_cap=episode_cap, jobs=jobs)


def run_control_budget(spec: EnsembleSpec, task: str | Task, feature_maps, *, runs: int, budget: int,
                       max_episodes: int, episode_cap: int, greedy_episodes: int = 0, seed: int = 0,
                       stream: int | None = None, first_run: int = 0, jobs: int | None = None,
                       state: AgentState | None = None, first_episode: int = 0,
                       keep_state: bool = False) -> BudgetRecords:
    """:func:`run_tabular` for a control task of the task protocol (cart-pole, mountain car, a user's own) with
    one feature map per learner (or one for all): :func:`~amrls.runner.control.run_control` with a ``budget``."""
    _check(runs, budget, max_episodes, first_run)
    task = task if isinstance(task, Task) else get_task(task).make()
    records = run_control(spec, task, feature_maps, runs=runs, max_episodes=max_episodes, episode_cap=episode_cap,
                          budget=budget, seed=seed, stream=stream, first_run=first_run, jobs=jobs, state=state,
                          first_episode=first_episode, keep_state=True)
    state = records.state
    greedy, greedy_steps = np.full(runs, np.nan), np.full(runs, np.nan)
    if greedy_episodes:
        greedy, greedy_steps = greedy_control(spec, task, feature_maps, state, episodes=greedy_episodes,
                                              episode_cap=episode_cap, seed=seed, stream=stream or 0,
                                              first_run=first_run, jobs=jobs)
    return BudgetRecords(records.task, budget, records.steps, records.returns, records.terminated, records.episodes,
                         greedy, greedy_steps, records.cpu_seconds, records.run_index, state if keep_state else None)
