"""The compiled core of the AMRLS agent of §3.2.2: its arrays and the one step every loop runs.

The "Learning Procedure of AMRLS" (§3.2.2), one step:

1. every learner gives its outputs for s_t (values, decision, ranks and
   probabilities, §3.4.1); the aggregation rule turns them into scores; the
   exploration rule picks a_t from the scores;
2. the environment returns r_{t+1} and s_{t+1};
3. the weights learn from who agreed with a_t (§3.4.2);
4. every learner updates from the *executed* transition (s_t, a_t, r_{t+1},
   s_{t+1}, a_{t+1}), where a_{t+1} is the ensemble's next action.

Steps 3, 1 (for s_{t+1}) and 4 are one kernel, :func:`ensemble_step`, built from
:func:`ensemble_reward`, :func:`ensemble_select` and :func:`ensemble_learn`; every
compiled loop (``amrls.runner``) and the step-at-a-time
:class:`~amrls.ensemble.AMRLSAgent` that drives any Gymnasium environment call
it, so the sequence is written once. (The pursuit loop calls the three phases
itself, each for every predator in turn: its predators decide together on the
same knowledge.) Kernels take the ensemble (:class:`CompiledEnsemble`), one
run's learners (:class:`AgentState`) and the step's scratch
(:class:`StepBuffers`) as NamedTuples. A single learner is the case m = 1.

The agent's own compiled entry points (``_agent_*``) live here too, beside the
kernels they inline: numba's cache checks a kernel against its own file only,
so the agent's Python code (``amrls.ensemble.agent``) can change without a
recompile.
"""

from __future__ import annotations

import functools
import hashlib
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numba import njit

from amrls.aggregation import registry as rule_registry
from amrls.aggregation.registry import lone_vote_decides_in, needs_probabilities_in
from amrls.aggregation.rules import RULE_KERNELS, aggregate_in
from amrls.exploration import rules as exploration_rules
from amrls.exploration.rules import EPSILON_GREEDY, action_probabilities, argmax_random, sample_action
from amrls.features.encoders import encode_learners
from amrls.learners import kernels as lk
from amrls.learners import spec as learner_registry
from amrls.utils.jit import KernelSet, kernel
from amrls.utils.memory import require_memory
from amrls.utils.rng import make_states, randint, uniform
from amrls.weights import online as weight_registry
from amrls.weights.online import (
    STAGED,
    WEIGHT_KERNELS,
    begin_weights_in,
    end_weights_in,
    learn_weights_in,
    memory_size,
    record_td_error_in,
    staged_weights,
    update_weights_in,
)


class CompiledEnsemble(NamedTuple):
    """An :class:`EnsembleSpec` as the arrays and codes the kernels read (passed to them whole).

    ``int_params (m, N_INT_PARAMS)`` and ``float_params (m, N_FLOAT_PARAMS)``: one
    row per learner (:mod:`amrls.learners.kernels` names the columns); ``rule``:
    the aggregation rule's code, ``weighted``: whether it reads the weights;
    ``explore``: the exploration rule and its schedule
    (:meth:`~amrls.exploration.ExplorationSpec.as_array`); ``weight_method``,
    ``weight_params``, ``initial_weights``, ``stage_starts``, ``stage_weights``:
    the on-line weights of §3.4.2 (:mod:`amrls.weights.online`); ``kernels``: which
    rule, learner and weight-method codes the kernels compile (:func:`kernel_set`),
    carried by its numba type, with a fingerprint of what the codes mean.
    """

    int_params: np.ndarray
    float_params: np.ndarray
    rule: int
    weighted: bool
    explore: np.ndarray
    weight_method: int
    weight_params: np.ndarray
    initial_weights: np.ndarray
    stage_starts: np.ndarray
    stage_weights: np.ndarray
    kernels: KernelSet


