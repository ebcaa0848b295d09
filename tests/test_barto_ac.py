"""``barto_ac``: Barto, Sutton & Anderson's (1983) adaptive critic (ASE/ACE) as in Sutton & Anderson's pole.c.

The learner (``amrls.learners.kernels.barto_ac_update``), for two actions
(0 = left, 1 = right) and y = 1 when the executed action is right:

* the visited box gets ``e += (1 − λ_w)(y − ½)`` and ``x̄ += (1 − λ_v)``;
* ``r̂ = r + γ·p(t) − p(t−1)``, p = v of the new box (0 on failure);
* every box: ``w += α·r̂·e``, ``v += β·r̂·x̄``, then ``e *= λ_w``, ``x̄ *= λ_v``
  (zeroed on failure).

``w`` is row 1 of ``W`` (row 0 stays 0, so the action values are ``(0, w)``),
``v`` the last row. Hand-computed numbers are binary fractions where possible,
so the comparisons are exact up to rounding.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from amrls.ensemble import AMRLSAgent, EnsembleSpec
from amrls.features.maps import FeatureMap
from amrls.learners import kernels as k
from amrls.learners.spec import LearnerSpec
from amrls.exploration.rules import (
    EXPLORATION_KINDS,
    PROPORTIONAL,
    ExplorationSpec,
    action_probabilities,
    sample_action,
)
from amrls.runner.control import run_control
from amrls.utils.jit import JIT_DISABLED
from amrls.utils.rng import make_states

ACTOR, CRITIC = k.BARTO_ACTOR_ROW, 2  # rows of w and v for two actions
LEFT, RIGHT = 0, 1


class Learner:
    """One learner's arrays as ``allocate_state`` lays them out (m = 1, two actions)."""

    def __init__(self, spec: LearnerSpec, n_features: int = 3, capacity: int = 64):
        self.ints, self.floats = spec.param_rows()
        self.n_actions = 2
        self.W = np.zeros((3, n_features))
        self.rho = np.zeros(1)
        self.trace_slot = np.zeros(capacity, dtype=np.uint32)
        self.trace_value = np.zeros(capacity)
        self.trace_count = np.zeros(1, dtype=np.int64)
        self.pos = np.full((3, n_features), -1, dtype=np.int32)

    def step(self, box_t, a_t, r, box_t1, terminal=False) -> float:
        values_t1 = np.zeros(3) if terminal else self.W[:, box_t1].copy()  # taken before the update
        return k.td_update(
            0, self.ints, self.floats, self.W, self.rho, self.trace_slot, self.trace_value,
            self.trace_count, self.pos, np.array([box_t], dtype=np.int64), 1, int(a_t), float(r), values_t1,
            0, bool(terminal), self.n_actions,
        )

    def traces(self) -> dict[tuple[int, int], float]:
        """The live traces ``{(row, feature): value}``; checks that ``pos`` mirrors the list."""
        live = {}
        for j in range(int(self.trace_count[0])):
            key = divmod(int(self.trace_slot[j]), self.W.shape[1])  # slot = row · n_features + feature
            assert key not in live and self.pos[key] == j
            live[key] = float(self.trace_value[j])
        mask = np.ones(self.pos.shape, dtype=bool)
        for key in live:
            mask[key] = False
        assert (self.pos[mask] == -1).all()
        return live


def barto(**kwargs) -> LearnerSpec:
    return LearnerSpec("barto_ac", **kwargs)


# ---------------------------------------------------------------------------------------------
# Hand-computed updates
# ---------------------------------------------------------------------------------------------


