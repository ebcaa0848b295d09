"""The compiled pursuit loop: R runs × E episodes, every predator driven by its own AMRLS ensemble (§5.2).

Each predator is an AMRLS agent (§3.2.2) with the same :class:`EnsembleSpec`
(``m`` learners). Per step: every predator observes its state(s) and picks
its action (:func:`~amrls.ensemble.ensemble_select`), the environment moves
all predators and then the prey (:func:`~amrls.envs.pursuit.pursuit_step`),
every predator's weights learn from its own reward, every predator picks its
next action, then the learners update from each predator's transition in
predator order (:func:`~amrls.ensemble.ensemble_learn`). All predators decide
on the same knowledge; the updates of a step follow the decisions.

Cooperation (§5.2.2, §3.4.6, after Tan 1993), given per learner
-------------------------------------------------------------------
``"independent"``
    the learner codes what its predator sees itself (Eq. 5.1, visual depth
    ``d``) and has a value function of its own;
``"sensation"`` (sharing sensation)
    the learner codes the prey's position located from both predators'
    sensations and relative positions (:func:`~amrls.envs.pursuit.observe`
    with ``SENSATION``: ``(2 max(W, H) - 1)^2 + 1`` states); own value function;
``"policy"`` (sharing policies)
    the learner codes the independent state, and ONE value function serves
    every predator: each predator decides with it and each predator's
    transition updates it, so it is updated ``n_predators`` times per step.

``cooperation`` is one name for every learner, or a sequence of ``m`` names,
one per learner: Table 5.6's "aggregation of different cooperation
strategies" is an ensemble of three learners, one independent, one sharing
policies and one sharing sensation, whose decisions each predator aggregates.

State layout (the design)
-------------------------
The learners are linear over sparse binary features (tabular = one active
feature). A value function is a block of ``K`` features, ``K`` the largest
number of states any learner observes. Run ``r`` has ONE weight array
``W[r]`` of shape ``(m, n_actions + 1, B * K)``: ``B = n_predators`` blocks if
some learner is private (independent or sensation), else ``B = 1``. Learner
``i`` of predator ``p`` uses block ``0`` if it shares policies, else block
``p``: predator ``p``'s feature is ``block * K + state``. So sharing a policy
is literally dropping the predator index from the feature, and predator
``p``'s whole ensemble is the plain ``W[r]`` with its own feature vector —
the very :func:`~amrls.ensemble.ensemble_select` and
:func:`~amrls.ensemble.ensemble_learn` of the maze loop run unchanged.

Everything else in the :class:`~amrls.ensemble.AgentState` belongs to a
predator and has a leading *slot* axis of ``R × n_predators`` (slot
``r * n_predators + p``): eligibility traces and their position maps (a
shared value function is updated along each predator's own trajectory, so
each predator keeps its own traces — with one trace list the TD error of one
predator would be credited to the other's past state-actions), R-learning's
ρ, the on-line learner weights (each predator aggregates by its own record of
agreement), and the predator's random stream. So ``state.W`` is
``(R, m, n_actions + 1, B * K)`` while ``state.weights`` is ``(R * P, m)``.
Sharing policies thus needs no ``R × 1`` special case: its ``W`` has one
block, and its predators still have a slot each for their own traces.

Random streams
--------------
Run ``r`` owns ``P + 1`` streams, children ``(first_run + r) * (P + 1) + j``
of ``SeedSequence(seed)`` (or of ``[seed, stream]``,
:func:`amrls.utils.rng.make_states`): ``j = 0`` is the environment's (start
cells, prey moves), ``j = 1 + p`` predator ``p``'s (ties, exploration). The
records of a run therefore do not depend on ``jobs``, nor on how runs are
batched. With ``stream=None``, run 0's environment stream is the stream of
:func:`amrls.envs.pursuit.random_baseline`, and :func:`run_random_pursuit`
reproduces that function draw for draw.

A predator that does not locate the prey moves randomly
-------------------------------------------------------
§5.2.2: "If a prey is outside a predator's visual field, the predator will
move randomly." With ``random_when_unseen`` (default) a predator none of
whose learners locates the prey (every learner's state says "not seen"; a
sensation-sharing learner locates it when any predator sees it) moves
uniformly at random; its learners still compute their outputs (they are the
bootstrap of the previous update) and still learn from the executed move.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from numba import njit, prange

from amrls.ensemble import (
    AgentState,
    CompiledEnsemble,
    EnsembleSpec,
    StepBuffers,
    allocate_state,
    begin_episode,
    end_episode,
    ensemble_learn,
    ensemble_reward,
    ensemble_select,
    select_action,
)
from amrls.envs.pursuit import (
    ABSOLUTE,
    CAPTURE_REWARD,
    INDEPENDENT,
    MOVE_REWARD,
    NO_CAPTURE,
    NOT_SEEN,
    RELATIVE_JOINT,
    SENSATION,
    PursuitConfig,
    n_observations,
    n_relative_states,
    observe,
    pursuit_reset,
    pursuit_step,
    sensation_depth,
)
from amrls.learners import LearnerSpec
from amrls.exploration.rules import exploration_parameter
from amrls.runner.threads import numba_threads
from amrls.utils.clock import Rates, measure_rates, thread_cpu_time
from amrls.utils.jit import kernel
from amrls.utils.rng import make_states, randint

__all__ = [
    "COOPERATIONS",
    "N_ACTIONS",
    "PursuitLayout",
    "PursuitRecords",
    "allocate_pursuit_state",
    "bench_pursuit",
    "pursuit_layout",
    "run_pursuit",
    "run_random_pursuit",
]

COOPERATIONS = ("independent", "sensation", "policy")
"""Per-learner cooperation modes (module docstring)."""

N_ACTIONS = 4


# --------------------------------------------------------------------------
# Compiled loop
# --------------------------------------------------------------------------


@kernel
def _prey_located(s, coding, view, width, height, depth):
    """Whether observed state ``s`` (coding ``coding``, view ``view``) locates the prey."""
    if coding == ABSOLUTE:
        return True
    if coding == RELATIVE_JOINT:
        window = sensation_depth(width, height) if view == SENSATION else depth
        return s // n_relative_states(window) != NOT_SEEN
    return s != NOT_SEEN


@kernel(inline='always')
def _predator(state, buffers, p):
    """Predator ``p``'s :class:`~amrls.ensemble.AgentState` and :class:`~amrls.ensemble.StepBuffers`.

    ``state`` is one run's, with a predator axis on everything but the shared
    ``W`` (module docstring, "State layout"); ``buffers`` has a predator axis
    on the per-predator fields and shares the aggregation's scratch.
    """
    return (AgentState(state.W, state.rho[p], state.trace_slot[p], state.trace_value[p], state.trace_count[p],
                       state.pos[p], state.weights[p], state.weight_memory[p], state.rng[p]),
            StepBuffers(buffers.values[p], buffers.features[p], buffers.counts[p], buffers.votes[p], buffers.probs,
                        buffers.scores, buffers.ones, buffers.work))


@kernel(inline='always')
def _observe(p, now, pred_x, pred_y, prey_x, prey_y, width, height, depth, coding, views, offsets, buffers):
    """Predator ``p``'s feature for every learner into slice ``now``; whether one of them locates the prey."""
    located = False
    for i in range(views.shape[0]):
        s = observe(pred_x, pred_y, prey_x, prey_y, p, width, height, depth, views[i], coding)
        buffers.features[now, i, 0] = offsets[i] + s
        if _prey_located(s, coding, views[i], width, height, depth):
            located = True
    return located