#: The modules whose source decides what the ensemble's compiled code does: the families' tables and
#: kernels, and the kernels the step inlines. Their text is part of :func:`kernel_fingerprint`.
_FINGERPRINTED = ("amrls.aggregation.rules", "amrls.aggregation.registry", "amrls.learners.kernels",
                  "amrls.learners.spec", "amrls.weights.online", "amrls.exploration.rules", "amrls.ensemble.core",
                  "amrls.features.encoders", "amrls.utils.rng", "amrls.utils.jit")


@functools.cache
def kernel_fingerprint() -> str:
    """A hash of the tables that map codes to kernels and properties, and of the kernel modules' sources.

    It is part of every :class:`CompiledEnsemble`'s numba type (:class:`~amrls.utils.jit.KernelSet`),
    hence of the signature of every compiled loop that takes one: numba's on-disk cache checks a cached
    function only against its own file, so without it a loop would keep the machine code of a rule
    table or a kernel that has since changed; with it, the changed fingerprint finds no cache entry and
    the loop compiles afresh.
    """
    digest = hashlib.sha256()
    tables = (
        RULE_KERNELS.describe(), lk.LEARNER_KERNELS.describe(), WEIGHT_KERNELS.describe(),
        repr(sorted(rule_registry.RULES.items())), repr(sorted(rule_registry.ALIASES.items())),
        repr(sorted(rule_registry.BASE_RULE_CODES)), repr(sorted(learner_registry.ALGORITHMS.items())),
        repr(sorted(learner_registry.BASE_LEARNER_CODES)), repr(sorted(weight_registry.WEIGHT_METHODS.items())),
        repr(sorted(weight_registry.BASE_WEIGHT_CODES)), repr(sorted(exploration_rules.EXPLORATION_RULES.items())),
        repr(sorted(exploration_rules.SCHEDULES.items())),
    )
    for text in tables:
        digest.update(text.encode())
    for name in _FINGERPRINTED:
        try:
            digest.update(Path(sys.modules[name].__file__).read_bytes())
        except (KeyError, OSError, TypeError):  # no source file: the tables alone
            digest.update(name.encode())
    return digest.hexdigest()[:16]


def kernel_set(rule: int, algorithms, weight_method: int) -> KernelSet:
    """The codes an ensemble's kernels compile: the base codes of every family, or every code of all of them.

    Base (the registries' ``base`` flags): the rules AP, MP, MV, PV, BC, QV with their weighted forms,
    the SARSA, Q, AC and Barto-AC learners (one-step and λ), and the fixed, accumulative, hill-climber
    and staged weights — the dissertation's maze (the README's first command) and the README's other
    examples. An ensemble that uses anything else compiles every code. Two variants at most, so that a
    process running many specs compiles each loop at most twice (one kernel per spec would compile the
    maze loop five times for Tables 5.1–5.3), while the common loop leaves out the heaviest kernels
    (instant runoff, the bandit weight methods) that it never runs.
    """
    base = {"rule": rule_registry.BASE_RULE_CODES, "learner": learner_registry.BASE_LEARNER_CODES,
            "weights": weight_registry.BASE_WEIGHT_CODES}
    used = {"rule": {rule}, "learner": set(algorithms), "weights": {weight_method}}
    tables = {"rule": RULE_KERNELS, "learner": lk.LEARNER_KERNELS, "weights": WEIGHT_KERNELS}
    if all(used[family] <= base[family] for family in base):
        return KernelSet({family: tuple(codes) for family, codes in base.items()}, kernel_fingerprint())
    return KernelSet({family: table.codes() for family, table in tables.items()}, kernel_fingerprint())


