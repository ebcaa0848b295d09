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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from amrls.utils.jit import kernel

FIXED = 0
ACCUMULATIVE = 1
HILL_CLIMBER = 2
PERFORMANCE = 3
STAGED = 4
REWARD_CREDIT = 5
HEDGE = 6
UCB = 7


@dataclass(frozen=True)
class WeightMethodInfo:
    """One weight method: its kernel code, a one-line meaning, the :class:`WeightSpec` settings it reads,
    and whether a lone learner's weight can never fall below where it started (so that a lone voter
    with a positive initial weight keeps deciding a weighted vote)."""

    code: int
    description: str
    params: tuple[str, ...]
    lone_weight_never_falls: bool


DEFAULT_WEIGHT_METHOD = "hedge"  # chosen from the league (amrls.ensemble.DEFAULT_RULE says where)

WEIGHT_METHODS: dict[str, WeightMethodInfo] = {
    "fixed": WeightMethodInfo(FIXED, "the initial weights, never changed (all 1: the unweighted rules)", ("initial",),
                             True),
    "accumulative": WeightMethodInfo(ACCUMULATIVE, "w_i += 1 when learner i is selected, §3.4.2", ("initial",), True),
    # With one learner the penalty δ/(m − 1) is 0: its weight only grows.
    "hill_climber": WeightMethodInfo(HILL_CLIMBER, "w_i += δ when selected, −= δ/(m − 1) otherwise, §3.4.2",
                                     ("delta", "initial"), True),
    "performance": WeightMethodInfo(PERFORMANCE, "per-episode credit from the return to the learners that agreed, "
                                    "§3.4.2", ("eta", "baseline_rate", "min_weight", "initial"), False),
    "staged": WeightMethodInfo(STAGED, "weights set by episode from a table of stages, §5.1.2", ("initial", "stages"),
                               False),
    "reward_credit": WeightMethodInfo(REWARD_CREDIT, "discounted mean reward of the steps a learner agreed on, "
                                      "min-max scaled, §3.4.2", ("discount", "min_weight"), True),
    "hedge": WeightMethodInfo(HEDGE, "exponential weights over each learner's own TD error (Hedge)",
                              ("hedge_rate", "min_weight", "initial"), True),
    "ucb": WeightMethodInfo(UCB, "UCB1 bandit over episode returns picks the leading learner per episode",
                            ("ucb_c", "ucb_discount"), True),
}

# Columns of the weight parameter array.
W_DELTA, W_ETA, W_BASELINE_RATE, W_MIN, W_DISCOUNT, W_HEDGE_RATE, W_UCB_C, W_UCB_DISCOUNT = range(8)
# Layout of the weight memory (length 3m + 6): the performance method's running
# mean return, episodes seen, this episode's steps and one agreement count per
# learner (the first m + 3 entries, the layout of saves made before the methods below existed); then
# two blocks of m (reward_credit: S_i and N_i; hedge: |δ_i| in the first; ucb:
# the return sum and count of the episodes each led) and three scalars (ucb:
# the leader, the lowest and highest return seen).
M_MEAN_RETURN, M_EPISODES, M_STEPS, M_AGREE = range(4)


def memory_size(m: int) -> int:
    """Length of the per-run weight memory for ``m`` learners."""
    return M_AGREE + 3 * m + 3


@kernel(inline='always')
def update_weights(method, params, weights, votes, action, reward, memory, m):
    """One step of weight learning after the ensemble executed ``action`` and earned ``reward``.

    ``memory`` (see :func:`memory_size`) collects the performance method's
    per-episode agreement counts; :func:`end_episode_weights` spends them.
    """
    if method == ACCUMULATIVE:
        for i in range(m):
            if votes[i] == action:
                weights[i] += 1.0
    elif method == HILL_CLIMBER:
        delta = params[W_DELTA]
        penalty = delta / (m - 1) if m > 1 else 0.0
        for i in range(m):
            if votes[i] == action:
                weights[i] += delta
            else:
                weights[i] = max(0.0, weights[i] - penalty)
    elif method == PERFORMANCE:
        memory[M_STEPS] += 1.0
        for i in range(m):
            if votes[i] == action:
                memory[M_AGREE + i] += 1.0
    elif method == REWARD_CREDIT:
        reward_credit(params, weights, votes, action, reward, memory, m)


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
    lo = math.inf
    hi = -math.inf
    for i in range(m):
        agree = votes[i] == action
        memory[s0 + i] = beta * memory[s0 + i] + (reward if agree else 0.0)
        memory[n0 + i] = beta * memory[n0 + i] + (1.0 if agree else 0.0)
        if memory[n0 + i] > 0.0:
            credit = memory[s0 + i] / memory[n0 + i]
            lo = min(lo, credit)
            hi = max(hi, credit)
    for i in range(m):
        if memory[n0 + i] > 0.0 and hi > lo:
            weights[i] = params[W_MIN] + (memory[s0 + i] / memory[n0 + i] - lo) / (hi - lo)
        else:  # no credit yet, or nothing tells the learners apart
            weights[i] = 1.0


