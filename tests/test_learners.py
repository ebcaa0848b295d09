"""Hand-computed checks of the TD kernels of §3.3 (``amrls.learners.kernels.td_update``).

Every expected number below is worked out by hand in the comments. The
numbers are chosen as binary fractions (halves, quarters, ...) so the
comparisons are exact up to rounding.

Conventions: tabular problems use one active feature per state (feature index
= state index); ``W[a, f]`` is the weight of action ``a`` on feature ``f`` and
row ``n_actions`` is the critic V of the actor–critic.

The arrays passed to the kernel use the dtypes ``amrls.ensemble.allocate_state``
uses (uint32 trace slots, int32 ``pos``, int64 features, float64 values), one fixed
combination so numba compiles ``td_update`` only once.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from amrls.learners import kernels as k
from amrls.learners.spec import LearnerSpec


class Learner:
    """One learner's arrays, as ``allocate_state`` lays them out for ``m = 1``."""

    def __init__(self, spec: LearnerSpec, n_actions: int = 2, n_features: int = 2, capacity: int = 64):
        self.ints, self.floats = spec.param_rows()
        self.n_actions = n_actions
        rows = n_actions + 1
        self.W = np.zeros((rows, n_features))
        self.rho = np.zeros(1)
        self.trace_slot = np.zeros(capacity, dtype=np.uint32)
        self.trace_value = np.zeros(capacity)
        self.trace_count = np.zeros(1, dtype=np.int64)
        self.pos = np.full((rows, n_features), -1, dtype=np.int32)

    def values(self, features) -> np.ndarray:
        """Q(s, ·) and V(s) (last) for the active features: the row sums of the active columns."""
        return self.W[:, list(features)].sum(axis=1)

    def step(self, features_t, a_t, r, features_t1, a_t1, terminal=False, n_active=None) -> float:
        features_t = np.asarray(features_t, dtype=np.int64)
        # The bootstrap values are taken before this update, as the kernel expects.
        values_t1 = np.zeros(self.n_actions + 1) if terminal else self.values(features_t1)
        return k.td_update(
            0, self.ints, self.floats, self.W, self.rho, self.trace_slot, self.trace_value,
            self.trace_count, self.pos, features_t, len(features_t) if n_active is None else int(n_active),
            int(a_t), float(r), values_t1, int(a_t1), bool(terminal), self.n_actions,
        )

    def traces(self) -> dict[tuple[int, int], float]:
        """The live traces as ``{(row, feature): value}``; also checks that ``pos`` mirrors the list."""
        n = int(self.trace_count[0])
        live = {}
        for j in range(n):
            key = divmod(int(self.trace_slot[j]), self.W.shape[1])  # slot = row · n_features + feature
            assert key not in live, f"pair {key} stored twice"
            assert self.pos[key] == j, f"pos{key} = {self.pos[key]}, expected slot {j}"
            live[key] = float(self.trace_value[j])
        # Every pair without a live trace maps to -1.
        mask = np.ones(self.pos.shape, dtype=bool)
        for key in live:
            mask[key] = False
        assert (self.pos[mask] == -1).all(), "pos keeps a slot for a pair that has no trace"
        return live


S0, S1, S2 = [0], [1], [2]  # tabular states: one active feature each


# ---------------------------------------------------------------------------------------------
# One-step Q-learning (Eq. 3.2) and SARSA (Eq. 3.1)
# ---------------------------------------------------------------------------------------------


def _two_state_table(spec):
    agent = Learner(spec)
    # Q(s0, a0) = 1, Q(s0, a1) = 0, Q(s1, a0) = 2, Q(s1, a1) = 4.
    agent.W[0, 0] = 1.0
    agent.W[0, 1] = 2.0
    agent.W[1, 1] = 4.0
    return agent