@kernel
def _run_one(width, height, depth, coding, walk_in_capture, move_reward, capture_reward, max_steps, random_policy,  # noqa: C901  (one compiled run: the step loop stays in registers)
             random_when_unseen, views, offsets, ensemble, state, buffers, env_rng, pred_x, pred_y, prey_x, prey_y,
             actions, next_actions, rewards, totals, out_steps, out_return, out_captured):
    """One run: every episode of the pursuit domain; all buffers belong to this run alone.

    ``state`` is the run's (``W`` its ``(m, n_actions + 1, B * K)`` weights,
    the rest with a leading predator axis); ``offsets[p, i]`` is the first
    feature of learner ``i``'s block for predator ``p``. The predators act on
    §3.2.2 together: all decide on the same knowledge, the environment moves,
    every predator's weights learn from its reward, all decide their next
    action, then the learners update from each predator's transition in
    predator order. ``random_policy``: predators move uniformly at random (one
    draw each from the environment stream, before the prey's) and nothing learns.
    A predator none of whose learners locates the prey moves at random
    (module docstring); its learners still learn from the executed move.
    """
    n_pred = pred_x.shape[0]
    explore_kind = int(ensemble.explore[0])
    for episode in range(out_steps.shape[0]):
        pursuit_reset(pred_x, pred_y, prey_x, prey_y, width, height, env_rng)
        for p in range(n_pred):
            totals[p] = 0.0
        steps = 0
        captured = False
        if random_policy:
            while not captured and steps < max_steps:
                for p in range(n_pred):
                    actions[p] = randint(env_rng, N_ACTIONS)
                captured = pursuit_step(pred_x, pred_y, prey_x, prey_y, actions, rewards, width, height, move_reward,
                                        capture_reward, walk_in_capture, env_rng) != NO_CAPTURE
                steps += 1
                for p in range(n_pred):
                    totals[p] += rewards[p]
        else:
            explore_param = exploration_parameter(ensemble.explore, episode)
            now = 0
            for p in range(n_pred):
                pstate, pbuffers = _predator(state, buffers, p)
                begin_episode(ensemble, pstate, episode)
                located = _observe(p, now, pred_x, pred_y, prey_x, prey_y, width, height, depth, coding, views,
                                   offsets[p], pbuffers)
                actions[p] = select_action(ensemble, pstate, pbuffers, now, explore_kind, explore_param, N_ACTIONS)
                if random_when_unseen and not located:
                    actions[p] = randint(pstate.rng, N_ACTIONS)
            while True:
                captured = pursuit_step(pred_x, pred_y, prey_x, prey_y, actions, rewards, width, height, move_reward,
                                        capture_reward, walk_in_capture, env_rng) != NO_CAPTURE
                steps += 1
                for p in range(n_pred):
                    totals[p] += rewards[p]
                    pstate, pbuffers = _predator(state, buffers, p)
                    ensemble_reward(ensemble, pstate, pbuffers, actions[p], rewards[p])
                after = 1 - now
                for p in range(n_pred):
                    next_actions[p] = 0
                    if not captured:
                        pstate, pbuffers = _predator(state, buffers, p)
                        located = _observe(p, after, pred_x, pred_y, prey_x, prey_y, width, height, depth, coding,
                                           views, offsets[p], pbuffers)
                        next_actions[p] = ensemble_select(ensemble, pstate, pbuffers, after, explore_kind,
                                                          explore_param, N_ACTIONS)
                        if random_when_unseen and not located:
                            next_actions[p] = randint(pstate.rng, N_ACTIONS)
                # One update per predator's transition; a shared value function thus learns n_pred times a step.
                for p in range(n_pred):
                    pstate, pbuffers = _predator(state, buffers, p)
                    ensemble_learn(ensemble, pstate, pbuffers, now, actions[p], rewards[p], next_actions[p], captured,
                                   N_ACTIONS)
                if captured or steps >= max_steps:
                    break
                for p in range(n_pred):
                    actions[p] = next_actions[p]
                now = after
            for p in range(n_pred):
                pstate, pbuffers = _predator(state, buffers, p)
                end_episode(ensemble, pstate, totals[p])
        out_steps[episode] = steps
        out_captured[episode] = captured
        for p in range(n_pred):
            out_return[episode, p] = totals[p]