def test_one_two_and_three_steps_by_hand():
    # α = 2, β = 0.5, γ = 0.5, λ_w = 0.5, λ_v = 0.75; v(s0) = 0.5, v(s1) = 2, v(s2) = 0.
    agent = Learner(barto(alpha=2.0, beta=0.5, gamma=0.5, lam=0.5, lam_critic=0.75))
    agent.W[CRITIC] = [0.5, 2.0, 0.0]

    # Step 1: s0, push right (y = 1), r = 0, -> s1.
    # e(s0) = 0.5·(1 − 0.5) = 0.25, x̄(s0) = 1 − 0.75 = 0.25;  r̂ = 0 + 0.5·2 − 0.5 = 0.5;
    # w(s0) = 2·0.5·0.25 = 0.25;  v(s0) = 0.5 + 0.5·0.5·0.25 = 0.5625;
    # then e(s0) = 0.25·0.5 = 0.125, x̄(s0) = 0.25·0.75 = 0.1875.
    assert agent.step(0, RIGHT, 0.0, 1) == 0.5
    assert agent.W[ACTOR].tolist() == [0.25, 0.0, 0.0]
    assert agent.W[CRITIC].tolist() == [0.5625, 2.0, 0.0]
    assert agent.W[0].tolist() == [0.0, 0.0, 0.0]  # the left row is never written
    assert agent.traces() == {(ACTOR, 0): 0.125, (CRITIC, 0): 0.1875}

    # Step 2: s1, push left (y = 0), r = 0, -> s2.
    # e(s1) = 0.5·(0 − 0.5) = −0.25, x̄(s1) = 0.25;  r̂ = 0 + 0.5·0 − 2 = −2;
    # w(s0) = 0.25 + 2·(−2)·0.125 = −0.25;  w(s1) = 2·(−2)·(−0.25) = 1;
    # v(s0) = 0.5625 + 0.5·(−2)·0.1875 = 0.375;  v(s1) = 2 + 0.5·(−2)·0.25 = 1.75;
    # then e = (0.0625, −0.125), x̄ = (0.140625, 0.1875): actor by λ_w, critic by λ_v, no γ.
    assert agent.step(1, LEFT, 0.0, 2) == -2.0
    assert agent.W[ACTOR].tolist() == [-0.25, 1.0, 0.0]
    assert agent.W[CRITIC].tolist() == [0.375, 1.75, 0.0]
    assert agent.traces() == {(ACTOR, 0): 0.0625, (ACTOR, 1): -0.125, (CRITIC, 0): 0.140625, (CRITIC, 1): 0.1875}

    # Step 3: s2, push right, failure with the environment's reward r = −2 (p = 0).
    # e(s2) = 0.25, x̄(s2) = 0.25;  r̂ = −2 + 0 − v(s2) = −2;
    # w = (−0.25 + 2·(−2)·0.0625, 1 + 2·(−2)·(−0.125), 2·(−2)·0.25) = (−0.5, 1.5, −1);
    # v = (0.375 − 0.140625, 1.75 − 0.1875, −0.25) = (0.234375, 1.5625, −0.25); every trace zeroed.
    assert agent.step(2, RIGHT, -2.0, 0, terminal=True) == -2.0
    assert agent.W[ACTOR].tolist() == [-0.5, 1.5, -1.0]
    assert agent.W[CRITIC].tolist() == [0.234375, 1.5625, -0.25]
    assert agent.traces() == {}


def test_failure_ignores_the_value_of_the_next_box():
    # p = 0 on failure: v(s1) = 4 must not enter r̂ = r − v(s0) = −1 − 1 = −2.
    agent = Learner(barto(alpha=1.0, beta=0.5, gamma=0.5, lam=0.5))
    agent.W[CRITIC] = [1.0, 4.0, 0.0]
    assert agent.step(0, LEFT, -1.0, 1, terminal=True) == -2.0
    # w(s0) = 1·(−2)·(−0.25) = 0.5;  v(s0) = 1 + 0.5·(−2)·0.5 = 0.5 (λ_v defaults to λ_w = 0.5).
    assert agent.W[ACTOR, 0] == 0.5 and agent.W[CRITIC, 0] == 0.5


def test_revisits_accumulate_signed_traces():
    agent = Learner(barto(alpha=0.0, beta=0.0, lam=0.5))  # r̂ = 0 throughout; only traces move
    agent.step(0, RIGHT, 0.0, 0)  # e(s0): +0.25, decays to 0.125
    agent.step(0, LEFT, 0.0, 0)  # 0.125 − 0.25 = −0.125, decays to −0.0625
    assert agent.traces()[(ACTOR, 0)] == -0.0625
    # x̄(s0): (0.5 · 0.5 + 0.5) · 0.5 = 0.375.
    assert agent.traces()[(CRITIC, 0)] == 0.375