def test_q_learning_bootstraps_on_the_max_of_the_next_state():
    agent = _two_state_table(LearnerSpec("q", alpha=0.5, gamma=0.9))
    # (s0, a0) -> r = 1 -> s1, next action a0 (not greedy; Q-learning does not care):
    # δ = 1 + 0.9 · max(2, 4) − 1 = 3.6;  Q(s0, a0) = 1 + 0.5 · 3.6 = 2.8.
    delta = agent.step(S0, 0, 1.0, S1, 0)
    assert delta == pytest.approx(3.6)
    assert agent.W[0, 0] == pytest.approx(2.8)
    # Nothing else moved.
    assert agent.W[1, 0] == 0.0 and agent.W[0, 1] == 2.0 and agent.W[1, 1] == 4.0
    assert agent.W[2].tolist() == [0.0, 0.0]


def test_sarsa_bootstraps_on_the_next_action_taken():
    agent = _two_state_table(LearnerSpec("sarsa", alpha=0.5, gamma=0.9))
    # Same transition, a_{t+1} = a0: δ = 1 + 0.9 · Q(s1, a0) − 1 = 1 + 1.8 − 1 = 1.8;
    # Q(s0, a0) = 1 + 0.5 · 1.8 = 1.9.
    delta = agent.step(S0, 0, 1.0, S1, 0)
    assert delta == pytest.approx(1.8)
    assert agent.W[0, 0] == pytest.approx(1.9)
    # With a_{t+1} = a1 instead: δ = 1 + 0.9 · 4 − 1.9 = 2.7;  Q(s0, a0) = 1.9 + 1.35 = 3.25.
    delta = agent.step(S0, 0, 1.0, S1, 1)
    assert delta == pytest.approx(2.7)
    assert agent.W[0, 0] == pytest.approx(3.25)


@pytest.mark.parametrize("algorithm", ["q", "sarsa"])
def test_terminal_transition_does_not_bootstrap(algorithm):
    agent = _two_state_table(LearnerSpec(algorithm, alpha=0.5, gamma=0.9))
    # (s0, a1) -> r = 5 -> terminal: δ = 5 − Q(s0, a1) = 5 − 0 = 5;  Q(s0, a1) = 0 + 0.5 · 5 = 2.5.
    # s1 has large values (4), which must not enter the target.
    delta = agent.step(S0, 1, 5.0, S1, 1, terminal=True)
    assert delta == pytest.approx(5.0)
    assert agent.W[1, 0] == pytest.approx(2.5)
    assert agent.W[0, 0] == 1.0
    assert agent.trace_count[0] == 0


def test_one_step_learners_keep_no_traces():
    # λ = 0: the trace marked in the step decays to 0 < cutoff and is dropped at once.
    agent = _two_state_table(LearnerSpec("sarsa", alpha=0.5, gamma=0.9))
    agent.step(S0, 0, 1.0, S1, 0)
    assert agent.trace_count[0] == 0
    assert agent.traces() == {}
    assert (agent.pos == -1).all()


# ---------------------------------------------------------------------------------------------
# SARSA(λ), Eqs. (3.3)-(3.4), accumulating (Eq. 2.3) and replacing (Eq. 2.4) traces
# ---------------------------------------------------------------------------------------------

# α = 0.5, γ = 0.5, λ = 0.5, so γλ = 0.25. Episode s0 -a0-> s1 -a1-> s0 -a0-> s1 (a1 next).
#
# Step 1: (s0, a0), r = 1, next (s1, a1). δ1 = 1 + 0.5 · 0 − 0 = 1.
#   e(a0, s0) = 1;  W[a0, s0] = 0.5 · 1 · 1 = 0.5;  decay: e(a0, s0) = 0.25.
# Step 2: (s1, a1), r = 0, next (s0, a0). δ2 = 0 + 0.5 · Q(s0, a0) − Q(s1, a1) = 0.5 · 0.5 − 0 = 0.25.
#   e(a1, s1) = 1, e(a0, s0) = 0.25.
#   W[a1, s1] = 0.5 · 0.25 · 1 = 0.125;  W[a0, s0] = 0.5 + 0.5 · 0.25 · 0.25 = 0.53125.
#   decay: e(a0, s0) = 0.0625, e(a1, s1) = 0.25.
# Step 3: (s0, a0) again, r = 2, next (s1, a1). δ3 = 2 + 0.5 · 0.125 − 0.53125 = 1.53125.
#   accumulating: e(a0, s0) = 0.0625 + 1 = 1.0625, e(a1, s1) = 0.25;
#     W[a0, s0] = 0.53125 + 0.5 · 1.53125 · 1.0625 = 0.53125 + 0.8134765625 = 1.3447265625
#     W[a1, s1] = 0.125 + 0.5 · 1.53125 · 0.25 = 0.125 + 0.19140625 = 0.31640625
#     decay: e(a0, s0) = 1.0625 · 0.25 = 0.265625, e(a1, s1) = 0.0625.
#   replacing: e(a0, s0) = 1, e(a1, s1) = 0.25;
#     W[a0, s0] = 0.53125 + 0.5 · 1.53125 · 1 = 1.296875;  W[a1, s1] = 0.31640625
#     decay: e(a0, s0) = 0.25, e(a1, s1) = 0.0625.