@njit(cache=True, parallel=True)
def _run_batch(width, height, depth, coding, walk_in_capture, move_reward, capture_reward, max_steps, random_policy,
               random_when_unseen, views, offsets, n_pred, ensemble, state, env_rng, out_steps, out_return,
               out_captured, out_cpu):
    m = ensemble.int_params.shape[0]
    for r in prange(state.W.shape[0]):
        t0 = thread_cpu_time()
        lo, hi = r * n_pred, (r + 1) * n_pred
        run = AgentState(state.W[r], state.rho[lo:hi], state.trace_slot[lo:hi], state.trace_value[lo:hi],
                         state.trace_count[lo:hi], state.pos[lo:hi], state.weights[lo:hi],
                         state.weight_memory[lo:hi], state.rng[lo:hi])
        buffers = StepBuffers(np.zeros((n_pred, 2, m, N_ACTIONS + 1)), np.zeros((n_pred, 2, m, 1), dtype=np.int64),
                              np.ones((n_pred, 2, m), dtype=np.int64), np.zeros((n_pred, m), dtype=np.int64),
                              np.zeros((m, N_ACTIONS)), np.zeros(N_ACTIONS), np.ones(m), np.zeros((3, N_ACTIONS)))
        _run_one(width, height, depth, coding, walk_in_capture, move_reward, capture_reward, max_steps, random_policy,
                 random_when_unseen, views, offsets, ensemble, run, buffers, env_rng[r],
                 np.zeros(n_pred, dtype=np.int64), np.zeros(n_pred, dtype=np.int64), np.zeros(1, dtype=np.int64),
                 np.zeros(1, dtype=np.int64), np.zeros(n_pred, dtype=np.int64), np.zeros(n_pred, dtype=np.int64),
                 np.zeros(n_pred), np.zeros(n_pred), out_steps[r], out_return[r], out_captured[r])
        out_cpu[r] = thread_cpu_time() - t0


