"""The learners of §3.3 as configuration: a name, its step sizes and its traces."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from amrls.learners import kernels as k
from amrls.exploration.rules import EXPLORATION_KINDS

# name -> (kernel, whether λ may be > 0, description)
ALGORITHMS: dict[str, tuple[int, bool, str]] = {
    "q": (k.Q_LEARNING, False, "Q-learning, Eq. (3.2)"),
    "sarsa": (k.SARSA, False, "SARSA, Eq. (3.1)"),
    "q_lambda": (k.Q_LEARNING, True, "Watkins Q(λ), Eqs. (3.5)–(3.6)"),
    "sarsa_lambda": (k.SARSA, True, "SARSA(λ), Eqs. (3.3)–(3.4)"),
    "ac_lambda": (k.ACTOR_CRITIC, True, "actor–critic AC(λ), §3.3"),
    "r_learning": (k.R_LEARNING, True, "R-learning, Eqs. (3.7)–(3.8)"),
    "barto_ac": (k.BARTO_AC, True, "AC(λ) in the style of Barto et al.'s adaptive critic (ASE/ACE), two actions"),
}
ALGORITHM_ALIASES = {
    "qlearning": "q",
    "q_learning": "q",
    "qlambda": "q_lambda",
    "q(λ)": "q_lambda",
    "q(lambda)": "q_lambda",
    "sarsalambda": "sarsa_lambda",
    "sarsa(λ)": "sarsa_lambda",
    "sarsa(lambda)": "sarsa_lambda",
    "ac": "ac_lambda",
    "actor_critic": "ac_lambda",
    "ac(λ)": "ac_lambda",
    "ac(lambda)": "ac_lambda",
    "r": "r_learning",
    "rlearning": "r_learning",
    "barto": "barto_ac",
    "ase_ace": "barto_ac",
    "ase/ace": "barto_ac",
}
TRACES = {"accumulating": k.ACCUMULATING, "replacing": k.REPLACING}
USE_AGENT_POLICY = -1


def resolve_algorithm(name: str) -> str:
    """Canonical name of a learning algorithm (``q``, ``sarsa``, ``q_lambda``, ...)."""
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
        ``q``, ``sarsa``, ``q_lambda``, ``sarsa_lambda``, ``ac_lambda``, ``r_learning`` or ``barto_ac``.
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
        parameter — except for ``ac_lambda`` and ``barto_ac``, whose actors are
        Gibbs softmaxes of their preferences (temperature 1) unless told otherwise.
    trace_cutoff:
        Traces below this are dropped; it bounds the live list (DESIGN.md).
        (``barto_ac``'s actor traces are signed: those with ``|e|`` below it.)
    lam_critic:
        ``barto_ac`` only: the critic's trace decay λ_v (Barto et al.: 0.8);
        ``None`` means the same as ``lam``.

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

    def __post_init__(self) -> None:
        object.__setattr__(self, "algorithm", resolve_algorithm(self.algorithm))
        _, has_lambda, _ = ALGORITHMS[self.algorithm]
        barto = self.algorithm == "barto_ac"
        checks = [("alpha", 0, math.inf if barto else 1), ("gamma", 0, 1), ("lam", 0, 1), ("beta", 0, 1)]
        if self.lam_critic is not None:
            if not barto:
                raise ValueError(f"{self.algorithm}: lam_critic (a separate critic λ) belongs to barto_ac only")
            checks.append(("lam_critic", 0, 1))
        for name, low, high in checks:
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or not low <= value <= high:
                raise ValueError(f"{self.algorithm}: {name} must lie in [{low}, {high}], got {value!r}")
        if self.lam > 0 and not has_lambda:
            raise ValueError(f"{self.algorithm} is one-step (λ = 0); use {self.algorithm}_lambda for λ = {self.lam}")
        if self.traces not in TRACES:
            raise ValueError(f"unknown trace kind {self.traces!r}; choose accumulating or replacing")
        if barto and self.traces != "accumulating":
            raise ValueError("barto_ac accumulates its traces (Barto et al.); replacing traces are not defined for it")
        if self.policy is not None and self.policy not in EXPLORATION_KINDS:
            raise ValueError(f"unknown learner policy {self.policy!r}; choose one of {', '.join(EXPLORATION_KINDS)}")
        if self.policy == "proportional":
            raise ValueError("'proportional' samples from aggregated probabilities; it is not a learner policy "
                             "over values (choose epsilon_greedy, boltzmann or semi_uniform)")
        if self.policy_param is not None and (not math.isfinite(self.policy_param) or self.policy_param < 0):
            raise ValueError(f"policy_param must be a finite number ≥ 0, got {self.policy_param!r}")
        if not 0 < self.trace_cutoff < 1:
            raise ValueError(f"trace_cutoff must lie in (0, 1), got {self.trace_cutoff!r}")

    @property
    def label(self) -> str:
        """A short human name, e.g. ``SARSA(λ=0.5)``."""
        names = {"q": "Q", "sarsa": "SARSA", "q_lambda": "Q(λ)", "sarsa_lambda": "SARSA(λ)",
                 "ac_lambda": "AC(λ)", "r_learning": "R", "barto_ac": "Barto-AC(λ)"}
        base = names[self.algorithm]
        return f"{base[:-1]}={self.lam:g})" if base.endswith("(λ)") else base

    def param_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """The integer and float parameter rows the kernels read (see ``kernels.I_*`` / ``P_*``)."""
        ints = np.zeros(k.N_INT_PARAMS, dtype=np.int64)
        floats = np.zeros(k.N_FLOAT_PARAMS, dtype=np.float64)
        ints[k.I_ALGORITHM] = ALGORITHMS[self.algorithm][0]
        ints[k.I_TRACE] = TRACES[self.traces]
        policy, param = self.policy, self.policy_param
        if self.algorithm in ("ac_lambda", "barto_ac") and policy is None:
            policy, param = "boltzmann", 1.0 if param is None else param
        ints[k.I_POLICY] = USE_AGENT_POLICY if policy is None else EXPLORATION_KINDS[policy]
        floats[k.P_POLICY_PARAM] = USE_AGENT_POLICY if param is None else param
        floats[k.P_ALPHA] = self.alpha
        floats[k.P_BETA] = self.beta
        floats[k.P_GAMMA] = self.gamma
        floats[k.P_LAMBDA] = self.lam
        floats[k.P_CUTOFF] = self.trace_cutoff
        floats[k.P_LAMBDA_CRITIC] = self.lam if self.lam_critic is None else self.lam_critic
        return ints, floats

    def to_dict(self) -> dict:
        data = asdict(self)
        if data["lam_critic"] is None:
            del data["lam_critic"]  # the learners without a separate critic λ keep their old description
        return data