def _sarsa_lambda_episode(traces):
    agent = Learner(LearnerSpec("sarsa_lambda", alpha=0.5, gamma=0.5, lam=0.5, traces=traces))
    deltas = []
    deltas.append(agent.step(S0, 0, 1.0, S1, 1))
    after_1 = (agent.W.copy(), agent.traces())
    deltas.append(agent.step(S1, 1, 0.0, S0, 0))
    after_2 = (agent.W.copy(), agent.traces())
    deltas.append(agent.step(S0, 0, 2.0, S1, 1))
    return agent, deltas, after_1, after_2


@pytest.mark.parametrize("traces", ["accumulating", "replacing"])
def test_sarsa_lambda_first_two_steps(traces):
    # Without a revisit both trace kinds agree.
    _, deltas, (w1, e1), (w2, e2) = _sarsa_lambda_episode(traces)
    assert deltas[:2] == pytest.approx([1.0, 0.25])
    assert w1[0, 0] == pytest.approx(0.5)
    assert e1 == pytest.approx({(0, 0): 0.25})
    assert w2[0, 0] == pytest.approx(0.53125)
    assert w2[1, 1] == pytest.approx(0.125)
    assert e2 == pytest.approx({(0, 0): 0.0625, (1, 1): 0.25})


def test_sarsa_lambda_accumulating_traces_on_a_revisit():
    agent, deltas, _, _ = _sarsa_lambda_episode("accumulating")
    assert deltas[2] == pytest.approx(1.53125)
    assert agent.W[0, 0] == pytest.approx(1.3447265625)
    assert agent.W[1, 1] == pytest.approx(0.31640625)
    assert agent.W[1, 0] == 0.0 and agent.W[0, 1] == 0.0
    assert agent.traces() == pytest.approx({(0, 0): 0.265625, (1, 1): 0.0625})


def test_sarsa_lambda_replacing_traces_on_a_revisit():
    agent, deltas, _, _ = _sarsa_lambda_episode("replacing")
    assert deltas[2] == pytest.approx(1.53125)
    assert agent.W[0, 0] == pytest.approx(1.296875)
    assert agent.W[1, 1] == pytest.approx(0.31640625)
    assert agent.traces() == pytest.approx({(0, 0): 0.25, (1, 1): 0.0625})


# ---------------------------------------------------------------------------------------------
# Watkins Q(λ), Eqs. (3.5)-(3.6)
# ---------------------------------------------------------------------------------------------


def _watkins():
    agent = Learner(LearnerSpec("q_lambda", alpha=0.5, gamma=0.5, lam=0.5))
    agent.W[1, 1] = 1.0  # Q(s1, a1) = 1: a1 is greedy in s1, a0 is not.
    return agent


def test_watkins_cuts_traces_after_a_non_greedy_next_action():
    agent = _watkins()
    # (s0, a0), r = 0 -> s1, a_{t+1} = a0 (non-greedy).
    # δ = 0 + 0.5 · max(0, 1) − 0 = 0.5;  W[a0, s0] = 0.5 · 0.5 = 0.25; then every trace is zeroed.
    delta = agent.step(S0, 0, 0.0, S1, 0)
    assert delta == pytest.approx(0.5)
    assert agent.W[0, 0] == pytest.approx(0.25)
    assert agent.trace_count[0] == 0
    assert (agent.pos == -1).all()