class AgentState(NamedTuple):
    """Everything that learns, for ``R`` independent runs of an ensemble of ``m`` learners.

    Shapes: ``W (R, m, n_actions + 1, n_columns)`` (each learner's weights, the
    last row its critic), ``rho (R, m)`` (R-learning's average reward), traces
    ``trace_slot``/``trace_value (R, m, capacity)`` with ``trace_count (R, m)``
    live entries and the position map ``pos (R, m, n_actions + 1, n_columns)``
    (:mod:`amrls.learners.kernels`), ``weights (R, m)``, ``weight_memory (R, 4m + 8)``
    (the weight methods' statistics, :func:`~amrls.weights.online.memory_size`) and ``rng (R, 4)`` (each
    run's xoshiro256** stream). The kernels take one run's slice,
    :func:`run_state` ``(state, r)``: the same fields without the run axis.
    """

    W: np.ndarray
    rho: np.ndarray
    trace_slot: np.ndarray
    trace_value: np.ndarray
    trace_count: np.ndarray
    pos: np.ndarray
    weights: np.ndarray
    weight_memory: np.ndarray
    rng: np.ndarray


class StepBuffers(NamedTuple):
    """One agent's scratch for §3.2.2's step: two time slices (t and t+1) that swap roles every step.

    ``values (2, m, n_actions + 1)``: each learner's Q(s, ·) and, last, V(s);
    ``features (2, m, max_active)`` and ``counts (2, m)``: each learner's active
    features of s (its own feature map); ``votes (m,)``: each learner's decision
    at the state last selected in; ``probs (m, n_actions)``, ``scores
    (n_actions,)``, ``ones (m,)`` (the weights of an unweighted rule) and
    ``work (3, n_actions)``: the aggregation's scratch.
    """

    values: np.ndarray
    features: np.ndarray
    counts: np.ndarray
    votes: np.ndarray
    probs: np.ndarray
    scores: np.ndarray
    ones: np.ndarray
    work: np.ndarray


def allocate_state(
    compiled: CompiledEnsemble, n_runs: int, n_features: int, n_actions: int, seed: int, first_run: int = 0,
    trace_capacity: int | None = None, stream: int | None = None,
) -> AgentState:
    """Fresh learners (Q = 0, no traces, initial weights) for runs ``first_run .. first_run + n_runs - 1``.

    ``n_features`` is the number of columns of every learner's ``W`` (the
    largest feature map's size). Every runner and :class:`AMRLSAgent`
    allocate here, so this is where a ``barto_ac`` learner (Barto et al.'s
    two-action ASE) meets ``n_actions``.
    """
    if n_actions != lk.BARTO_N_ACTIONS and (compiled.int_params[:, lk.I_ALGORITHM] == lk.BARTO_AC).any():
        raise ValueError(f"barto_ac (Barto et al.'s adaptive critic) needs exactly {lk.BARTO_N_ACTIONS} actions "
                         f"(0 = left, 1 = right); this task has {n_actions}")
    m = compiled.int_params.shape[0]
    rows = n_actions + 1
    capacity = trace_capacity or min(rows * n_features, 1 << 16)
    # W (float64) and pos (int32) per value row, and the trace lists (uint32 slot + float64 value).
    per_run = m * (rows * n_features * (8 + 4) + capacity * (4 + 8))
    require_memory(n_runs * per_run, f"the learners' tables ({n_runs} run(s) × {m} learner(s) × {rows} rows × "
                                     f"{n_features:,} features)")
    W = np.zeros((n_runs, m, rows, n_features))
    W[:, compiled.int_params[:, lk.I_FAULT] == lk.FAULT_NAN] = np.nan  # the injected NaN fault (LearnerSpec.fault)
    return AgentState(
        W=W,
        rho=np.zeros((n_runs, m)),
        trace_slot=np.zeros((n_runs, m, capacity), dtype=np.uint32),
        trace_value=np.zeros((n_runs, m, capacity)),
        trace_count=np.zeros((n_runs, m), dtype=np.int64),
        pos=np.full((n_runs, m, rows, n_features), -1, dtype=np.int32),
        weights=np.tile(compiled.initial_weights, (n_runs, 1)),
        weight_memory=np.zeros((n_runs, memory_size(m))),
        rng=make_states(seed, n_runs, first_run, stream),
    )


