"""On-line weight learning of §3.4.2.

A learner is *selected* at a step when its own decision equals the action the
ensemble executed. The methods:

* ``fixed``: the initial weights, never changed (all 1: the unweighted rules).
* ``accumulative``: ``w_i += 1`` when learner i is selected.
* ``hill_climber``: ``w_i += δ`` when selected, ``w_i −= δ/(m − 1)`` otherwise;
  weights are kept ≥ 0, because a negative weight would turn a vote into a
  vote against.
* ``performance``: what the ensemble earns is credited to the learners that
  agreed with the executed actions (§3.4.2: "the reward received by AMRLS is
  distributed to each algorithm that gives the same decision"). A per-step
  reward cannot tell learners apart on a task that pays −1 at every step (the
  maze), so the credit is given per episode: at the end of an episode,
  ``w_i += η · f_i · (G − Ḡ) / max(|Ḡ|, 1)``, where ``f_i`` is the share of the
  episode's steps on which learner i agreed, G the episode's return and Ḡ a
  running mean of past returns (rate ``baseline_rate``). Learners that steered
  better-than-usual episodes gain weight; weights are kept ≥ ``min_weight``.
* ``staged``: weights set by the episode, from a table of (first episode,
  weights) stages — the dissertation's hand schedule for heterogeneous
  learners (§5.1.2: more weight to SARSA and Q early, to AC later).

Beside the dissertation's methods, three whose weights do not reward agreeing
with the majority (formulas and sources in docs/ensemble-quality.md):

* ``reward_credit``: §3.4.2's "summing up the instant rewards distributed to
  each algorithm", as a discounted mean so that it can change its mind:
  ``S_i ← β S_i + r·[v_i = a]``, ``N_i ← β N_i + [v_i = a]``, ``c_i = S_i / N_i``,
  and ``w_i = w_min + (c_i − min_j c_j) / (max_j c_j − min_j c_j)`` (all 1 when
  the credits are equal). A mean, not a sum: on a task paying −1 at every step
  a sum only counts agreements, which rewards agreeing with the majority again.
* ``hedge``: exponential weights (Freund & Schapire 1997) over each learner's
  own TD error δ_i on the executed transition (the δ its own update uses):
  loss ``ℓ_i = |δ_i| / max_j |δ_j|`` ∈ [0, 1] (1 for a non-finite δ_i),
  ``w_i ← max(w_min, w_i · exp(−η ℓ_i))``, rescaled to keep Σ w (the floor lets
  a learner recover; rate η = ``hedge_rate``).
* ``ucb``: an episode-level bandit, UCB1 (Auer, Cesa-Bianchi & Fischer 2002):
  at the start of each episode one learner is the leader (weight 1, the others
  0), so a weighted rule follows its greedy policy while every learner learns
  from every step; each learner leads once, then the one maximising
  ``(Ḡ_i − G_min)/(G_max − G_min) + c·sqrt(2 ln n / n_i)`` (Ḡ_i the mean return
  of the episodes it led, n_i their number, n all episodes, c = ``ucb_c``);
  with ``ucb_discount`` γ < 1 the sums and counts fade by γ per episode
  (discounted UCB, Garivier & Moulines 2011).

Selection that follows return (the policies' returns, not the learners' own errors; formulas, sources and
simplifications in the functions' docstrings and docs/ensemble-quality.md):

* ``esbas``: ESBAS (Laroche & Féraud 2018): epochs of doubling length, within each a fresh UCB1 bandit over
  the learners picks the episode's leader (weight 1, the others 0), scored by the episode's return.
* ``balancing``: regret balancing with doubling (Cutkosky et al. 2021's dynamic balancing, the test in the
  form of Pacchiano, Dann & Gentile 2023): the leader is the learner with the smallest candidate regret
  bound ``d_i sqrt(n_i)``; a learner whose optimistic mean return falls below the best pessimistic one
  has its ``d_i`` doubled.
* ``return_credit``: each learner's discounted mean of the episode returns weighted by its agreement share
  ``f_i`` (the episodes it steered), min-max scaled to weights.
* ``return_overlap``: ``return_credit``'s weights, set to 0 for the learners whose confidence interval lies
  below the leader's: the rules aggregate only among the plausibly best learners.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np
from amrls.utils.jit import CodeTable, KernelSet, kernel

FIXED = 0
ACCUMULATIVE = 1
HILL_CLIMBER = 2
PERFORMANCE = 3
STAGED = 4
REWARD_CREDIT = 5
HEDGE = 6
UCB = 7
ESBAS = 8
BALANCING = 9
RETURN_CREDIT = 10
RETURN_OVERLAP = 11


@dataclass(frozen=True)
class WeightMethodInfo:
    """One weight method: its kernel code, a one-line meaning, the :class:`WeightSpec` settings it reads,
    whether a lone learner's weight can never fall below where it started (so that a lone voter with a
    positive initial weight keeps deciding a weighted vote), its kernels — per hook, ``(kernel, the
    arguments it reads)`` or ``None`` (nothing to do then): ``update`` every step (``UPDATE_ARGUMENTS``),
    ``record`` each learner's TD error, ``learn`` after the learners updated, ``begin`` and ``end`` of an
    episode — and whether the ensemble's default kernels compile it (``base``;
    ``amrls.ensemble.core.kernel_set``)."""

    code: int
    description: str
    params: tuple[str, ...]
    lone_weight_never_falls: bool
    update: tuple | None = field(default=None, repr=False)
    record: tuple | None = field(default=None, repr=False)
    learn: tuple | None = field(default=None, repr=False)
    begin: tuple | None = field(default=None, repr=False)
    end: tuple | None = field(default=None, repr=False)
    base: bool = False


DEFAULT_WEIGHT_METHOD = "accumulative"  # chosen with amrls.ensemble.DEFAULT_RULE (which says how)


# Columns of the weight parameter array.
(W_DELTA, W_ETA, W_BASELINE_RATE, W_MIN, W_DISCOUNT, W_HEDGE_RATE, W_UCB_C, W_UCB_DISCOUNT, W_FIRST_EPOCH, W_BALANCE_D,
 W_BALANCE_DELTA, W_CREDIT_DISCOUNT, W_CREDIT_Z) = range(13)
# Layout of the weight memory (length 4m + 8): the performance method's running
# mean return, episodes seen (also esbas', balancing's and the return methods' count), this episode's steps
# and one agreement count per learner (the first m + 3 entries, the layout of saves made before the methods
# below existed; the return methods count agreements there too); then two blocks of m (reward_credit: S_i
# and N_i; hedge: |δ_i| in the first; ucb, esbas and balancing: the return sum and count of the episodes each
# led; the return methods: S_i and N_i) and three scalars (ucb, esbas, balancing: the leader, the lowest and
# highest return seen) — the layout of saves made before the selection methods (length 3m + 6); then a block
# of m (balancing: how often each d_i doubled; the return methods: Σ f_i G²) and two scalars (esbas: the
# episodes left in this epoch, the epoch's length).
M_MEAN_RETURN, M_EPISODES, M_STEPS, M_AGREE = range(4)


def memory_size(m: int) -> int:
    """Length of the per-run weight memory for ``m`` learners."""
    return M_AGREE + 4 * m + 5


def old_memory_sizes(m: int) -> tuple[int, ...]:
    """Lengths of the weight memory of agents saved by older versions (each a prefix of today's layout:
    :class:`~amrls.ensemble.AMRLSAgent` pads them with zeros, the new methods' starting statistics)."""
    return M_AGREE + m, M_AGREE + 3 * m + 3


# -- each method's kernels, by hook (registered with the method in WEIGHT_METHODS, at the end) ------------


@kernel(inline='always')
def accumulative_step(weights, votes, action, m):
    """``accumulative``: ``w_i += 1`` when learner i agreed with the executed action (§3.4.2)."""
    for i in range(m):
        if votes[i] == action:
            weights[i] += 1.0


@kernel(inline='always')
def hill_climber_step(params, weights, votes, action, m):
    """``hill_climber``: ``w_i += δ`` when learner i agreed, ``w_i −= δ/(m − 1)`` (not below 0) otherwise."""
    delta = params[W_DELTA]
    penalty = delta / (m - 1) if m > 1 else 0.0
    for i in range(m):
        if votes[i] == action:
            weights[i] += delta
        else:
            weights[i] = max(0.0, weights[i] - penalty)


@kernel(inline='always')
def count_agreements(votes, action, memory, m):
    """The episode's steps and each learner's agreements, which the return-following methods spend at its end."""
    memory[M_STEPS] += 1.0
    for i in range(m):
        if votes[i] == action:
            memory[M_AGREE + i] += 1.0


@kernel(inline='always')
def reward_credit(params, weights, votes, action, reward, memory, m):
    """``reward_credit`` (module docstring): the discounted mean reward of the steps learner i agreed on.

    §3.4.2 names "summing up the instant rewards distributed to each algorithm";
    the discount β lets old credit fade, the mean keeps a learner that agrees
    often from being paid (or charged) for agreeing, and the min-max scaling makes
    the weights independent of the reward's scale: the best-credited learner gets
    ``1 + w_min``, the worst ``w_min``.
    """
    beta = params[W_DISCOUNT]
    s0 = M_AGREE + m
    n0 = M_AGREE + 2 * m
    for i in range(m):
        agree = votes[i] == action
        memory[s0 + i] = beta * memory[s0 + i] + (reward if agree else 0.0)
        memory[n0 + i] = beta * memory[n0 + i] + (1.0 if agree else 0.0)
    min_max_weights(params[W_MIN], weights, memory, m)


@kernel(inline='always')
def min_max_weights(w_min, weights, memory, m):
    """``w_i = w_min + (c_i − min_j c_j) / (max_j c_j − min_j c_j)`` for the credits ``c_i = S_i / N_i`` (the
    memory's blocks at ``M_AGREE + m`` and ``M_AGREE + 2m``); 1 for a learner without credit (N_i = 0), and
    for all when nothing tells the credited learners apart. ``reward_credit`` and ``return_credit``."""
    s0 = M_AGREE + m
    n0 = M_AGREE + 2 * m
    lo = math.inf
    hi = -math.inf
    for i in range(m):
        if memory[n0 + i] > 0.0:
            credit = memory[s0 + i] / memory[n0 + i]
            lo = min(lo, credit)
            hi = max(hi, credit)
    for i in range(m):
        if memory[n0 + i] > 0.0 and hi > lo:
            weights[i] = w_min + (memory[s0 + i] / memory[n0 + i] - lo) / (hi - lo)
        else:  # no credit yet, or nothing tells the learners apart
            weights[i] = 1.0


@kernel(inline='always')
def hedge_record(memory, i, m, delta):
    """``hedge``: keep learner i's TD error δ_i of this step for :func:`hedge_learn` (−1 marks a non-finite δ)."""
    if m > 1:  # a lone learner's errors are never read (hedge_learn)
        memory[M_AGREE + m + i] = abs(delta) if math.isfinite(delta) else -1.0


@kernel(inline='always')
def hedge_learn(params, weights, memory, m):
    """``hedge``, after every learner updated: the exponential-weights step on the TD errors :func:`hedge_record` kept.

    ``ℓ_i = |δ_i| / max_j |δ_j|`` (1 for a non-finite δ_i, 0 when every error is 0),
    ``w_i ← max(w_min, w_i exp(−η ℓ_i))``, then rescaled to the weights' total before
    the step (the scale the weighted rules see stays that of the initial weights;
    the floor, about ``w_min`` after the rescaling, lets a learner regain weight).
    A no-op for a lone learner: rescaled to the total before the step, its weight would stay its own (up
    to the rounding of that rescaling), and it decides alone anyway.
    """
    if m == 1:
        return
    e0 = M_AGREE + m
    worst = 0.0
    for i in range(m):
        worst = max(worst, memory[e0 + i])
    before = 0.0
    after = 0.0
    for i in range(m):
        error = memory[e0 + i]
        loss = 1.0 if error < 0.0 else (error / worst if worst > 0.0 else 0.0)
        before += weights[i]
        weights[i] *= math.exp(-params[W_HEDGE_RATE] * loss)
        after += weights[i]
    if after > 0.0:
        floored = 0.0
        for i in range(m):
            weights[i] = max(params[W_MIN], weights[i])
            floored += weights[i]
        for i in range(m):
            weights[i] *= before / floored


@kernel(inline='always')
def lead(leader, weights, memory, m):
    """Make ``leader`` the episode's leader: all the weight (1, the others 0), remembered for the episode's end."""
    memory[M_AGREE + 3 * m] = leader
    for i in range(m):
        weights[i] = 1.0 if i == leader else 0.0


@kernel(inline='always')
def ucb_begin(params, weights, memory, m):
    """``ucb``: UCB1 (module docstring, :func:`ucb1_leader`) chooses the episode's leader."""
    lead(ucb1_leader(params[W_UCB_C], memory, m), weights, memory, m)


@kernel(inline='always')
def esbas_begin(params, weights, memory, m):
    """``esbas``: :func:`esbas_leader` chooses the episode's leader."""
    lead(esbas_leader(params, memory, m), weights, memory, m)


@kernel(inline='always')
def balancing_begin(params, weights, memory, m):
    """``balancing``: :func:`balancing_leader` chooses the episode's leader."""
    lead(balancing_leader(params, memory, m), weights, memory, m)


@kernel(inline='always')
def scaled_mean(memory, m, i):
    """Learner i's mean return over the episodes it led, scaled to [0, 1] by the lowest and highest returns
    seen (0 while they are equal): UCB1's and the balancing test's bounds assume rewards in [0, 1]."""
    lo = memory[M_AGREE + 3 * m + 1]
    span = memory[M_AGREE + 3 * m + 2] - lo
    mean = memory[M_AGREE + m + i] / memory[M_AGREE + 2 * m + i]
    return (mean - lo) / span if span > 0.0 else 0.0


@kernel(inline='always')
def ucb1_leader(c, memory, m):
    """UCB1 over the leaders' returns: each learner leads once (in index order), then the largest index
    ``(Ḡ_i − G_min)/(G_max − G_min) + c sqrt(2 ln n / n_i)`` leads (ties: the lower index; n = Σ n_i)."""
    n0 = M_AGREE + 2 * m
    leader = -1
    episodes = 0.0
    for i in range(m):
        episodes += memory[n0 + i]
        if leader < 0 and memory[n0 + i] == 0.0:
            leader = i
    if leader < 0:
        best = -math.inf
        for i in range(m):
            index = scaled_mean(memory, m, i) + c * math.sqrt(2.0 * math.log(episodes) / memory[n0 + i])
            if index > best:
                best = index
                leader = i
    return leader


@kernel(inline='always')
def esbas_leader(params, memory, m):
    """ESBAS (Laroche & Féraud 2018, Algorithm 1): epoch β lasts ``L 2^β`` episodes (L = ``first_epoch``;
    the paper's L = 1); at an epoch's start the bandit's return sums and counts are reset, and within the
    epoch UCB1 (:func:`ucb1_leader`, n counting the epoch's episodes) picks each episode's leader.

    The paper freezes the learners' policies within an epoch (they learn from all the data only at its
    start), so that each epoch's bandit is stationary; here every learner keeps learning from every
    transition, as AMRLS's learners always do: the bandit sees slowly improving arms, and the reset at
    each epoch's start bounds how old its statistics get. The scaling to [0, 1] uses the lowest and
    highest returns of the whole run (kept across epochs).
    """
    e0 = M_AGREE + 4 * m + 3
    if memory[e0] == 0.0:  # a new epoch: double the last one's length (the first: L)
        memory[e0 + 1] = params[W_FIRST_EPOCH] if memory[e0 + 1] == 0.0 else 2.0 * memory[e0 + 1]
        memory[e0] = memory[e0 + 1]
        for i in range(m):
            memory[M_AGREE + m + i] = 0.0
            memory[M_AGREE + 2 * m + i] = 0.0
    memory[e0] -= 1.0
    return ucb1_leader(params[W_UCB_C], memory, m)


@kernel(inline='always')
def balancing_width(params, n, m):
    """The confidence width ``sqrt(ln(m max(1, ln n) / δ) / (2n))`` of a mean of n returns in [0, 1]
    (Hoeffding, with the ln ln n of a bound that holds at every n, as in D3RB's test)."""
    return math.sqrt(math.log(m * max(1.0, math.log(n)) / params[W_BALANCE_DELTA]) / (2.0 * n))


@kernel(inline='always')
def balancing_leader(params, memory, m):
    """Regret balancing (Pacchiano et al. 2020; Cutkosky et al. 2021): each learner leads once, then the
    learner with the smallest candidate regret bound ``d̂_i sqrt(n_i)`` leads (ties: the lower index), where
    ``d̂_i = d_min 2^{k_i}`` (k_i: how often its bound was refuted, :func:`balancing_test`)."""
    n0 = M_AGREE + 2 * m
    k0 = M_AGREE + 3 * m + 3
    leader = -1
    best = math.inf
    for i in range(m):
        if memory[n0 + i] == 0.0:
            return i
        bound = params[W_BALANCE_D] * 2.0 ** memory[k0 + i] * math.sqrt(memory[n0 + i])
        if bound < best:
            best = bound
            leader = i
    return leader


@kernel(inline='always')
def balancing_test(params, memory, m, i):
    """Dynamic balancing's misspecification test for the learner i that just led (Cutkosky et al. 2021, in
    the form of D3RB, Pacchiano, Dann & Gentile 2023): with μ_j the scaled mean return (:func:`scaled_mean`),
    if ``μ_i + d̂_i / sqrt(n_i) + w(n_i) < max_j (μ_j − w(n_j))`` (w: :func:`balancing_width`; j over the
    learners that led), i's candidate bound ``d̂_i sqrt(n_i)`` is refuted and ``d̂_i`` doubles."""
    n0 = M_AGREE + 2 * m
    k0 = M_AGREE + 3 * m + 3
    lower = -math.inf
    for j in range(m):
        if memory[n0 + j] > 0.0:
            lower = max(lower, scaled_mean(memory, m, j) - balancing_width(params, memory[n0 + j], m))
    n = memory[n0 + i]
    upper = (scaled_mean(memory, m, i) + params[W_BALANCE_D] * 2.0 ** memory[k0 + i] / math.sqrt(n)
             + balancing_width(params, n, m))
    if upper < lower:
        memory[k0 + i] += 1.0


@kernel(inline='always')
def record_leader_return(memory, m, episode_return, first):
    """Add the episode's return to its leader's sum and count; track the lowest and highest return seen
    (``first``: the run's first episode, which sets them)."""
    leader = int(memory[M_AGREE + 3 * m])
    memory[M_AGREE + m + leader] += episode_return
    memory[M_AGREE + 2 * m + leader] += 1.0
    lo = M_AGREE + 3 * m + 1
    memory[lo] = episode_return if first else min(memory[lo], episode_return)
    memory[lo + 1] = episode_return if first else max(memory[lo + 1], episode_return)


@kernel(inline='always')
def return_estimates(params, memory, episode_return, m):
    """The return methods' per-episode statistics: with ``f_i`` learner i's agreement share of the
    episode's steps and β = ``credit_discount``, ``S_i ← β S_i + f_i G``, ``N_i ← β N_i + f_i``,
    ``Q_i ← β Q_i + f_i G²``: ``S_i / N_i`` is the f-weighted, discounted mean return of the episodes it
    steered. Clears the episode's agreement counts."""
    steps = memory[M_STEPS]
    beta = params[W_CREDIT_DISCOUNT]
    for i in range(m):
        share = memory[M_AGREE + i] / steps if steps > 0.0 else 0.0
        memory[M_AGREE + m + i] = beta * memory[M_AGREE + m + i] + share * episode_return
        memory[M_AGREE + 2 * m + i] = beta * memory[M_AGREE + 2 * m + i] + share
        memory[M_AGREE + 3 * m + 3 + i] = beta * memory[M_AGREE + 3 * m + 3 + i] + share * episode_return ** 2
        memory[M_AGREE + i] = 0.0
    memory[M_STEPS] = 0.0


@kernel(inline='always')
def interval_half(memory, m, i):
    """``s_i / sqrt(N_i)``, the half-width of :func:`overlap_weights`' interval per unit of z (N_i > 1)."""
    n = memory[M_AGREE + 2 * m + i]
    mean = memory[M_AGREE + m + i] / n
    return math.sqrt(max(0.0, memory[M_AGREE + 3 * m + 3 + i] - n * mean * mean) / (n - 1.0) / n)


@kernel(inline='always')
def overlap_weights(z, weights, memory, m):
    """``return_overlap``'s gate on the weights :func:`min_max_weights` set: the leader L maximises
    ``c_i = S_i / N_i`` among the learners with N_i > 1, and learner i's weight is set to 0 unless
    ``c_i + z s_i / sqrt(N_i) ≥ c_L − z s_L / sqrt(N_L)`` (its interval reaches the leader's), with
    ``s_i² = (Q_i − N_i c_i²) / (N_i − 1)`` (the f-weighted sample variance, N_i standing for the number of
    episodes). A learner with N_i ≤ 1 has no variance estimate: its interval is unbounded, it keeps its weight
    (as all do before any learner has an estimate)."""
    s0 = M_AGREE + m
    n0 = M_AGREE + 2 * m
    leader = -1
    best = -math.inf
    for i in range(m):
        if memory[n0 + i] > 1.0 and memory[s0 + i] / memory[n0 + i] > best:
            best = memory[s0 + i] / memory[n0 + i]
            leader = i
    if leader < 0:
        return
    reach = best - z * interval_half(memory, m, leader)
    for i in range(m):
        if memory[n0 + i] > 1.0 and memory[s0 + i] / memory[n0 + i] + z * interval_half(memory, m, i) < reach:
            weights[i] = 0.0


@kernel(inline='always')
def ucb_end(params, memory, episode_return, m):
    """``ucb``: the leader's return, after the old episodes faded (discounted UCB, Garivier & Moulines 2011)."""
    first = True
    for i in range(m):
        first = first and memory[M_AGREE + 2 * m + i] == 0.0
        # Discounted UCB (Garivier & Moulines 2011): old episodes fade, as the learners improve.
        memory[M_AGREE + m + i] *= params[W_UCB_DISCOUNT]
        memory[M_AGREE + 2 * m + i] *= params[W_UCB_DISCOUNT]
    record_leader_return(memory, m, episode_return, first)


@kernel(inline='always')
def esbas_end(params, memory, episode_return, m):
    """``esbas``: the leader's return; one more episode."""
    record_leader_return(memory, m, episode_return, memory[M_EPISODES] == 0.0)
    memory[M_EPISODES] += 1.0


@kernel(inline='always')
def balancing_end(params, memory, episode_return, m):
    """``balancing``: the leader's return and one more episode (as :func:`esbas_end`), then its bound's test."""
    esbas_end(params, memory, episode_return, m)
    balancing_test(params, memory, m, int(memory[M_AGREE + 3 * m]))


@kernel(inline='always')
def return_credit_end(params, weights, memory, episode_return, m):
    """``return_credit``: the episode's estimates (:func:`return_estimates`), then min-max scaled weights."""
    return_estimates(params, memory, episode_return, m)
    memory[M_EPISODES] += 1.0
    min_max_weights(params[W_MIN], weights, memory, m)


@kernel(inline='always')
def return_overlap_end(params, weights, memory, episode_return, m):
    """``return_overlap``: :func:`return_credit_end`'s weights, gated by :func:`overlap_weights`."""
    return_credit_end(params, weights, memory, episode_return, m)
    overlap_weights(params[W_CREDIT_Z], weights, memory, m)


@kernel(inline='always')
def performance_end(params, weights, memory, episode_return, m):
    """``performance``: the episode's credit ``η f_i (G − Ḡ) / max(|Ḡ|, 1)`` (module docstring); Ḡ moves."""
    steps = memory[M_STEPS]
    if memory[M_EPISODES] == 0.0:
        memory[M_MEAN_RETURN] = episode_return  # the first episode only sets the baseline
    elif steps > 0.0:
        mean = memory[M_MEAN_RETURN]
        advantage = (episode_return - mean) / max(abs(mean), 1.0)
        for i in range(m):
            share = memory[M_AGREE + i] / steps
            weights[i] = max(params[W_MIN], weights[i] + params[W_ETA] * share * advantage)
        memory[M_MEAN_RETURN] += params[W_BASELINE_RATE] * (episode_return - mean)
    memory[M_EPISODES] += 1.0
    memory[M_STEPS] = 0.0
    for i in range(m):
        memory[M_AGREE + i] = 0.0


@kernel
def staged_weights(stage_starts, stage_weights, episode, weights, m):
    """Set ``weights`` to the last stage whose first episode is ≤ ``episode``."""
    chosen = -1
    for k in range(stage_starts.shape[0]):
        if stage_starts[k] <= episode:
            chosen = k
    if chosen >= 0:
        for i in range(m):
            weights[i] = stage_weights[chosen, i]


def weight_stage(stage) -> tuple[int, tuple]:
    """One ``[first_episode, [w_1, …, w_m]]`` entry of staged weights, its episode a whole number in int64."""
    try:
        start, weights = stage
        whole = float(start).is_integer() and 0 <= start < 1 << 63
    except (TypeError, ValueError, OverflowError):
        whole = False
    if not whole or isinstance(start, bool):
        raise ValueError(f"a weight stage is [first_episode, [w_1, ..., w_m]] with a whole episode ≥ 0, got {stage!r}")
    if not isinstance(weights, (list, tuple)):
        raise ValueError(f"a weight stage's weights are a list, got {weights!r}")
    return int(start), tuple(weights)


@dataclass(frozen=True)
class WeightSpec:
    """How the ensemble learns its learner weights on-line (§3.4.2).

    Attributes
    ----------
    method:
        A name in :data:`WEIGHT_METHODS`: the dissertation's ``fixed``, ``accumulative``,
        ``hill_climber``, ``performance`` or ``staged`` (§3.4.2), or ``reward_credit``, ``hedge``
        or ``ucb``, or the selection that follows return: ``esbas``, ``balancing``, ``return_credit``,
        ``return_overlap``. Default :data:`DEFAULT_WEIGHT_METHOD` (``accumulative``), chosen with the default rule (docs/ensemble-default.md).
    delta:
        The hill climber's step δ, 0 < δ < 1.
    eta:
        The performance method's credit rate η.
    baseline_rate:
        The rate of the performance method's running mean return.
    min_weight:
        The performance method's floor on a weight.
    initial:
        Starting weights (default all 1, §3.4.2 "Initialize W = [1, 1, …, 1]").
    stages:
        For ``staged``: ``((first_episode, (w_1, …, w_m)), …)``.
    discount:
        ``reward_credit``'s per-step discount β of its credit, 0 ≤ β ≤ 1 (default
        0.99: a memory of about 100 steps).
    hedge_rate:
        Hedge's learning rate η per step. Default 0.01: Hedge's rate for a
        horizon of T steps is ``sqrt(8 ln m / T)`` (Freund & Schapire 1997), 0.01
        for m = 3 and T ≈ 10⁵ steps, a mountain-car run; larger η follows faster.
    ucb_c:
        UCB1's exploration coefficient c (the bonus ``c sqrt(2 ln n / n_i)``; c = 1 is UCB1).
    ucb_discount:
        The per-episode discount γ of the bandit's return sums and counts (discounted
        UCB, Garivier & Moulines 2011); 1 is UCB1, which assumes returns that do not
        change, while the learners' do.
    first_epoch:
        ESBAS's first epoch length L in episodes, a whole number ≥ 1; epoch β lasts ``L 2^β``
        episodes. Default 1, the paper's (Laroche & Féraud 2018, Algorithm 1).
    balance_d:
        Regret balancing's starting candidate constant d_min > 0 of the bound ``d_i sqrt(n_i)`` (returns
        scaled to [0, 1]). Default 1: the regret of one episode is at most 1, the bound at n_i = 1.
    balance_delta:
        The balancing test's confidence δ, 0 < δ < 1. Default 0.05.
    credit_discount:
        The return methods' per-episode discount β of their estimates, 0 < β ≤ 1. Default 0.95: a
        memory of about 20 episodes (1/(1 − β)), as the learners' policies change while they learn.
    credit_z:
        ``return_overlap``'s interval half-width in standard errors, z ≥ 0. Default 2 (about 95 % for
        a normal mean); 0 keeps only the learners tied with the leader.
    """

    method: str = DEFAULT_WEIGHT_METHOD
    delta: float = 0.1
    eta: float = 0.1
    baseline_rate: float = 0.1
    min_weight: float = 1e-3
    initial: tuple[float, ...] | None = None
    stages: tuple[tuple[int, tuple[float, ...]], ...] = field(default_factory=tuple)
    discount: float = 0.99
    hedge_rate: float = 0.01
    ucb_c: float = 1.0
    ucb_discount: float = 1.0
    first_epoch: int = 1
    balance_d: float = 1.0
    balance_delta: float = 0.05
    credit_discount: float = 0.95
    credit_z: float = 2.0

    def __post_init__(self) -> None:
        if not isinstance(self.method, str) or self.method not in WEIGHT_METHODS:
            raise ValueError(f"unknown weight method {self.method!r}; choose one of {', '.join(WEIGHT_METHODS)}")
        if not 0 < self.delta < 1:
            raise ValueError(f"hill-climber delta must lie in (0, 1), got {self.delta!r}")
        for name in ("eta", "baseline_rate", "min_weight", "hedge_rate", "ucb_c", "credit_z"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"weights {name} must be a finite number ≥ 0, got {value!r}")
        if not (math.isfinite(self.discount) and 0 <= self.discount <= 1):
            raise ValueError(f"reward-credit discount must lie in [0, 1], got {self.discount!r}")
        if not (math.isfinite(self.ucb_discount) and 0 < self.ucb_discount <= 1):
            raise ValueError(f"ucb_discount must lie in (0, 1], got {self.ucb_discount!r}")
        epoch = self.first_epoch  # an int, or a float with a whole value (as TOML or JSON may give it)
        if isinstance(epoch, numbers.Integral) and not isinstance(epoch, bool):
            whole = 1 <= epoch <= 1 << 40
        else:
            whole = isinstance(epoch, numbers.Real) and math.isfinite(epoch) and float(epoch).is_integer() and (
                1 <= epoch <= 1 << 40) and not isinstance(epoch, bool)
        if not whole:
            raise ValueError(f"first_epoch (ESBAS's first epoch, in episodes) must be a whole number from 1 to 2^40, "
                             f"got {self.first_epoch!r}")
        if not (math.isfinite(self.balance_d) and self.balance_d > 0):
            raise ValueError(f"balance_d must be a finite number > 0, got {self.balance_d!r}")
        if not (math.isfinite(self.balance_delta) and 0 < self.balance_delta < 1):
            raise ValueError(f"balance_delta must lie in (0, 1), got {self.balance_delta!r}")
        if not (math.isfinite(self.credit_discount) and 0 < self.credit_discount <= 1):
            raise ValueError(f"credit_discount must lie in (0, 1], got {self.credit_discount!r}")
        # Checked here, where every spec passes, not only where plain data is read (EnsembleSpec.from_dict).
        object.__setattr__(self, "stages", tuple(weight_stage(stage) for stage in self.stages))
        if self.method == "staged" and not self.stages:
            raise ValueError("staged weights need stages: ((first_episode, (w_1, ..., w_m)), ...)")

    def arrays(self, m: int) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(method, params, initial, stage_starts, stage_weights)`` for ``m`` learners, checked."""
        initial = np.ones(m) if self.initial is None else np.asarray(self.initial, dtype=np.float64)
        if initial.shape != (m,) or not np.isfinite(initial).all() or (initial < 0).any():
            raise ValueError(f"initial weights must be {m} finite numbers ≥ 0, got {self.initial!r}")
        starts = np.array([s for s, _ in self.stages], dtype=np.int64)
        stage_weights = np.zeros((len(self.stages), m))
        for k, (_, w) in enumerate(self.stages):
            w = np.asarray(w, dtype=np.float64)
            if w.shape != (m,) or not np.isfinite(w).all() or (w < 0).any():
                raise ValueError(f"every weight stage needs {m} finite weights ≥ 0, got {tuple(w)!r}")
            stage_weights[k] = w
        params = np.array([self.delta, self.eta, self.baseline_rate, self.min_weight, self.discount,
                           self.hedge_rate, self.ucb_c, self.ucb_discount, self.first_epoch, self.balance_d,
                           self.balance_delta, self.credit_discount, self.credit_z])
        return WEIGHT_METHODS[self.method].code, params, initial, starts, stage_weights


# -- the methods' registration, and the dispatchers -----------------------------------------------------

#: The arguments each hook's kernel may read (a method's registration names the ones each kernel reads).
UPDATE_ARGUMENTS = "params, weights, votes, action, reward, memory, m"  # every step, after the reward
RECORD_ARGUMENTS = "memory, i, m, delta"  # every learner's TD error δ_i, as it updates
LEARN_ARGUMENTS = "params, weights, memory, m"  # every step, after every learner updated
BEGIN_ARGUMENTS = "params, weights, memory, m"  # every episode's start
END_ARGUMENTS = "params, weights, memory, episode_return, m"  # every episode's end
_COUNT = (count_agreements, "votes, action, memory, m")
_BEGIN = BEGIN_ARGUMENTS
_END = END_ARGUMENTS
_LEADER_END = "params, memory, episode_return, m"

WEIGHT_KERNELS = CodeTable("weights", "weight method", hooks=("update", "record", "learn", "begin", "end"))
"""The weight methods' kernels by code and hook, filled from :data:`WEIGHT_METHODS`."""

WEIGHT_METHODS: dict[str, WeightMethodInfo] = {
    "fixed": WeightMethodInfo(FIXED, "the initial weights, never changed (all 1: the unweighted rules)", ("initial",),
                             True, base=True),
    "accumulative": WeightMethodInfo(ACCUMULATIVE, "w_i += 1 when learner i is selected, §3.4.2", ("initial",), True,
                                     update=(accumulative_step, "weights, votes, action, m"), base=True),
    # With one learner the penalty δ/(m − 1) is 0: its weight only grows.
    "hill_climber": WeightMethodInfo(HILL_CLIMBER, "w_i += δ when selected, −= δ/(m − 1) otherwise, §3.4.2",
                                     ("delta", "initial"), True,
                                     update=(hill_climber_step, "params, weights, votes, action, m"), base=True),
    "performance": WeightMethodInfo(PERFORMANCE, "per-episode credit from the return to the learners that agreed, "
                                    "§3.4.2", ("eta", "baseline_rate", "min_weight", "initial"), False,
                                    update=_COUNT, end=(performance_end, _END)),
    # staged's weights are set by amrls.ensemble.core.begin_episode (staged_weights), which reads the stages.
    "staged": WeightMethodInfo(STAGED, "weights set by episode from a table of stages, §5.1.2", ("initial", "stages"),
                               False, base=True),
    "reward_credit": WeightMethodInfo(REWARD_CREDIT, "discounted mean reward of the steps a learner agreed on, "
                                      "min-max scaled, §3.4.2", ("discount", "min_weight"), True,
                                      update=(reward_credit, "params, weights, votes, action, reward, memory, m")),
    "hedge": WeightMethodInfo(HEDGE, "exponential weights over each learner's own TD error (Hedge)",
                              ("hedge_rate", "min_weight", "initial"), True,
                              record=(hedge_record, "memory, i, m, delta"), learn=(hedge_learn, "params, weights, memory, m")),
    "ucb": WeightMethodInfo(UCB, "UCB1 bandit over episode returns picks the leading learner per episode",
                            ("ucb_c", "ucb_discount"), True, begin=(ucb_begin, _BEGIN), end=(ucb_end, _LEADER_END)),
    "esbas": WeightMethodInfo(ESBAS, "ESBAS: a UCB1 bandit over episode returns, reset at epochs of doubling length, "
                              "picks the leading learner per episode", ("ucb_c", "first_epoch"), True,
                              begin=(esbas_begin, _BEGIN), end=(esbas_end, _LEADER_END)),
    "balancing": WeightMethodInfo(BALANCING, "regret balancing: the learner with the smallest candidate regret bound "
                                  "leads the episode; bounds double when returns refute them",
                                  ("balance_d", "balance_delta"), True,
                                  begin=(balancing_begin, _BEGIN), end=(balancing_end, _LEADER_END)),
    "return_credit": WeightMethodInfo(RETURN_CREDIT, "discounted mean return of the episodes a learner agreed in "
                                      "(weighted by its agreement share), min-max scaled",
                                      ("credit_discount", "min_weight", "initial"), True,
                                      update=_COUNT, end=(return_credit_end, _END)),
    "return_overlap": WeightMethodInfo(RETURN_OVERLAP, "return_credit's weights, 0 for the learners whose return "
                                       "estimate's confidence interval lies below the leader's",
                                       ("credit_discount", "credit_z", "min_weight", "initial"), True,
                                       update=_COUNT, end=(return_overlap_end, _END)),
}
for _info in WEIGHT_METHODS.values():
    WEIGHT_KERNELS.register(_info.code, update=_info.update, record=_info.record, learn=_info.learn,
                            begin=_info.begin, end=_info.end)
del _info
#: The codes the ensemble's default kernels compile (amrls.ensemble.core.kernel_set).
BASE_WEIGHT_CODES = {info.code for info in WEIGHT_METHODS.values() if info.base}
#: Every registered method: what the standalone entry points below compile.
ALL_WEIGHTS = KernelSet({"weights": WEIGHT_KERNELS.codes()}, "every weight method")

update_weights_in = WEIGHT_KERNELS.dispatcher("update_weights_in", UPDATE_ARGUMENTS, "update")
record_td_error_in = WEIGHT_KERNELS.dispatcher("record_td_error_in", RECORD_ARGUMENTS, "record")
learn_weights_in = WEIGHT_KERNELS.dispatcher("learn_weights_in", LEARN_ARGUMENTS, "learn")
begin_weights_in = WEIGHT_KERNELS.dispatcher("begin_weights_in", BEGIN_ARGUMENTS, "begin")
end_weights_in = WEIGHT_KERNELS.dispatcher("end_weights_in", END_ARGUMENTS, "end")


@kernel(inline='always')
def update_weights(method, params, weights, votes, action, reward, memory, m):
    """One step of weight learning after the ensemble executed ``action`` and earned ``reward``.

    ``memory`` (see :func:`memory_size`) collects the per-episode agreement counts that
    :func:`end_episode_weights` spends. This and the four entry points below compile every method; the
    ensemble's kernels call the ``*_in`` dispatchers, which compile only its own.
    """
    update_weights_in(ALL_WEIGHTS, method, params, weights, votes, action, reward, memory, m)


@kernel(inline='always')
def record_td_error(method, memory, i, m, delta):
    """Keep learner i's TD error δ_i of this step for :func:`learn_weights` (hedge only)."""
    record_td_error_in(ALL_WEIGHTS, method, memory, i, m, delta)


@kernel(inline='always')
def learn_weights(method, params, weights, memory, m):
    """After every learner updated: Hedge's exponential-weights step (:func:`hedge_learn`); a no-op otherwise."""
    learn_weights_in(ALL_WEIGHTS, method, params, weights, memory, m)


@kernel
def begin_episode_weights(method, params, weights, memory, m):
    """``ucb``, ``esbas``, ``balancing``: choose this episode's leader and give it all the weight (a no-op for
    the other methods; ``staged`` is :func:`staged_weights`)."""
    begin_weights_in(ALL_WEIGHTS, method, params, weights, memory, m)


@kernel
def end_episode_weights(method, params, weights, memory, episode_return, m):
    """The performance method's per-episode credit; ucb's, esbas' and balancing's record of the leader's
    return (balancing: then its test); the return methods' estimates and weights (module docstring).
    A no-op for the other methods."""
    end_weights_in(ALL_WEIGHTS, method, params, weights, memory, episode_return, m)