@kernel(inline='always')
def record_td_error(method, memory, i, m, delta):
    """Keep learner i's TD error δ_i of this step for :func:`learn_weights` (hedge only; −1 marks a non-finite δ)."""
    if method == HEDGE and m > 1:  # a lone learner's errors are never read (learn_weights)
        memory[M_AGREE + m + i] = abs(delta) if math.isfinite(delta) else -1.0


@kernel(inline='always')
def learn_weights(method, params, weights, memory, m):
    """After every learner updated: Hedge's exponential-weights step on the TD errors :func:`record_td_error` kept.

    ``ℓ_i = |δ_i| / max_j |δ_j|`` (1 for a non-finite δ_i, 0 when every error is 0),
    ``w_i ← max(w_min, w_i exp(−η ℓ_i))``, then rescaled to the weights' total before
    the step (the scale the weighted rules see stays that of the initial weights;
    the floor, about ``w_min`` after the rescaling, lets a learner regain weight).
    A no-op for the other methods, and for a lone learner: rescaled to the total before the step, its
    weight would stay its own (up to the rounding of that rescaling), and it decides alone anyway.
    """
    if method != HEDGE or m == 1:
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


@kernel
def begin_episode_weights(method, params, weights, memory, m):
    """``ucb``: choose this episode's leader by UCB1 (module docstring) and give it all the weight.

    Each learner leads once (in index order), then the largest index
    ``(Ḡ_i − G_min)/(G_max − G_min) + c sqrt(2 ln n / n_i)`` leads (ties: the lower index), the
    mean returns scaled to [0, 1] by the lowest and highest returns seen, as UCB1's
    bound assumes rewards in [0, 1]. A no-op for the other methods.
    """
    if method != UCB:
        return
    g0 = M_AGREE + m
    n0 = M_AGREE + 2 * m
    leader = -1
    episodes = 0.0
    for i in range(m):
        episodes += memory[n0 + i]
        if leader < 0 and memory[n0 + i] == 0.0:
            leader = i
    if leader < 0:
        lo = memory[M_AGREE + 3 * m + 1]
        span = memory[M_AGREE + 3 * m + 2] - lo
        best = -math.inf
        for i in range(m):
            mean = memory[g0 + i] / memory[n0 + i]
            index = ((mean - lo) / span if span > 0.0 else 0.0) + params[W_UCB_C] * math.sqrt(
                2.0 * math.log(episodes) / memory[n0 + i])
            if index > best:
                best = index
                leader = i
    memory[M_AGREE + 3 * m] = leader
    for i in range(m):
        weights[i] = 1.0 if i == leader else 0.0


@kernel
def end_episode_weights(method, params, weights, memory, episode_return, m):
    """The performance method's per-episode credit, ucb's record of the leader's return (module docstring).

    A no-op for the other methods.
    """
    if method == UCB:
        leader = int(memory[M_AGREE + 3 * m])
        first = True
        for i in range(m):
            first = first and memory[M_AGREE + 2 * m + i] == 0.0
            # Discounted UCB (Garivier & Moulines 2011): old episodes fade, as the learners improve.
            memory[M_AGREE + m + i] *= params[W_UCB_DISCOUNT]
            memory[M_AGREE + 2 * m + i] *= params[W_UCB_DISCOUNT]
        memory[M_AGREE + m + leader] += episode_return
        memory[M_AGREE + 2 * m + leader] += 1.0
        lo = M_AGREE + 3 * m + 1
        memory[lo] = episode_return if first else min(memory[lo], episode_return)
        memory[lo + 1] = episode_return if first else max(memory[lo + 1], episode_return)
        return
    if method != PERFORMANCE:
        return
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
        or ``ucb``. Default :data:`DEFAULT_WEIGHT_METHOD` (``hedge``), chosen from the league.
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

    def __post_init__(self) -> None:
        if not isinstance(self.method, str) or self.method not in WEIGHT_METHODS:
            raise ValueError(f"unknown weight method {self.method!r}; choose one of {', '.join(WEIGHT_METHODS)}")
        if not 0 < self.delta < 1:
            raise ValueError(f"hill-climber delta must lie in (0, 1), got {self.delta!r}")
        for name in ("eta", "baseline_rate", "min_weight", "hedge_rate", "ucb_c"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"weights {name} must be a finite number ≥ 0, got {value!r}")
        if not (math.isfinite(self.discount) and 0 <= self.discount <= 1):
            raise ValueError(f"reward-credit discount must lie in [0, 1], got {self.discount!r}")
        if not (math.isfinite(self.ucb_discount) and 0 < self.ucb_discount <= 1):
            raise ValueError(f"ucb_discount must lie in (0, 1], got {self.ucb_discount!r}")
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
                           self.hedge_rate, self.ucb_c, self.ucb_discount])
        return WEIGHT_METHODS[self.method].code, params, initial, starts, stage_weights