@njit(cache=True)
def allocate_buffers(m, n_actions, max_active):
    """Zeroed :class:`StepBuffers` for ``m`` learners, ``n_actions`` actions, up to ``max_active`` features."""
    return StepBuffers(
        np.zeros((2, m, n_actions + 1)), np.zeros((2, m, max_active), dtype=np.int64),
        np.zeros((2, m), dtype=np.int64), np.zeros(m, dtype=np.int64), np.zeros((m, n_actions)),
        np.zeros(n_actions), np.ones(m), np.zeros((3, n_actions)),
    )


@njit(cache=True, inline='always')
def run_state(state, r):
    """Run ``r``'s slice of an :class:`AgentState` of R runs.

    Compiled with numba's reference counting on, unlike the kernels: it makes
    views, which the calling loop must own and release like any array it makes.
    """
    return AgentState(state.W[r], state.rho[r], state.trace_slot[r], state.trace_value[r], state.trace_count[r],
                      state.pos[r], state.weights[r], state.weight_memory[r], state.rng[r])


@kernel(inline='always')
def learner_values(state, features, counts, i, n_actions, values):
    """Learner ``i``'s Q(s, ·) and V(s) into ``values[i]``; a learner whose values are NaN or ±inf (diverged, or
    broken) gets all-equal values: no preference (fault tolerance, §3.2)."""
    lk.state_values(state.W[i], features[i], counts[i], n_actions + 1, values[i])
    poisoned = 0.0
    for a in range(n_actions + 1):
        poisoned += 0.0 * values[i, a]  # 0 for a finite value, NaN for NaN or ±inf (no overflow)
    if poisoned != 0.0:
        # All its outputs are those of equal values (a random vote, uniform probabilities, no ranks,
        # z-scores 0), so that it cannot poison the aggregated scores, hence the action every other
        # learner learns from.
        for a in range(n_actions + 1):
            values[i, a] = 0.0


@kernel(inline='always')
def ensemble_select(ensemble, state, buffers, now, explore_kind, explore_param, n_actions):
    """Step (1) of §3.2.2 in slice ``now``: every learner's outputs for s, aggregated, explored; returns a.

    ``state`` is one run's (:func:`run_state`); ``buffers.features[now]`` holds
    s's active features. Leaves each learner's values (``values[now, i]``, V
    last) and decision (``votes[i]``): the weights and the TD update read
    them. ``explore_param`` is ε, the temperature or the semi-uniform
    parameter of ``explore_kind`` (§2.1.6) at this episode. A learner with a
    non-finite value here counts as having no preference (fault tolerance, §3.2).
    A learner with an injected ``random`` or ``argmin`` fault (:class:`~amrls.learners.LearnerSpec`)
    reports faulty values to the rule and the weights (its vote is their argmax); its true values are
    restored before the TD update reads them, so it still learns as a healthy learner would.
    """
    m = ensemble.int_params.shape[0]
    values = buffers.values[now]
    features = buffers.features[now]
    counts = buffers.counts[now]
    faulty = False
    for i in range(m):
        learner_values(state, features, counts, i, n_actions, values)
        fault = ensemble.int_params[i, lk.I_FAULT]
        if fault == lk.FAULT_RANDOM:
            faulty = True
            for a in range(n_actions + 1):
                values[i, a] = uniform(state.rng)
        elif fault == lk.FAULT_ARGMIN:
            faulty = True
            for a in range(n_actions + 1):
                values[i, a] = -values[i, a]  # exact: negating again restores it
        buffers.votes[i] = argmax_random(values[i], n_actions, state.rng)
    action = 0
    if m == 1 and explore_kind == EPSILON_GREEDY and lone_vote_decides_in(ensemble.kernels, ensemble.rule) and (
            not ensemble.weighted or state.weights[0] > 0.0):
        # A lone voter's decision decides the rule (RuleInfo.lone_vote_decides), so the
        # scores would be one-hot on it and ε-greedy on them makes the same draws as this (the individual-learner
        # columns of every table take this path).
        if explore_param > 0.0 and uniform(state.rng) < explore_param:
            action = randint(state.rng, n_actions)
        else:
            action = buffers.votes[0]
    else:
        if needs_probabilities_in(ensemble.kernels, ensemble.rule):
            for i in range(m):
                kind = ensemble.int_params[i, lk.I_POLICY]
                param = ensemble.float_params[i, lk.P_POLICY_PARAM]
                action_probabilities(
                    explore_kind if kind < 0 else kind, explore_param if param < 0 else param,
                    values[i], n_actions, buffers.probs[i],
                )
        aggregate_in(ensemble.kernels, ensemble.rule, values, buffers.probs, buffers.votes,
                     state.weights if ensemble.weighted else buffers.ones, m, n_actions, state.rng, buffers.scores,
                     buffers.work)
        action = sample_action(explore_kind, explore_param, buffers.scores, n_actions, state.rng, buffers.work[0])
    if faulty:
        for i in range(m):
            if ensemble.int_params[i, lk.I_FAULT] != lk.HEALTHY:
                learner_values(state, features, counts, i, n_actions, values)
    return action