def test_negative_traces_are_kept_until_their_magnitude_falls_below_the_cutoff():
    agent = Learner(barto(alpha=1.0, beta=1.0, lam=0.5, trace_cutoff=0.01))
    # All v = 0 and r = 0, so r̂ = 0: nothing but the traces changes.
    agent.step(0, LEFT, 0.0, 1)
    # e(s0) = 0.5·(−0.5)·0.5 = −0.125: negative, far above the cutoff in magnitude, kept;
    # x̄(s0) = 0.5·0.5 = 0.25 (λ_v defaults to λ_w).
    expected = -0.125
    for _ in range(4):
        assert agent.traces()[(ACTOR, 0)] == expected
        assert agent.traces()[(CRITIC, 0)] == -2 * expected
        agent.step(1, RIGHT, 0.0, 1)
        expected *= 0.5
    # |e(s0)| = 0.0078125 < 0.01 now: dropped; x̄(s0) = 0.015625 stays.
    assert expected == -0.0078125
    assert (ACTOR, 0) not in agent.traces() and agent.traces()[(CRITIC, 0)] == 0.015625
    assert (ACTOR, 1) in agent.traces()
    assert not agent.W.any()


def test_a_full_trace_list_evicts_the_smallest_magnitude():
    # Capacity 3. λ_w = 0.5, λ_v = 0.9: after step 1, e(s0) = −0.125 and x̄(s0) = 0.1·0.9 = 0.09.
    agent = Learner(barto(alpha=0.0, beta=0.0, lam=0.5, lam_critic=0.9), capacity=3)
    agent.step(0, LEFT, 0.0, 1)
    # Step 2 marks e(s1) = 0.25 (third slot), then x̄(s1) finds the list full and evicts
    # the smallest |value|, x̄(s0) = 0.09 — not the most negative, e(s0) = −0.125.
    agent.step(1, RIGHT, 0.0, 1)
    assert agent.traces() == pytest.approx({(ACTOR, 0): -0.0625, (ACTOR, 1): 0.125, (CRITIC, 1): 0.09})


def test_matches_a_dense_reference_of_pole_c():
    # A random stream of boxes, actions and failures, against the formulas over all boxes.
    alpha, beta, gamma, lam_w, lam_v = 1000.0, 0.5, 0.95, 0.9, 0.8
    n_boxes = 7
    agent = Learner(barto(alpha=alpha, beta=beta, gamma=gamma, lam=lam_w, lam_critic=lam_v, trace_cutoff=1e-300),
                    n_features=n_boxes)
    w, v, e, xbar = (np.zeros(n_boxes) for _ in range(4))
    rng = np.random.default_rng(5)
    box = 0
    for _ in range(400):
        y = int(rng.integers(2))
        failed = bool(rng.random() < 0.1)
        new_box = int(rng.integers(n_boxes))
        r = -2.0 if failed else 0.0
        # pole.c
        e[box] += (1 - lam_w) * (y - 0.5)
        xbar[box] += 1 - lam_v
        rhat = r + gamma * (0.0 if failed else v[new_box]) - v[box]
        w += alpha * rhat * e
        v += beta * rhat * xbar
        e *= 0.0 if failed else lam_w
        xbar *= 0.0 if failed else lam_v
        # the kernel
        assert agent.step(box, y, r, new_box, terminal=failed) == pytest.approx(rhat, rel=1e-12, abs=1e-12)
        box = new_box
    scale = max(1.0, np.abs(w).max())
    assert agent.W[ACTOR] == pytest.approx(w, abs=1e-9 * scale)
    assert agent.W[CRITIC] == pytest.approx(v, abs=1e-12)
    assert not agent.W[0].any()


def test_w_is_not_clipped_like_pole_c():
    # pole.c clips only its sigmoid's argument (prob_push_right), never w.
    agent = Learner(barto(alpha=1000.0, beta=0.5, lam=0.9))
    agent.step(0, RIGHT, 1.0, 0, terminal=True)  # r̂ = 1: w(s0) = 1000·1·0.05 = 50 exactly
    agent.step(0, RIGHT, 1.0, 0, terminal=True)  # r̂ = 1 − v(s0) = 1 − 0.05 = 0.95: w = 50 + 47.5
    assert agent.W[ACTOR, 0] == pytest.approx(97.5)


# ---------------------------------------------------------------------------------------------
# Outputs through the ensemble: values (0, w), decision, probabilities (1 − σ(w), σ(w))
# ---------------------------------------------------------------------------------------------


def sigmoid(x):
    return 1.0 / (1.0 + math.exp(-max(-50.0, min(x, 50.0))))  # pole.c's prob_push_right