# --------------------------------------------------------------------------
# Layout and state
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class PursuitLayout:
    """Where each learner's features live (module docstring, "State layout").

    ``views[i]`` is learner ``i``'s observation mode (``INDEPENDENT`` or
    ``SENSATION``), ``shared[i]`` whether it shares policies, ``n_states[i]``
    how many states it observes; ``block_size`` (``K``) is their maximum and
    ``n_blocks`` (``B``) is ``n_predators`` if some learner is private, else 1;
    ``offsets[p, i]`` is the first feature of learner ``i``'s block for
    predator ``p``.
    """

    cooperation: tuple[str, ...]
    views: np.ndarray
    shared: np.ndarray
    n_states: tuple[int, ...]
    block_size: int
    n_blocks: int
    offsets: np.ndarray

    @property
    def n_features(self) -> int:
        return self.n_blocks * self.block_size


def pursuit_layout(cooperation: str | Sequence[str], m: int, config: PursuitConfig) -> PursuitLayout:
    """Check ``cooperation`` (one name, or one per learner) and lay out the ``m`` learners' features."""
    names = (cooperation,) * m if isinstance(cooperation, str) else tuple(cooperation)
    if len(names) != m:
        raise ValueError(f"give one cooperation mode, or one per learner ({m}); got {len(names)}: {names!r}")
    for name in names:
        if name not in COOPERATIONS:
            raise ValueError(f"unknown cooperation {name!r}; choose one of {', '.join(map(repr, COOPERATIONS))}")
    views = np.array([SENSATION if n == "sensation" else INDEPENDENT for n in names], dtype=np.int64)
    shared = np.array([n == "policy" for n in names], dtype=np.bool_)
    n_states = tuple(int(n_observations(config.width, config.height, config.visual_depth, int(v), config.coding_code))
                     for v in views)
    block_size = max(n_states)
    n_pred = config.n_predators
    n_blocks = 1 if shared.all() else n_pred
    offsets = np.array([[0 if shared[i] else p * block_size for i in range(m)] for p in range(n_pred)], dtype=np.int64)
    return PursuitLayout(names, views, shared, n_states, block_size, n_blocks, offsets)


def allocate_pursuit_state(compiled: CompiledEnsemble, layout: PursuitLayout, n_predators: int, runs: int, seed: int,
                           first_run: int = 0, stream: int | None = None) -> tuple[AgentState, np.ndarray]:
    """Fresh learners for runs ``first_run ..``: ``(AgentState, env_rng)``.

    The :class:`AgentState` comes from :func:`~amrls.ensemble.allocate_state`
    with ``R × n_predators`` slots (slot ``r * n_predators + p``), except its
    ``W``, which is one ``(m, n_actions + 1, B * K)`` array per run (module
    docstring). ``env_rng`` is ``(R, 4)``: each run's environment stream;
    ``state.rng`` holds the predators' streams.
    """
    n_slots = runs * n_predators
    state = allocate_state(compiled, n_slots, layout.n_features, N_ACTIONS, seed, first_run * n_predators,
                           stream=stream)
    streams = make_states(seed, runs * (n_predators + 1), first_run * (n_predators + 1), stream)
    streams = streams.reshape(runs, n_predators + 1, 4)
    m = compiled.int_params.shape[0]
    state = state._replace(W=np.zeros((runs, m, N_ACTIONS + 1, layout.n_features)),
                           rng=np.ascontiguousarray(streams[:, 1:].reshape(n_slots, 4)))
    return state, np.ascontiguousarray(streams[:, 0])