@kernel(inline='always')
def ensemble_learn(ensemble, state, buffers, now, a_t, r_t1, a_t1, terminal, n_actions):
    """Step (4) of §3.2.2: every learner updates from the executed transition (s_t, a_t, r_t1, s_t1, a_t1).

    s_t's features and values are slice ``now``, s_t1's the other one. Then the
    weight methods that read each learner's own TD error learn from it (hedge,
    :func:`~amrls.weights.online.learn_weights`).
    """
    after = 1 - now
    m = ensemble.int_params.shape[0]
    for i in range(m):
        delta = lk.learner_update(
            ensemble.kernels, ensemble.int_params[i, lk.I_ALGORITHM], i, ensemble.int_params[i],
            ensemble.float_params[i], state.W[i], state.rho, state.trace_slot[i], state.trace_value[i],
            state.trace_count, state.pos[i], buffers.features[now, i], buffers.counts[now, i], a_t, r_t1,
            buffers.values[after, i], a_t1, terminal, n_actions,
        )
        record_td_error_in(ensemble.kernels, ensemble.weight_method, state.weight_memory, i, m, delta)
    learn_weights_in(ensemble.kernels, ensemble.weight_method, ensemble.weight_params, state.weights,
                     state.weight_memory, m)


@kernel(inline='always')
def ensemble_reward(ensemble, state, buffers, a_t, r_t1):
    """Step (3) of §3.2.2: the weights learn from who agreed with a_t (``buffers.votes``) and from r_t1."""
    update_weights_in(ensemble.kernels, ensemble.weight_method, ensemble.weight_params, state.weights, buffers.votes,
                      a_t, r_t1, state.weight_memory, ensemble.int_params.shape[0])


@kernel(inline='always')
def ensemble_step(ensemble, state, buffers, now, a_t, r_t1, terminal, explore_kind, explore_param, n_actions):
    """The learning procedure of §3.2.2 after the environment answered a_t with r_t1 and s_t1; returns a_t1.

    The one copy of the sequence that every compiled loop and :class:`AMRLSAgent`
    run: (3) the weights learn from who agreed with a_t and from r_t1; (1) unless
    s_t1 is terminal, the ensemble selects a_t1 in s_t1, whose features the
    caller has put in slice ``1 - now``; (4) every learner updates from
    (s_t, a_t, r_t1, s_t1, a_t1). The caller then swaps the slices
    (``now = 1 - now``). At a terminal s_t1, a_t1 is 0 and nothing bootstraps.
    """
    ensemble_reward(ensemble, state, buffers, a_t, r_t1)
    a_t1 = 0
    if not terminal:
        a_t1 = ensemble_select(ensemble, state, buffers, 1 - now, explore_kind, explore_param, n_actions)
    ensemble_learn(ensemble, state, buffers, now, a_t, r_t1, a_t1, terminal, n_actions)
    return a_t1