def _agent(seed=0, **kwargs):
    spec = EnsembleSpec((barto(alpha=1000.0, beta=0.5, lam=0.9, lam_critic=0.8, **kwargs),), rule="wap",
                        exploration=ExplorationSpec("proportional"))
    return AMRLSAgent(spec, n_features=5, n_actions=2, seed=seed)


def test_outputs_are_the_ase_policy():
    agent = _agent()
    agent.state.W[0, 0, ACTOR] = [1.5, -0.7, 0.0, 80.0, -1e4]
    agent.state.W[0, 0, CRITIC] = [-0.3, 0.2, 0.0, 0.0, 0.0]  # the critic is not an action value
    for box, w in enumerate([1.5, -0.7, 0.0, 80.0, -1e4]):
        out = agent.outputs(box)
        assert out["values"].tolist() == [[0.0, w]]
        assert out["probabilities"][0] == pytest.approx([1 - sigmoid(w), sigmoid(w)], rel=1e-12, abs=1e-20)
        assert np.isfinite(out["probabilities"]).all() and out["probabilities"].sum() == pytest.approx(1.0)
        if w != 0.0:
            assert out["decision"].tolist() == [RIGHT if w > 0 else LEFT]
            assert out["ranks"].tolist() == [[0, 1] if w > 0 else [1, 0]]
            assert agent.greedy_action(box) == (RIGHT if w > 0 else LEFT)
    # w = 0: an even coin, and the decision is a fair tie.
    assert agent.outputs(2)["probabilities"][0].tolist() == [0.5, 0.5]
    assert {int(agent.outputs(2)["decision"][0]) for _ in range(60)} == {LEFT, RIGHT}


def test_the_agent_samples_its_actions_from_the_ase_policy():
    agent = _agent(seed=4)
    agent.state.W[0, 0, ACTOR, 0] = 1.5
    draws = 20_000
    right = sum(agent.begin_episode(0) for _ in range(draws)) / draws
    # σ(1.5) = 0.8176; standard error ≈ 0.0027.
    assert right == pytest.approx(sigmoid(1.5), abs=0.015)


def test_learning_uses_the_executed_action():
    # The ensemble may execute either action; the ASE's eligibility follows the executed one.
    agent = _agent(seed=1)
    a = agent.begin_episode(0)
    agent.step(0.0, 1, terminated=False)
    s = agent.state
    live = {divmod(int(s.trace_slot[0, 0, j]), s.W.shape[-1]): float(s.trace_value[0, 0, j])
            for j in range(int(s.trace_count[0, 0]))}
    assert live[(ACTOR, 0)] == pytest.approx(0.1 * (a - 0.5) * 0.9)
    assert live[(CRITIC, 0)] == pytest.approx(0.2 * 0.8)


# ---------------------------------------------------------------------------------------------
# Two actions only; the spec
# ---------------------------------------------------------------------------------------------


def test_barto_ac_needs_two_actions():
    spec = EnsembleSpec((barto(lam=0.9), LearnerSpec("q")), rule="wmv")
    with pytest.raises(ValueError, match="barto_ac .* exactly 2 actions"):
        AMRLSAgent(spec, n_features=4, n_actions=3)
    with pytest.raises(ValueError, match="barto_ac .* exactly 2 actions"):
        run_control(EnsembleSpec((barto(lam=0.9),)), "mountain_car", FeatureMap.grid([-1.2, -0.07], [0.6, 0.07], 4),
                    runs=1, max_episodes=1, episode_cap=10)
    AMRLSAgent(EnsembleSpec((LearnerSpec("q"),)), n_features=4, n_actions=3)  # the others are unaffected