def test_watkins_keeps_and_decays_traces_after_a_greedy_next_action():
    agent = _watkins()
    # Same transition with a_{t+1} = a1 (greedy): same update, trace kept and decayed by γλ = 0.25.
    agent.step(S0, 0, 0.0, S1, 1)
    assert agent.W[0, 0] == pytest.approx(0.25)
    assert agent.traces() == pytest.approx({(0, 0): 0.25})
    # Step 2: (s1, a1), r = 0 -> s0, a_{t+1} = a0 (greedy in s0: Q = 0.25 > 0).
    # δ = 0 + 0.5 · 0.25 − 1 = −0.875;  e(a1, s1) = 1, e(a0, s0) = 0.25.
    # W[a1, s1] = 1 + 0.5 · (−0.875) = 0.5625;  W[a0, s0] = 0.25 + 0.5 · (−0.875) · 0.25 = 0.140625.
    # decay: e(a0, s0) = 0.0625, e(a1, s1) = 0.25.
    delta = agent.step(S1, 1, 0.0, S0, 0)
    assert delta == pytest.approx(-0.875)
    assert agent.W[1, 1] == pytest.approx(0.5625)
    assert agent.W[0, 0] == pytest.approx(0.140625)
    assert agent.traces() == pytest.approx({(0, 0): 0.0625, (1, 1): 0.25})


def test_watkins_counts_a_tied_next_action_as_greedy():
    agent = Learner(LearnerSpec("q_lambda", alpha=0.5, gamma=0.5, lam=0.5))
    agent.W[0, 1] = agent.W[1, 1] = 1.0  # both actions tie in s1
    agent.step(S0, 0, 0.0, S1, 0)
    assert agent.trace_count[0] == 1


# ---------------------------------------------------------------------------------------------
# Actor–critic AC(λ)
# ---------------------------------------------------------------------------------------------


def test_actor_critic_moves_critic_with_beta_and_actor_with_alpha():
    agent = Learner(LearnerSpec("ac_lambda", alpha=0.5, beta=0.25, gamma=0.5, lam=0.5))
    critic = 2  # row n_actions
    agent.W[critic, 0] = 1.0  # V(s0) = 1
    agent.W[critic, 1] = 2.0  # V(s1) = 2
    agent.W[0, 1] = agent.W[1, 1] = 10.0  # actor preferences in s1: must not enter δ
    # (s0, a1), r = 3 -> s1: δ = 3 + 0.5 · V(s1) − V(s0) = 3 + 1 − 1 = 3.
    # critic: V(s0) = 1 + β δ = 1 + 0.25 · 3 = 1.75;  actor: p(s0, a1) = 0 + α δ = 0.5 · 3 = 1.5.
    delta = agent.step(S0, 1, 3.0, S1, 0)
    assert delta == pytest.approx(3.0)
    assert agent.W[critic, 0] == pytest.approx(1.75)
    assert agent.W[1, 0] == pytest.approx(1.5)
    assert agent.W[0, 0] == 0.0  # the action not taken keeps its preference
    assert agent.W[critic, 1] == 2.0 and agent.W[0, 1] == 10.0 and agent.W[1, 1] == 10.0
    # Both the actor pair and the critic feature carry a trace, decayed by γλ = 0.25.
    assert agent.traces() == pytest.approx({(1, 0): 0.25, (critic, 0): 0.25})


def test_actor_critic_terminal_uses_zero_next_value():
    agent = Learner(LearnerSpec("ac_lambda", alpha=0.5, beta=0.25, gamma=0.5, lam=0.0))
    agent.W[2, 0] = 1.0
    agent.W[2, 1] = 8.0
    # δ = r − V(s0) = −1 − 1 = −2;  V(s0) = 1 + 0.25 · (−2) = 0.5;  p(s0, a0) = 0.5 · (−2) = −1.
    delta = agent.step(S0, 0, -1.0, S1, 0, terminal=True)
    assert delta == pytest.approx(-2.0)
    assert agent.W[2, 0] == pytest.approx(0.5)
    assert agent.W[0, 0] == pytest.approx(-1.0)
    assert agent.trace_count[0] == 0