# --------------------------------------------------------------------------
# Records and entry points
# --------------------------------------------------------------------------


@dataclass
class PursuitRecords:
    """What R runs of the pursuit domain produced.

    ``steps`` ``(runs, episodes)``: steps of each episode, the capturing one
    included (``max_steps`` if the episode was cut); ``captured`` whether the
    prey was caught; ``returns`` ``(runs, episodes, n_predators)`` each
    predator's return; ``cpu_seconds`` the CPU time of each run's thread;
    ``run_index`` the runs' indices under the seed; ``cooperation`` the
    learners' modes (``("random",)`` for random predators).
    """

    steps: np.ndarray
    returns: np.ndarray
    captured: np.ndarray
    cpu_seconds: np.ndarray
    run_index: np.ndarray
    cooperation: tuple[str, ...] = ()
    state: AgentState | None = field(default=None, repr=False)
    layout: PursuitLayout | None = field(default=None, repr=False)

    @property
    def team_returns(self) -> np.ndarray:
        """``(runs, episodes)``: the predators' returns summed."""
        return self.returns.sum(axis=2)

    def steps_after_convergence(self, last: int) -> np.ndarray:
        """Each run's mean steps per capture over its last ``last`` episodes, shape ``(runs,)``."""
        if not 1 <= last <= self.steps.shape[1]:
            raise ValueError(f"last must lie in 1..{self.steps.shape[1]}, got {last}")
        return self.steps[:, -last:].mean(axis=1)

    def episode_rows(self):
        """``(run, episode, steps, team return, captured, cpu_seconds)`` for every run and episode (episodes from 1)."""
        team = self.team_returns
        for k, run in enumerate(self.run_index):
            for e in range(self.steps.shape[1]):
                yield (int(run), e + 1, int(self.steps[k, e]), round(float(team[k, e]), 10), bool(self.captured[k, e]),
                       round(float(self.cpu_seconds[k]), 6))



def _check_sizes(runs, episodes, max_steps, first_run, jobs):
    for name, value, low in (("runs", runs, 1), ("episodes", episodes, 1), ("max_steps", max_steps, 1),
                             ("first_run", first_run, 0)):
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < low:
            raise ValueError(f"{name} must be an integer ≥ {low}, got {value!r}")
    if jobs is not None and (not isinstance(jobs, (int, np.integer)) or jobs < 1):
        raise ValueError(f"jobs must be an integer ≥ 1, got {jobs!r}")


def _resolve_config(config: PursuitConfig | None, cooperation) -> PursuitConfig:
    config = PursuitConfig() if config is None else config
    if not isinstance(config, PursuitConfig):
        raise ValueError(f"config must be a PursuitConfig, got {config!r}")
    if config.cooperation != "independent":
        # The runner decides each learner's view; a config that says otherwise would be silently ignored.
        raise ValueError("give the cooperation to run_pursuit (per learner), not in PursuitConfig "
                         f"(got config.cooperation={config.cooperation!r})")
    return config


def _execute(compiled, layout, config, state, env_rng, runs, episodes, max_steps, random_policy, random_when_unseen,
             jobs):
    n_pred = config.n_predators
    out_steps = np.zeros((runs, episodes), dtype=np.int64)
    out_return = np.zeros((runs, episodes, n_pred))
    out_captured = np.zeros((runs, episodes), dtype=np.bool_)
    out_cpu = np.zeros(runs)
    with numba_threads(jobs):
        _run_batch(config.width, config.height, config.visual_depth, config.coding_code, config.walk_in_capture,
                   MOVE_REWARD, CAPTURE_REWARD, max_steps, random_policy, random_when_unseen, layout.views,
                   layout.offsets, n_pred, compiled, state, env_rng, out_steps, out_return, out_captured, out_cpu)
    return out_steps, out_return, out_captured, out_cpu