def test_spec_and_parameter_rows():
    spec = barto(alpha=1000, beta=0.5, gamma=0.95, lam=0.9, lam_critic=0.8)
    assert spec.label == "Barto-AC(λ=0.9)"
    assert LearnerSpec("ASE-ACE").algorithm == "barto_ac" and LearnerSpec("barto").algorithm == "barto_ac"
    ints, floats = spec.param_rows()
    assert floats.shape == (k.N_FLOAT_PARAMS,) and ints[k.I_ALGORITHM] == k.BARTO_AC
    assert floats[k.P_ALPHA] == 1000 and floats[k.P_BETA] == 0.5 and floats[k.P_GAMMA] == 0.95
    assert floats[k.P_LAMBDA] == 0.9 and floats[k.P_LAMBDA_CRITIC] == 0.8
    # Default policy: Boltzmann with T = 1, which makes softmax(0, w) = (1 − σ(w), σ(w)).
    assert ints[k.I_POLICY] == EXPLORATION_KINDS["boltzmann"] and floats[k.P_POLICY_PARAM] == 1.0
    # λ_v defaults to λ_w.
    assert barto(lam=0.7).param_rows()[1][k.P_LAMBDA_CRITIC] == 0.7
    # Round trips; the other learners' descriptions are as before (no lam_critic key).
    assert EnsembleSpec.from_dict(EnsembleSpec((spec,)).to_dict()).learners == (spec,)
    assert "lam_critic" not in LearnerSpec("sarsa_lambda", lam=0.5).to_dict()


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"algorithm": "ac_lambda", "alpha": 1000}, "alpha must lie in"),
        ({"algorithm": "ac_lambda", "lam_critic": 0.8}, "barto_ac only"),
        ({"algorithm": "barto_ac", "lam_critic": 1.5}, "lam_critic must lie in"),
        ({"algorithm": "barto_ac", "alpha": -1.0}, "alpha must lie in"),
        ({"algorithm": "barto_ac", "alpha": math.inf}, "alpha must lie in"),
        ({"algorithm": "barto_ac", "traces": "replacing"}, "accumulates"),
        ({"algorithm": "q", "policy": "proportional"}, "not a learner policy"),
    ],
)
def test_spec_validation(kwargs, message):
    with pytest.raises(ValueError, match=message):
        LearnerSpec(**kwargs)


# ---------------------------------------------------------------------------------------------
# The "proportional" exploration kind: P(a) ∝ score
# ---------------------------------------------------------------------------------------------


def _proportional(scores):
    scores = np.asarray(scores, dtype=np.float64)
    out = np.zeros(len(scores))
    action_probabilities(PROPORTIONAL, 0.0, scores, len(scores), out)
    return out


def test_proportional_probabilities():
    assert _proportional([0.25, 0.75]).tolist() == [0.25, 0.75]
    assert _proportional([1.0, 3.0, 0.0, 4.0]).tolist() == [0.125, 0.375, 0.0, 0.5]
    assert _proportional([-1.0, 2.0, 2.0]).tolist() == [0.0, 0.5, 0.5]  # negative scores count as 0
    assert _proportional([0.0, 0.0, 0.0, 0.0]).tolist() == [0.25] * 4  # nothing positive: uniform
    assert ExplorationSpec("proportional").kind == "proportional"


def test_proportional_sampling():
    scores = np.array([0.1, 0.6, 0.3])
    rng = make_states(2, 1)[0]
    scratch = np.zeros(3)
    counts = np.zeros(3)
    for _ in range(20_000):
        counts[sample_action(PROPORTIONAL, 0.0, scores, 3, rng, scratch)] += 1
    assert counts / 20_000 == pytest.approx([0.1, 0.6, 0.3], abs=0.02)


# ---------------------------------------------------------------------------------------------
# Learning: Barto et al.'s cart-pole with their constants
# ---------------------------------------------------------------------------------------------


@pytest.mark.skipif(JIT_DISABLED, reason="NUMBA_DISABLE_JIT=1: 6 cart-pole runs to a 100,000-step episode "
                                         "take about 8 minutes in pure Python")
def test_barto_ac_learns_to_balance_the_pole():
    # Barto's ASE/ACE, sampling from its own stochastic policy (wap + proportional), on the
    # 162 boxes; the dissertation's cart-pole (failure reward −2, start at 0). Success: the
    # pole stays up 100,000 steps within 1,000 failures. Measured: 6/6 runs, succeeding in
    # episode 49–341 (seed 0); 20/20 runs with seed 0 (34–341) and with seed 1 (32–200).
    spec = EnsembleSpec((barto(alpha=1000, beta=0.5, gamma=0.95, lam=0.9, lam_critic=0.8),), rule="wap",
                        exploration=ExplorationSpec("proportional"))
    records = run_control(spec, "cartpole", FeatureMap.boxes(), runs=6, max_episodes=1000, episode_cap=100_000,
                          success_steps=100_000, seed=0)
    assert records.success.sum() >= 5, records.episodes
    assert np.median(records.episodes[records.success]) <= 400, records.episodes