@kernel
def begin_episode(ensemble, state, episode):
    """Clear every learner's traces; apply the weight stage of ``episode`` (§3.4.2's staged weights)
    or the episode's leader (the ucb bandit, :func:`~amrls.weights.online.begin_episode_weights`)."""
    for i in range(ensemble.int_params.shape[0]):
        lk.clear_traces(state.trace_slot[i], state.trace_count, state.pos[i], i)
    if ensemble.weight_method == STAGED:
        staged_weights(ensemble.stage_starts, ensemble.stage_weights, episode, state.weights, ensemble.int_params.shape[0])
    else:
        begin_weights_in(ensemble.kernels, ensemble.weight_method, ensemble.weight_params, state.weights,
                         state.weight_memory, ensemble.int_params.shape[0])


@kernel
def end_episode(ensemble, state, episode_return):
    """The per-episode part of the weights (the performance method's credit, §3.4.2)."""
    end_weights_in(ensemble.kernels, ensemble.weight_method, ensemble.weight_params, state.weights,
                   state.weight_memory, episode_return, ensemble.int_params.shape[0])


@kernel
def select_action(ensemble, state, buffers, now, explore_kind, explore_param, n_actions):
    """:func:`ensemble_select` as a call of its own: an episode's first action, a greedy probe.

    A loop inlines :func:`ensemble_select` once, through :func:`ensemble_step`;
    its other selections call this. (Inlined twice into one function, numba
    0.68 lost a store to ``buffers.votes`` in one of the copies: the records
    changed. Once per episode a call costs nothing measurable.)
    """
    return ensemble_select(ensemble, state, buffers, now, explore_kind, explore_param, n_actions)


@kernel
def agent_step(ensemble, state, buffers, now, a_t, r_t1, terminal, explore_kind, explore_param, n_actions):
    return ensemble_step(ensemble, state, buffers, now, a_t, r_t1, terminal, explore_kind, explore_param, n_actions)


@kernel(inline='always')
def encode_shared(features, obs, active, counts):
    """Encode ``obs`` with the one map of ``features`` into learner 0's row, copied to every learner's row of
    ``active (m, max_active)``; returns 1, or 0 when ``obs`` is no observation of the map (NaN included)."""
    for j in range(obs.shape[0]):
        if not obs[j] == obs[j]:  # NaN
            return 0
    if encode_learners(features, obs, active, counts) == 0:
        return 0
    for i in range(1, active.shape[0]):
        counts[i] = counts[0]
        for j in range(counts[0]):
            active[i, j] = active[0, j]
    return 1


@kernel
def agent_observe_step(ensemble, features, state, buffers, obs, now, a_t, r_t1, terminated, explore_kind,
                        explore_param, n_actions):
    """:class:`AMRLSAgent`'s step in one call: s_t1's features, then :func:`ensemble_step`; returns a_t1,
    or -1 (nothing learned) when ``obs`` is no observation of the map.

    ``features`` holds one map (a ``CompiledFeatures`` row), the agent's, shared by every learner: ``obs``
    is encoded once and copied to each learner's row.
    """
    if not terminated and encode_shared(features, obs, buffers.features[1 - now], buffers.counts[1 - now]) == 0:
        return -1
    return ensemble_step(ensemble, state, buffers, now, a_t, r_t1, terminated, explore_kind, explore_param, n_actions)


@kernel
def agent_observe_select(ensemble, features, state, buffers, obs, explore_kind, explore_param, n_actions):
    """:func:`select_action` in slice 0 after encoding ``obs`` there (the agent's one map, copied to every
    learner); returns the action, or -1 when ``obs`` is no observation of the map."""
    if encode_shared(features, obs, buffers.features[0], buffers.counts[0]) == 0:
        return -1
    return ensemble_select(ensemble, state, buffers, 0, explore_kind, explore_param, n_actions)