# ---------------------------------------------------------------------------------------------
# R-learning, Eqs. (3.7)-(3.8)
# ---------------------------------------------------------------------------------------------


def _r_learner():
    # γ = 0.5 is given on purpose: R-learning is undiscounted and must ignore it.
    agent = Learner(LearnerSpec("r_learning", alpha=0.5, beta=0.5, gamma=0.5))
    agent.rho[0] = 1.0
    agent.W[0, 0] = 1.0  # Q(s0, a0) = 1
    agent.W[1, 0] = 0.5  # Q(s0, a1) = 0.5
    agent.W[0, 1] = 2.0  # Q(s1, a0) = 2, Q(s1, a1) = 0
    return agent


def test_r_learning_updates_rho_when_the_action_is_greedy():
    agent = _r_learner()
    # (s0, a0), r = 3 -> s1. δ = r − ρ + max Q(s1) − Q(s0, a0) = 3 − 1 + 2 − 1 = 3.
    # Q(s0, a0) = 1 + 0.5 · 3 = 2.5, greedy (> 0.5), so
    # ρ = 1 + β [r − ρ + max Q(s1) − max Q_k(s0)] = 1 + 0.5 · (3 − 1 + 2 − 2.5) = 1.75.
    delta = agent.step(S0, 0, 3.0, S1, 1)
    assert delta == pytest.approx(3.0)
    assert agent.W[0, 0] == pytest.approx(2.5)
    assert agent.rho[0] == pytest.approx(1.75)


def test_r_learning_keeps_rho_when_the_action_is_not_greedy():
    agent = _r_learner()
    # (s0, a1), r = 0 -> s1. δ = 0 − 1 + 2 − 0.5 = 0.5;  Q(s0, a1) = 0.5 + 0.25 = 0.75 < Q(s0, a0) = 1.
    delta = agent.step(S0, 1, 0.0, S1, 0)
    assert delta == pytest.approx(0.5)
    assert agent.W[1, 0] == pytest.approx(0.75)
    assert agent.rho[0] == 1.0


def test_r_learning_greedy_is_judged_after_the_update():
    agent = _r_learner()
    # (s0, a1), r = 3: a1 is not greedy before (0.5 < 1) but is after.
    # δ = 3 − 1 + 2 − 0.5 = 3.5;  Q(s0, a1) = 0.5 + 1.75 = 2.25 > 1, so
    # ρ = 1 + 0.5 · (3 − 1 + 2 − 2.25) = 1.875.
    delta = agent.step(S0, 1, 3.0, S1, 0)
    assert delta == pytest.approx(3.5)
    assert agent.W[1, 0] == pytest.approx(2.25)
    assert agent.rho[0] == pytest.approx(1.875)


def test_r_learning_uses_rho_in_delta_and_decays_traces_by_lambda_only():
    agent = Learner(LearnerSpec("r_learning", alpha=0.5, beta=0.5, gamma=0.5, lam=0.5))
    agent.rho[0] = 2.0
    # All Q = 0: δ = 1 − 2 + 0 − 0 = −1;  Q(s0, a0) = −0.5, not greedy (Q(s0, a1) = 0): ρ stays 2.
    # Undiscounted: the trace decays by λ = 0.5, not γλ = 0.25.
    delta = agent.step(S0, 0, 1.0, S1, 0)
    assert delta == pytest.approx(-1.0)
    assert agent.W[0, 0] == pytest.approx(-0.5)
    assert agent.rho[0] == 2.0
    assert agent.traces() == pytest.approx({(0, 0): 0.5})


# ---------------------------------------------------------------------------------------------
# The sparse trace list: cutoff, pos map
# ---------------------------------------------------------------------------------------------


