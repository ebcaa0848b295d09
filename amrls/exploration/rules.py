"""Exploration rules of §2.1.6 as compiled pure functions, and their decay schedules.

Every rule maps a vector of action scores (Q-values, aggregated votes, ...) to a
probability vector, and can sample from it directly without building the
vector. Ties among maximal scores are split evenly, i.e. the greedy action is
drawn uniformly among the maximisers.

* ε-greedy: with probability ε a uniform action, otherwise the greedy one.
* Boltzmann, Eq. (2.5): P(a) ∝ exp(Q(a) / T).
* semi-uniform, Eq. (2.6): P_best + (1 − P_best)/n on the greedy action,
  (1 − P_best)/n elsewhere.
* proportional: P(a) ∝ max(score(a), 0) (uniform when no score is positive);
  it has no parameter. Applied to the scores of a probability rule (``wap``,
  ``ap``) it samples from the ensemble's averaged probability vector — for one
  learner, from that learner's own stochastic policy (Barto et al.'s ASE).

:data:`EXPLORATION_RULES` and :data:`SCHEDULES` name the rules and schedules
and say what their parameters are; the kernels know them by integer code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from amrls.utils.jit import kernel

from amrls.utils.rng import randint, uniform

EPSILON_GREEDY = 0
BOLTZMANN = 1
SEMI_UNIFORM = 2
PROPORTIONAL = 3


@dataclass(frozen=True)
class ExplorationInfo:
    """One exploration rule: its kernel code, what its parameter is, and how the parameter is bounded.

    ``parameter`` names what ``ExplorationSpec.start``/``end`` set ("" when the
    rule has none); ``temperature`` marks Boltzmann's T, which must stay > 0
    and has no upper bound (the other rules' parameters, and the unused ones of
    ``proportional``, lie in [0, 1]); ``grows`` marks a parameter that a
    decaying schedule raises (P_best: exploitation grows); ``learner_policy``
    whether the rule can be a learner's own policy over its values (the
    probability vector of type 3, §3.4.1).
    """

    code: int
    parameter: str
    description: str
    temperature: bool = False
    grows: bool = False
    learner_policy: bool = True


EXPLORATION_RULES: dict[str, ExplorationInfo] = {
    "epsilon_greedy": ExplorationInfo(EPSILON_GREEDY, "ε", "ε-greedy: a uniform action with probability ε, §2.1.6"),
    "boltzmann": ExplorationInfo(BOLTZMANN, "temperature", "Boltzmann: P(a) ∝ exp(Q(a)/T), Eq. (2.5)",
                                 temperature=True),
    "semi_uniform": ExplorationInfo(SEMI_UNIFORM, "P_best", "semi-uniform: P_best more on the greedy action, Eq. (2.6)",
                                    grows=True),
    "proportional": ExplorationInfo(PROPORTIONAL, "", "P(a) ∝ max(score, 0): samples a probability rule's "
                                    "aggregated vector (no parameter)", learner_policy=False),
}
EXPLORATION_KINDS = {name: info.code for name, info in EXPLORATION_RULES.items()}  # name -> kernel code

CONSTANT = 0
EXPONENTIAL = 1
LINEAR = 2


@dataclass(frozen=True)
class ScheduleInfo:
    """One decay schedule of the exploration parameter: its code, its formula, whether it changes the
    parameter at all, and the largest ``rate`` it accepts."""

    code: int
    formula: str
    decays: bool = True
    max_rate: float = math.inf


SCHEDULES: dict[str, ScheduleInfo] = {
    "constant": ScheduleInfo(CONSTANT, "start", decays=False),
    "exponential": ScheduleInfo(EXPONENTIAL, "max(end, start·rate^episode)", max_rate=1.0),
    "linear": ScheduleInfo(LINEAR, "max(end, start − rate·episode)"),
}
SCHEDULE_KINDS = {name: info.code for name, info in SCHEDULES.items()}  # name -> kernel code

# Scores within this distance of the maximum count as tied. Q-values built from
# the same updates in a different order can differ in the last bits; such
# differences must not decide a vote.
TIE_TOLERANCE = 1e-12


@kernel(inline='always')
def _n_maximisers(values, n):
    """``(best, count, first)``: the maximum of ``values[:n]``, how many tie with it, and the first of those."""
    best = values[0]
    for a in range(1, n):
        if values[a] > best:
            best = values[a]
    count = 0
    first = 0
    for a in range(n):
        if values[a] >= best - TIE_TOLERANCE:
            if count == 0:
                first = a
            count += 1
    return best, count, first


@kernel(inline='always')
def argmax_random(values, n, rng):
    """Index of the largest of ``values[:n]``, ties broken uniformly at random (one draw, only on a tie)."""
    best, n_best, first = _n_maximisers(values, n)
    if n_best == 1:
        return first
    pick = randint(rng, n_best)
    for a in range(first, n):
        if values[a] >= best - TIE_TOLERANCE:
            if pick == 0:
                return a
            pick -= 1
    return n - 1


@kernel
def action_probabilities(kind, param, values, n, out):
    """Write into ``out[:n]`` the probabilities rule ``kind`` with parameter ``param`` gives ``values[:n]``.

    ``param`` is ε for ε-greedy, the temperature T for Boltzmann (Eq. 2.5) and
    P_best for semi-uniform (Eq. 2.6); proportional ignores it.
    """
    if kind == BOLTZMANN:
        best = values[0]
        for a in range(1, n):
            if values[a] > best:
                best = values[a]
        total = 0.0
        for a in range(n):
            # Subtracting the maximum keeps exp() finite for any temperature.
            out[a] = math.exp((values[a] - best) / param)
            total += out[a]
        for a in range(n):
            out[a] /= total
        return
    if kind == PROPORTIONAL:
        total = 0.0
        for a in range(n):
            out[a] = values[a] if values[a] > 0.0 else 0.0
            total += out[a]
        for a in range(n):
            out[a] = out[a] / total if total > 0.0 else 1.0 / n
        return
    best, n_best, _ = _n_maximisers(values, n)
    if kind == EPSILON_GREEDY:
        greedy_mass, spread = 1.0 - param, param / n
    elif kind == SEMI_UNIFORM:  # Eq. (2.6)
        greedy_mass, spread = param, (1.0 - param) / n
    else:  # ExplorationSpec and LearnerSpec refuse any other code when they are made
        raise ValueError("amrls: unknown exploration code (not one of EXPLORATION_RULES)")
    for a in range(n):
        out[a] = spread
        if values[a] >= best - TIE_TOLERANCE:
            out[a] += greedy_mass / n_best


@kernel(inline='always')
def sample_action(kind, param, values, n, rng, scratch):
    """Draw an action from rule ``kind`` on ``values[:n]``; ``scratch`` is a work vector of length ≥ n."""
    if kind == EPSILON_GREEDY:
        if param > 0.0 and uniform(rng) < param:
            return randint(rng, n)
        return argmax_random(values, n, rng)
    action_probabilities(kind, param, values, n, scratch)
    u = uniform(rng)
    cumulative = 0.0
    for a in range(n - 1):
        cumulative += scratch[a]
        if u < cumulative:
            return a
    return n - 1


@kernel
def schedule_value(schedule, start, end, rate, episode):
    """Value of a decaying parameter (ε, T or 1 − P_best) at ``episode`` (0-based).

    constant: ``start``; exponential: ``max(end, start·rate^episode)``;
    linear: ``max(end, start − rate·episode)``.
    """
    if schedule == CONSTANT:
        return start
    if schedule == EXPONENTIAL:
        return max(end, start * rate**episode)
    if schedule == LINEAR:
        return max(end, start - rate * episode)
    raise ValueError("amrls: unknown exploration schedule code (not one of SCHEDULES)")


@kernel
def exploration_parameter(explore, episode):
    """The parameter of an exploration array ``[kind, schedule, start, end, rate]`` at ``episode``.

    For semi-uniform, P_best grows towards ``end``: the schedule decays the
    exploring share 1 − P_best.
    """
    kind, schedule = int(explore[0]), int(explore[1])
    start, end, rate = explore[2], explore[3], explore[4]
    if kind == SEMI_UNIFORM:
        return 1.0 - schedule_value(schedule, 1.0 - start, 1.0 - end, rate, episode)
    return schedule_value(schedule, start, end, rate, episode)


@dataclass(frozen=True)
class ExplorationSpec:
    """How the agent turns aggregated scores into the executed action (§2.1.6).

    Attributes
    ----------
    kind:
        A name in :data:`EXPLORATION_RULES`: ``"epsilon_greedy"``, ``"boltzmann"``
        (Eq. 2.5), ``"semi_uniform"`` (Eq. 2.6) or ``"proportional"`` (P(a) ∝
        score, no parameter: with a probability rule, sample from the
        aggregated probability vector).
    start:
        ε, the temperature T, or P_best at the first episode.
    end:
        The bound the schedule decays towards (a floor for ε and T; for
        semi-uniform a ceiling on P_best, since exploitation grows).
    rate:
        Per-episode factor (exponential) or decrement (linear).
    schedule:
        A name in :data:`SCHEDULES`: ``"constant"``, ``"exponential"`` or ``"linear"``.
    """

    kind: str = "epsilon_greedy"
    start: float = 0.1
    end: float = 0.0
    rate: float = 1.0
    schedule: str = "constant"

    def __post_init__(self) -> None:
        if self.kind not in EXPLORATION_RULES:
            raise ValueError(f"unknown exploration {self.kind!r}; choose one of {', '.join(EXPLORATION_RULES)}")
        if self.schedule not in SCHEDULES:
            raise ValueError(f"unknown schedule {self.schedule!r}; choose one of {', '.join(SCHEDULES)}")
        for name in ("start", "end", "rate"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"exploration {name} must be a finite number ≥ 0, got {value!r}")
        rule, schedule = EXPLORATION_RULES[self.kind], SCHEDULES[self.schedule]
        if rule.temperature and (self.start <= 0 or (schedule.decays and self.end <= 0)):
            raise ValueError(f"a {self.kind} {rule.parameter} must stay > 0: give start > 0 and end > 0")
        if not rule.temperature and max(self.start, self.end) > 1:
            raise ValueError(f"{self.kind} parameters are probabilities: start and end must lie in [0, 1]")
        if schedule.decays:
            # ε and T decay towards ``end``; P_best grows towards it.
            if rule.grows and self.end < self.start:
                raise ValueError(f"a decaying {self.kind} schedule raises {rule.parameter} from start to end: "
                                 f"give end ≥ start (got start={self.start}, end={self.end})")
            if not rule.grows and self.end > self.start:
                raise ValueError(f"a decaying {self.kind} schedule lowers its parameter from start to end: "
                                 f"give end ≤ start (got start={self.start}, end={self.end})")
        if self.rate > schedule.max_rate:
            raise ValueError(f"an {self.schedule} schedule needs 0 ≤ rate ≤ {schedule.max_rate:g}")

    def as_array(self) -> np.ndarray:
        """``[kind, schedule, start, end, rate]`` as float64, the form the compiled loops take."""
        return np.array(
            [EXPLORATION_KINDS[self.kind], SCHEDULE_KINDS[self.schedule], self.start, self.end, self.rate],
            dtype=np.float64,
        )

    def value_at(self, episode: int) -> float:
        """The exploration parameter in effect at ``episode``."""
        return exploration_parameter(self.as_array(), episode)
