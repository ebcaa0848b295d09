"""The learners of §3.3 as configuration: an algorithm, its step sizes and its traces.

:data:`ALGORITHMS` is the one table of the learning algorithms: each entry
gives the kernel, a short label, a one-line meaning citing the dissertation,
the :class:`LearnerSpec` settings the algorithm reads, the policy that makes
its probability vector by default, its constraints (the range of α, the
trace kinds, a fixed number of actions) and its TD kernel: adding a learner
is its kernel plus one entry here. :class:`LearnerSpec`, the command
line's help and its error messages read it from there (the command line
refuses a setting an algorithm does not read; :class:`LearnerSpec` ignores
it, so that an experiment may give every learner the same β).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np

from amrls.learners import kernels as k
from amrls.exploration.rules import EXPLORATION_KINDS, EXPLORATION_RULES
from amrls.utils.jit import KernelSet

TRACES = {"accumulating": k.ACCUMULATING, "replacing": k.REPLACING}  # Eqs. (2.3) and (2.4)
# Injected faults (LearnerSpec.fault), to measure the fault tolerance the dissertation claims (§3.2).
FAULTS = {"none": k.HEALTHY, "random": k.FAULT_RANDOM, "argmin": k.FAULT_ARGMIN, "frozen": k.FAULT_FROZEN,
          "nan": k.FAULT_NAN}
_TRACE_VERBS = {"accumulating": "accumulates", "replacing": "replaces"}
USE_AGENT_POLICY = -1

# The settings each algorithm reads, in the order of LearnerSpec's fields.
_SETTINGS = ("alpha", "gamma", "lam", "beta", "traces", "policy", "policy_param", "trace_cutoff", "lam_critic")


def _reads(*settings: str, without: tuple[str, ...] = ()) -> tuple[str, ...]:
    return tuple(name for name in _SETTINGS if name in settings and name not in without)


_ONE_STEP = _reads("alpha", "gamma", "policy", "policy_param")
_LAMBDA = _ONE_STEP + ("lam", "traces", "trace_cutoff")  # λ, the trace kind, where the trace list is cut


@dataclass(frozen=True)
class AlgorithmInfo:
    """One learning algorithm of §3.3.

    Attributes
    ----------
    code:
        Its kernel code in :mod:`amrls.learners.kernels`.
    label:
        A short human name; a trailing ``(λ)`` becomes the learner's λ (``SARSA(λ=0.5)``).
    description:
        One line: the algorithm and where the dissertation defines it.
    params:
        The :class:`LearnerSpec` settings the algorithm reads (the others are ignored).
    default_policy:
        ``(exploration rule, parameter)`` that turns its values into its
        probability vector (type 3 of §3.4.1) when the learner sets no policy;
        ``None``: the agent's own exploration rule at its current parameter.
    alpha_max:
        The largest step size α it accepts.
    traces:
        The trace kinds it accepts.
    n_actions:
        The number of actions it needs, or ``None`` for any.
    aliases:
        Other names it is known by (besides ``_``/``-``/space and case variants).
    kernel, reads:
        Its TD kernel (:mod:`amrls.learners.kernels`) and the arguments of
        ``kernels.TD_ARGUMENTS`` it reads: the algorithm's registration in
        ``kernels.LEARNER_KERNELS``.
    base:
        Whether the ensemble's default kernels compile it (the others compile
        when a spec uses one; ``amrls.ensemble.core.kernel_set``).
    """

    code: int
    label: str
    description: str
    params: tuple[str, ...]
    default_policy: tuple[str, float] | None = None
    alpha_max: float = 1.0
    traces: tuple[str, ...] = tuple(TRACES)
    n_actions: int | None = None
    aliases: tuple[str, ...] = ()
    kernel: Callable = field(default=k.linear_td_update, repr=False, compare=False)
    reads: str = field(default=k.TD_ARGUMENTS, repr=False)
    base: bool = True

    @property
    def has_lambda(self) -> bool:
        """Whether λ may be > 0 (the one-step algorithms are the λ = 0 cases of the same kernels)."""
        return "lam" in self.params


ALGORITHMS: dict[str, AlgorithmInfo] = {
    "q": AlgorithmInfo(k.Q_LEARNING, "Q", "Q-learning, Eq. (3.2)", _ONE_STEP, aliases=("qlearning", "q_learning")),
    "sarsa": AlgorithmInfo(k.SARSA, "SARSA", "SARSA, Eq. (3.1)", _ONE_STEP),
    "q_lambda": AlgorithmInfo(k.Q_LEARNING, "Q(λ)", "Watkins Q(λ), Eqs. (3.5)–(3.6)", _reads(*_LAMBDA),
                              aliases=("qlambda", "q(λ)", "q(lambda)")),
    "sarsa_lambda": AlgorithmInfo(k.SARSA, "SARSA(λ)", "SARSA(λ), Eqs. (3.3)–(3.4)", _reads(*_LAMBDA),
                                  aliases=("sarsalambda", "sarsa(λ)", "sarsa(lambda)")),
    # The actor's preferences give its probabilities as a Gibbs softmax (temperature 1).
    "ac_lambda": AlgorithmInfo(k.ACTOR_CRITIC, "AC(λ)", "actor–critic AC(λ), §3.3 (β: the critic's step size)",
                               _reads(*_LAMBDA, "beta"), default_policy=("boltzmann", 1.0),
                               aliases=("ac", "actor_critic", "ac(λ)", "ac(lambda)")),
    # Undiscounted (Eq. 3.8): γ is not read; β is the step size of the average reward ρ.
    "r_learning": AlgorithmInfo(k.R_LEARNING, "R", "R-learning, Eqs. (3.7)–(3.8) (β: the step size of ρ)",
                                _reads(*_LAMBDA, "beta", without=("gamma",)), aliases=("r", "rlearning"), base=False),
    # Barto, Sutton & Anderson's ASE/ACE: its actor traces are scaled by (1 − λ)/2, so α is unbounded
    # (they use 1000); it accumulates its traces; its values (0, w) are for left and right only.
    "barto_ac": AlgorithmInfo(k.BARTO_AC, "Barto-AC(λ)", "AC(λ) in the style of Barto et al.'s adaptive critic (ASE/ACE)",
                              _reads(*_LAMBDA, "beta", "lam_critic", without=("traces",)),
                              default_policy=("boltzmann", 1.0), alpha_max=math.inf, traces=("accumulating",),
                              n_actions=k.BARTO_N_ACTIONS, aliases=("barto", "ase_ace", "ase/ace"),
                              kernel=k.barto_ac_update,
                              reads="learner, float_params, W, trace_slot, trace_value, trace_count, pos, features_t, "
                                    "n_active_t, a_t, r_t1, values_t1, terminal, n_actions"),
}
for _info in ALGORITHMS.values():
    k.LEARNER_KERNELS.register(_info.code, kernel=(_info.kernel, _info.reads))
del _info
k.ALL_LEARNERS = KernelSet({"learner": k.LEARNER_KERNELS.codes()}, "every learner")
#: The codes the ensemble's default kernels compile (amrls.ensemble.core.kernel_set).
BASE_LEARNER_CODES = {info.code for info in ALGORITHMS.values() if info.base}
ALGORITHM_ALIASES = {alias: name for name, info in ALGORITHMS.items() for alias in info.aliases}


def resolve_algorithm(name: str) -> str:
    """Canonical name of a learning algorithm (``q``, ``sarsa``, ``q_lambda``, ...)."""
    if not isinstance(name, str):
        raise ValueError(f"a learner algorithm is a name, got {name!r}; choose one of {', '.join(ALGORITHMS)}")
    key = name.strip().lower().replace("-", "_").replace(" ", "_")
    key = ALGORITHM_ALIASES.get(key, key)
    if key not in ALGORITHMS:
        raise ValueError(f"unknown learner {name!r}; choose one of {', '.join(ALGORITHMS)}")
    return key


@dataclass(frozen=True)
class LearnerSpec:
    """One TD learner of §3.3.

    Attributes
    ----------
    algorithm:
        A name in :data:`ALGORITHMS` (or one of its aliases): ``q``, ``sarsa``,
        ``q_lambda``, ``sarsa_lambda``, ``ac_lambda``, ``r_learning`` or ``barto_ac``.
    alpha:
        Step size α of the Q-values; for ``ac_lambda`` and ``barto_ac`` the actor's
        step size. It lies in [0, 1], except for ``barto_ac``, whose actor traces are
        scaled by (1 − λ)/2 and whose α is any finite number ≥ 0 (Barto et al.: 1000).
    gamma:
        Discount γ. R-learning is undiscounted (Eq. 3.8) and ignores it.
    lam:
        Trace factor λ (Eqs. 2.3–2.4); must be 0 for one-step ``q`` and ``sarsa``.
        For ``barto_ac`` the actor's trace decay λ_w (its traces decay by λ, not γλ).
    beta:
        The critic's step size for ``ac_lambda`` and ``barto_ac``; the step size of
        the average reward ρ for ``r_learning`` (Eq. 3.8). Unused otherwise.
    traces:
        ``accumulating`` (Eq. 2.3) or ``replacing`` (Eq. 2.4); ``barto_ac``
        accumulates, as Barto et al. do.
    policy, policy_param:
        How the learner turns its values into the probability vector of the
        third information type (§3.4.1): an exploration rule and its ε, T or
        P_best. ``None`` means the agent's own exploration rule and current
        parameter — except for the algorithms with a ``default_policy`` in
        :data:`ALGORITHMS` (``ac_lambda`` and ``barto_ac``, whose actors are
        Gibbs softmaxes of their preferences, temperature 1).
    trace_cutoff:
        Traces below this are dropped, which bounds the list of live traces
        (``amrls.learners.kernels``).
        (``barto_ac``'s actor traces are signed: those with ``|e|`` below it.)
    lam_critic:
        ``barto_ac`` only: the critic's trace decay λ_v (Barto et al.: 0.8);
        ``None`` means the same as ``lam``.
    fault:
        An injected fault, for measuring fault tolerance (§3.2, "the failure of
        one algorithm does not crash the whole system"): ``none`` (default);
        ``random``: the values it reports to the ensemble are drawn afresh,
        uniform on [0, 1), at every step (a random voter); ``argmin``: it reports
        its values negated, so it recommends its worst action with its own
        confidence (it still learns from its true values); ``frozen``: it never
        learns (α = β = 0; its values stay 0, no preference, and its TD error
        is still measured); ``nan``: its weights are NaN from the start.

    ``barto_ac`` is Barto, Sutton & Anderson's (1983) ASE/ACE as in ``pole.c``
    (see ``amrls.learners.kernels.barto_ac_update``): it needs exactly two
    actions (0 = left, 1 = right; checked by ``amrls.ensemble.allocate_state``).
    Its action values are ``(0, w)`` and its default policy is Boltzmann with
    T = 1, i.e. P(right) = σ(w); to act on that stochastic policy as the ASE
    does, use a probability rule (``wap``) with exploration kind
    ``proportional``.
    """

    algorithm: str
    alpha: float = 0.1
    gamma: float = 0.95
    lam: float = 0.0
    beta: float = 0.1
    traces: str = "accumulating"
    policy: str | None = None
    policy_param: float | None = None
    trace_cutoff: float = 1e-4
    lam_critic: float | None = None
    fault: str = "none"

    def __post_init__(self) -> None:
        object.__setattr__(self, "algorithm", resolve_algorithm(self.algorithm))
        if self.fault not in FAULTS:
            raise ValueError(f"unknown learner fault {self.fault!r}; choose one of {', '.join(FAULTS)}")
        info = ALGORITHMS[self.algorithm]
        checks = [("alpha", 0, info.alpha_max), ("gamma", 0, 1), ("lam", 0, 1), ("beta", 0, 1)]
        if self.lam_critic is not None:
            if "lam_critic" not in info.params:
                owners = [name for name, other in ALGORITHMS.items() if "lam_critic" in other.params]
                raise ValueError(f"{self.algorithm}: lam_critic (a separate critic λ) belongs to {', '.join(owners)} only")
            checks.append(("lam_critic", 0, 1))
        for name, low, high in checks:
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or not low <= value <= high:
                raise ValueError(f"{self.algorithm}: {name} must lie in [{low:g}, {high:g}], got {value!r}")
        if self.lam > 0 and not info.has_lambda:
            raise ValueError(f"{self.algorithm} is one-step (λ = 0); use {self.algorithm}_lambda for λ = {self.lam}")
        if self.traces not in TRACES:
            raise ValueError(f"unknown trace kind {self.traces!r}; choose one of {', '.join(TRACES)}")
        if self.traces not in info.traces:
            raise ValueError(f"{self.algorithm} {' or '.join(_TRACE_VERBS[t] for t in info.traces)} its traces; "
                             f"{self.traces} traces are not defined for it")
        if self.policy is not None and self.policy not in EXPLORATION_RULES:
            raise ValueError(f"unknown learner policy {self.policy!r}; choose one of {', '.join(EXPLORATION_RULES)}")
        if self.policy is not None and not EXPLORATION_RULES[self.policy].learner_policy:
            policies = [name for name, rule in EXPLORATION_RULES.items() if rule.learner_policy]
            raise ValueError(f"{self.policy!r} samples from aggregated scores; it is not a learner policy "
                             f"over values (choose {', '.join(policies)})")
        if self.policy_param is not None and (not math.isfinite(self.policy_param) or self.policy_param < 0):
            raise ValueError(f"policy_param must be a finite number ≥ 0, got {self.policy_param!r}")
        if not 0 < self.trace_cutoff < 1:
            raise ValueError(f"trace_cutoff must lie in (0, 1), got {self.trace_cutoff!r}")

    @property
    def label(self) -> str:
        """A short human name, e.g. ``SARSA(λ=0.5)``."""
        base = ALGORITHMS[self.algorithm].label
        return f"{base[:-1]}={self.lam:g})" if base.endswith("(λ)") else base

    def param_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """The integer and float parameter rows the kernels read (see ``kernels.I_*`` / ``P_*``)."""
        info = ALGORITHMS[self.algorithm]
        ints = np.zeros(k.N_INT_PARAMS, dtype=np.int64)
        floats = np.zeros(k.N_FLOAT_PARAMS, dtype=np.float64)
        ints[k.I_ALGORITHM] = info.code
        ints[k.I_TRACE] = TRACES[self.traces]
        policy, param = self.policy, self.policy_param
        if policy is None and info.default_policy is not None:
            policy, default_param = info.default_policy
            param = default_param if param is None else param
        ints[k.I_POLICY] = USE_AGENT_POLICY if policy is None else EXPLORATION_KINDS[policy]
        floats[k.P_POLICY_PARAM] = USE_AGENT_POLICY if param is None else param
        ints[k.I_FAULT] = FAULTS[self.fault]
        frozen = self.fault == "frozen"  # no step: the values stay where they started
        floats[k.P_ALPHA] = 0.0 if frozen else self.alpha
        floats[k.P_BETA] = 0.0 if frozen else self.beta
        floats[k.P_GAMMA] = self.gamma
        floats[k.P_LAMBDA] = self.lam
        floats[k.P_CUTOFF] = self.trace_cutoff
        floats[k.P_LAMBDA_CRITIC] = self.lam if self.lam_critic is None else self.lam_critic
        return ints, floats

    def to_dict(self) -> dict:
        data = asdict(self)
        if data["lam_critic"] is None:
            del data["lam_critic"]  # the learners without a separate critic λ keep their old description
        if data["fault"] == "none":
            del data["fault"]  # likewise a healthy learner
        return data