def test_traces_below_cutoff_are_dropped_and_pos_restored():
    # γλ = 0.25, cutoff 0.05, three distinct pairs, zero rewards (δ = 0; only the traces matter).
    agent = Learner(LearnerSpec("sarsa_lambda", gamma=0.5, lam=0.5, trace_cutoff=0.05), n_features=3)
    agent.step(S0, 0, 0.0, S1, 1)
    assert agent.traces() == pytest.approx({(0, 0): 0.25})
    agent.step(S1, 1, 0.0, S2, 0)
    assert agent.traces() == pytest.approx({(0, 0): 0.0625, (1, 1): 0.25})
    # Step 3: (a0, s0) decays to 0.015625 < 0.05 and is dropped; it sat in slot 0, so the
    # last entry is moved into its place and pos must follow (checked by traces()).
    agent.step(S2, 0, 0.0, S0, 0)
    assert agent.trace_count[0] == 2
    assert agent.traces() == pytest.approx({(1, 1): 0.0625, (0, 2): 0.25})
    assert agent.pos[0, 0] == -1


def test_terminal_clears_every_trace():
    agent = Learner(LearnerSpec("sarsa_lambda", gamma=0.9, lam=0.9))
    agent.step(S0, 0, 0.0, S1, 1)
    agent.step(S1, 1, 0.0, S0, 0)
    assert agent.trace_count[0] == 2
    agent.step(S0, 0, 1.0, S1, 0, terminal=True)
    assert agent.trace_count[0] == 0
    assert (agent.pos == -1).all()


def test_clear_traces_forgets_the_list():
    agent = Learner(LearnerSpec("sarsa_lambda", gamma=0.9, lam=0.9))
    agent.step(S0, 0, 0.0, S1, 1)
    assert agent.trace_count[0] == 1
    k.clear_traces(agent.trace_slot, agent.trace_count, agent.pos, 0)
    assert agent.trace_count[0] == 0
    assert (agent.pos == -1).all()


# ---------------------------------------------------------------------------------------------
# Linear features (Eq. 2.9 with binary features)
# ---------------------------------------------------------------------------------------------


def test_linear_features_sum_weights_and_each_gets_alpha_delta():
    agent = Learner(LearnerSpec("q", alpha=0.5, gamma=0.5), n_features=4)
    s, s_next = [0, 2], [1, 3]
    agent.W[0, 0], agent.W[0, 2] = 0.5, 0.25  # Q(s, a0) = 0.75
    agent.W[0, 1], agent.W[0, 3] = 1.0, 1.0  # Q(s', a0) = 2
    agent.W[1, 1] = 0.5  # Q(s', a1) = 0.5
    # δ = 1 + 0.5 · max(2, 0.5) − 0.75 = 1.25; each active weight of (s, a0) gets α δ = 0.625:
    # W[a0, 0] = 1.125, W[a0, 2] = 0.875, so Q(s, a0) = 2.0.
    delta = agent.step(s, 0, 1.0, s_next, 0)
    assert delta == pytest.approx(1.25)
    assert agent.W[0, 0] == pytest.approx(1.125)
    assert agent.W[0, 2] == pytest.approx(0.875)
    assert agent.values(s)[0] == pytest.approx(2.0)
    # Inactive features and other actions untouched.
    assert agent.W[0, 1] == 1.0 and agent.W[0, 3] == 1.0 and agent.W[1, 0] == 0.0 and agent.W[1, 2] == 0.0


def test_only_the_first_n_features_are_active():
    # The feature buffer may be longer than the active count (padding): only n_features_t count.
    agent = Learner(LearnerSpec("q", alpha=0.5, gamma=0.5), n_features=4)
    agent.W[0, 3] = 100.0
    # features [0, 2 | 3], n_active = 2: Q(s, a0) = 0, δ = 1 + 0 − 0 = 1; W[a0, 0] = W[a0, 2] = 0.5.
    delta = agent.step([0, 2, 3], 0, 1.0, [1], 0, n_active=2)
    assert delta == pytest.approx(1.0)
    assert agent.W[0].tolist() == pytest.approx([0.5, 0.0, 0.5, 100.0])