def run_pursuit(spec: EnsembleSpec, *, cooperation: str | Sequence[str] = "independent",
                config: PursuitConfig | None = None, runs: int, episodes: int, seed: int = 0,
                stream: int | None = None, first_run: int = 0, max_steps: int = 10_000,
                random_when_unseen: bool = True, jobs: int | None = None, keep_state: bool = False) -> PursuitRecords:
    """Train ``runs`` independent teams of predators, each predator an AMRLS ensemble ``spec``, for ``episodes`` each.

    Parameters
    ----------
    spec
        Every predator's ensemble (same learners, rule, weights, exploration).
    cooperation
        ``"independent"``, ``"sensation"`` or ``"policy"`` for every learner,
        or one of them per learner (module docstring).
    config
        Grid, number of predators, visual depth, coding, capture rule
        (:class:`~amrls.envs.pursuit.PursuitConfig`; its ``cooperation``
        must stay ``"independent"``, the runner's ``cooperation`` decides).
    runs, episodes, seed, stream, first_run
        Run ``first_run + k`` of ``(seed, stream)`` is the same run whatever
        ``runs`` and ``jobs`` (module docstring, "Random streams").
    max_steps
        An episode without a capture is cut here (truncated: the learners
        still bootstrap).
    random_when_unseen
        A predator none of whose learners locates the prey moves at random
        (§5.2.2; module docstring).
    jobs
        Threads that share the runs (default: all cores); records do not
        depend on it.
    keep_state
        Return the learned :class:`AgentState` (layout in the module docstring).
    """
    _check_sizes(runs, episodes, max_steps, first_run, jobs)
    config = _resolve_config(config, cooperation)
    if not isinstance(spec, EnsembleSpec):
        raise ValueError(f"spec must be an EnsembleSpec, got {spec!r}")
    layout = pursuit_layout(cooperation, spec.m, config)
    compiled = spec.compile()
    state, env_rng = allocate_pursuit_state(compiled, layout, config.n_predators, runs, seed, first_run, stream)
    steps, returns, captured, cpu = _execute(compiled, layout, config, state, env_rng, runs, episodes, max_steps,
                                             False, bool(random_when_unseen), jobs)
    return PursuitRecords(steps, returns, captured, cpu, np.arange(first_run, first_run + runs), layout.cooperation,
                          state if keep_state else None, layout if keep_state else None)


_RANDOM_SPEC = EnsembleSpec((LearnerSpec("q"),), rule="mv")


def run_random_pursuit(*, config: PursuitConfig | None = None, runs: int, episodes: int, seed: int = 0,
                       stream: int | None = None, first_run: int = 0, max_steps: int = 10_000,
                       jobs: int | None = None) -> PursuitRecords:
    """The §5.2.2 baseline: predators and prey all move at random; nothing learns.

    Each step draws every predator's move, then the prey's, from the run's
    environment stream: run 0 with ``stream=None`` is
    :func:`amrls.envs.pursuit.random_baseline` draw for draw.
    """
    _check_sizes(runs, episodes, max_steps, first_run, jobs)
    config = _resolve_config(config, "independent")
    layout = pursuit_layout("independent", 1, config)
    compiled = _RANDOM_SPEC.compile()
    state, env_rng = allocate_pursuit_state(compiled, layout, config.n_predators, runs, seed, first_run, stream)
    steps, returns, captured, cpu = _execute(compiled, layout, config, state, env_rng, runs, episodes, max_steps,
                                             True, False, jobs)
    return PursuitRecords(steps, returns, captured, cpu, np.arange(first_run, first_run + runs), ("random",))


def bench_pursuit(spec: EnsembleSpec | None = None, *, cooperation: str | Sequence[str] = "independent",
                  runs: int = 1, episodes: int = 300, jobs: int | None = 1, seed: int = 1, repeats: int = 3) -> Rates:
    """Env-steps per second of :func:`run_pursuit` (one env step moves every predator and the prey) over ``repeats``.

    Default: one run, one core, of two predators each driven by AMRLS of three
    Watkins Q(λ) learners (λ = 0.1, 0.5, 0.8) with majority voting. A short
    warm-up call first loads (or compiles) the kernels, so only the loop is timed.
    """
    if spec is None:
        spec = EnsembleSpec(tuple(LearnerSpec("q_lambda", alpha=0.1, gamma=0.95, lam=lam) for lam in (0.1, 0.5, 0.8)),
                            rule="mv")
    run_pursuit(spec, cooperation=cooperation, runs=1, episodes=2, jobs=1)

    def measured_steps():
        return float(run_pursuit(spec, cooperation=cooperation, runs=runs, episodes=episodes, seed=seed,
                                 jobs=jobs).steps.sum())

    return measure_rates(measured_steps, repeats)