def test_state_values_sums_rows_over_active_features():
    W = np.array([[1.0, 2.0, 4.0], [0.5, 0.25, 0.125], [3.0, 0.0, -1.0]])
    out = np.zeros(3)
    k.state_values(W, np.array([0, 2], dtype=np.int64), 2, 3, out)
    # rows: 1 + 4 = 5, 0.5 + 0.125 = 0.625, 3 − 1 = 2
    assert out.tolist() == pytest.approx([5.0, 0.625, 2.0])


def test_trace_list_evicts_the_weakest_when_full():
    # Capacity 2: a third pair evicts the weakest trace (the oldest, most decayed one).
    agent = Learner(LearnerSpec("sarsa_lambda", gamma=0.5, lam=0.5, trace_cutoff=1e-6), n_features=3, capacity=2)
    agent.step(S0, 0, 0.0, S1, 1)  # {(0,0): .25}
    agent.step(S1, 1, 0.0, S2, 0)  # {(0,0): .0625, (1,1): .25}
    agent.step(S2, 0, 0.0, S0, 0)  # (0,0) evicted; {(1,1): .0625, (0,2): .25}
    assert agent.traces() == pytest.approx({(1, 1): 0.0625, (0, 2): 0.25})


# ---------------------------------------------------------------------------------------------
# LearnerSpec
# ---------------------------------------------------------------------------------------------


def test_param_rows_carry_the_spec():
    ints, floats = LearnerSpec("sarsa_lambda", alpha=0.3, gamma=0.8, lam=0.6, beta=0.2, traces="replacing",
                               trace_cutoff=0.01).param_rows()
    assert ints.dtype == np.int64 and floats.dtype == np.float64
    assert ints[k.I_ALGORITHM] == k.SARSA and ints[k.I_TRACE] == k.REPLACING
    assert floats[k.P_ALPHA] == 0.3 and floats[k.P_GAMMA] == 0.8 and floats[k.P_LAMBDA] == 0.6
    assert floats[k.P_BETA] == 0.2 and floats[k.P_CUTOFF] == 0.01


@pytest.mark.parametrize(
    "name, canonical",
    [("Q-Learning", "q"), ("SARSA(λ)", "sarsa_lambda"), ("actor_critic", "ac_lambda"), ("R", "r_learning")],
)
def test_algorithm_aliases(name, canonical):
    assert LearnerSpec(name).algorithm == canonical


def test_unknown_algorithm_is_rejected():
    with pytest.raises(ValueError, match="unknown learner 'td3'"):
        LearnerSpec("td3")


@pytest.mark.parametrize("alpha", [-0.1, 1.5, math.nan, math.inf])
def test_alpha_outside_unit_interval_is_rejected(alpha):
    with pytest.raises(ValueError, match="alpha must lie in"):
        LearnerSpec("q", alpha=alpha)


@pytest.mark.parametrize("field", ["gamma", "lam", "beta"])
def test_nan_parameters_are_rejected(field):
    with pytest.raises(ValueError, match=f"{field} must lie in"):
        LearnerSpec("sarsa_lambda", **{field: math.nan})


def test_lambda_on_a_one_step_learner_is_rejected():
    with pytest.raises(ValueError, match="one-step"):
        LearnerSpec("q", lam=0.5)
    with pytest.raises(ValueError, match="one-step"):
        LearnerSpec("sarsa", lam=0.1)


def test_other_bad_settings_are_rejected():
    with pytest.raises(ValueError, match="trace kind"):
        LearnerSpec("sarsa_lambda", traces="dutch")
    with pytest.raises(ValueError, match="learner policy"):
        LearnerSpec("q", policy="greedy")
    with pytest.raises(ValueError, match="policy_param"):
        LearnerSpec("q", policy="boltzmann", policy_param=-1.0)
    with pytest.raises(ValueError, match="trace_cutoff"):
        LearnerSpec("q", trace_cutoff=0.0)
    with pytest.raises(ValueError, match="trace_cutoff"):
        LearnerSpec("q", trace_cutoff=math.nan)
