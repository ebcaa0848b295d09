"""Tests of the Boeing 747 altitude task (dissertation §5.5.2): Euler step, Table 5.16, rewards, variant, Gymnasium."""

from __future__ import annotations

import math
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from amrls.envs import ALTITUDE_ENV_ID, TaskEnv, register_envs
from amrls.envs import altitude as al
from amrls.envs.protocol import drawn
from amrls.features import FeatureMap, encode

DEG = math.pi / 180
P = al.DEFAULT_PARAMS
# Eq. 5.7, typed from the text.
A = np.array([[-0.00643, 0.0263, 0, -32.2, 0], [-0.0941, -0.624, 820, 0, 0], [-0.000222, -0.00153, -0.668, 0, 0],
              [0, 0, 1, 0, 0], [0, -1, 0, 830, 0]], dtype=float)
B = np.array([0, -32.7, -2.08, 0, 0], dtype=float)
# The robustness test's A, typed from §5.5.2.
A_CHANGED = np.array([[-0.00643, 0.0263, 0, -32.2, 0], [-0.0941, -0.624, 761, -196.2, 0],
                      [-0.000222, -0.00153, -4.41, -12.48, 0], [0, 0, 1, 0, 0], [0, -1, 0, 830, 0]], dtype=float)
EQ_5_8 = [-5, -4, -3, -2, -1.5, -1, -0.5, 0, 0.5, 1, 1.5, 2, 3, 4, 5]


def step(params, state, action):
    out = np.zeros(6)
    al.transition(params, None, np.asarray(state, dtype=float), action, out)
    return out


def state(u=0.0, w=0.0, q=0.0, theta=0.0, h=0.0, k=0):
    return np.array([u, w, q, theta, h, float(k)])


class TestDynamics:
    def test_parameters_are_the_texts_matrices_and_actions(self):
        a, b = al.system_matrices(P)
        assert a.tolist() == A.tolist() and b[:, 0].tolist() == B.tolist()
        assert P.tau == 0.02 and al.N_ACTIONS == 15
        assert np.allclose(al.elevator_angles(P), np.array(EQ_5_8) * math.pi / 180, rtol=0, atol=1e-15)
        assert [al.elevator(P, i) for i in range(15)] == al.elevator_angles(P).tolist() and al.NEUTRAL == 7

    def test_one_euler_step_by_hand(self):
        # X(k+1) = X(k) + TAU·(A·X + B·δe), and the step count advances.
        for x in ([0, 0, 0, 0, 100], [5.0, -3.0, 0.01, -0.02, 40.0], [-20.0, 12.0, -0.05, 0.1, -250.0]):
            for action in (0, 4, 7, 14):
                delta = EQ_5_8[action] * DEG
                expected = np.array(x) + 0.02 * (A @ np.array(x) + B * delta)
                got = step(P, [*x, 3.0], action)
                assert np.allclose(got[:5], expected, rtol=1e-14, atol=1e-12) and got[5] == 4.0
        # One number worked by hand: from h = 100 at rest, δe = +5°: w' = 0.02·(−32.7·5°), q' = 0.02·(−2.08·5°).
        got = step(P, state(h=100.0), 14)
        assert got[1] == pytest.approx(-0.02 * 32.7 * 5 * DEG) and got[2] == pytest.approx(-0.02 * 2.08 * 5 * DEG)
        assert got[4] == 100.0 and got[0] == 0.0 and got[3] == 0.0

    def test_limits_in_deg_for_q_and_theta_and_a_limit_is_inside(self):
        lim = al.state_limits(P)
        assert lim.tolist() == [100.0, 100.0, 10 * DEG, 20 * DEG, 300.0]
        for j in range(5):
            at, past = np.zeros(6), np.zeros(6)
            at[j], past[j] = lim[j], -lim[j] * (1 + 1e-9)
            assert not al.failed(P, at) and al.failed(P, past)

    def test_deadline_and_success_steps(self):
        assert al.reach_steps(P) == 2000 and al.success_steps(P) == 5000
        assert not al.failed(P, state(h=50.0, k=1999)) and al.failed(P, state(h=10.0, k=2000))
        assert not al.failed(P, state(h=-9.99, k=2000))

    def test_start(self):
        s = np.zeros(6)
        al.initial(P, drawn([]), s)
        assert s.tolist() == [0, 0, 0, 0, 100.0, 0] and al.initial_draws(P) == 0
        R = al.parameters(random_start=1.0)
        al.initial(R, drawn([0.25]), s)
        assert al.initial_draws(R) == 1 and s[4] == pytest.approx(-50.0)

    def test_no_input_holds_the_disturbance_and_a_nose_down_elevator_descends(self):
        s = state(h=100.0)
        for _ in range(100):
            s = step(P, s, al.NEUTRAL)
        assert s[:5].tolist() == [0, 0, 0, 0, 100.0]  # at rest: static stability, nothing moves
        s = state(h=100.0)
        for _ in range(150):  # 3 s of +1°
            s = step(P, s, 9)
        assert s[4] < 100.0 and s[3] < 0.0


class TestSections:
    FM = al.default_features()

    def cell(self, x):
        return int(self.FM.encode(x)[0])

    def test_15552_states(self):
        assert self.FM.kind == "sections" and self.FM.n_features == 15552 and self.FM.n_active == 1
        assert self.FM.n_features * al.N_ACTIONS == 233280

    def section(self, x, j):
        return int(np.unravel_index(self.cell(x), (6, 6, 6, 6, 12))[j])

    @pytest.mark.parametrize("j", range(5))
    def test_every_boundary_of_table_5_16(self, j):
        """Section c is [e_c, e_(c+1)): a boundary is in the section above it, just below it the one below; the last
        section is closed, and a value outside the limits is clipped into an end section."""
        edges = al.SECTION_EDGES[j]
        n = len(edges) - 1
        for c, e in enumerate(edges):
            x = np.zeros(5)
            x[j] = e
            assert self.section(x, j) == min(c, n - 1)
            if c > 0:
                x[j] = np.nextafter(e, -np.inf)
                assert self.section(x, j) == c - 1
        x = np.zeros(5)
        x[j] = 2 * edges[0]
        assert self.section(x, j) == 0
        x[j] = 2 * edges[-1]
        assert self.section(x, j) == n - 1

    def test_table_5_16_in_degrees(self):
        assert al.SECTION_EDGES_AS_WRITTEN[2] == (-10, -5, -2, 0, 2, 5, 10)
        assert al.SECTION_EDGES[3][1] == pytest.approx(-10 * DEG) and al.SECTION_EDGES[4][5] == -10.0
        # Known cells: the origin is in the sections just above 0; h = 100 ft in [100, 200).
        zero = self.cell(np.zeros(5))
        assert zero == np.ravel_multi_index((3, 3, 3, 3, 6), (6, 6, 6, 6, 12))
        assert self.cell([0, 0, 0, 0, 100.0]) == np.ravel_multi_index((3, 3, 3, 3, 10), (6, 6, 6, 6, 12))
        assert self.cell([-100, 99, -5.01 * DEG, 19 * DEG, -300]) == np.ravel_multi_index((0, 5, 0, 5, 0),
                                                                                           (6, 6, 6, 6, 12))

    def test_compiled_dispatcher_agrees_and_round_trip(self):
        ints, floats = self.FM.param_arrays()
        out = np.zeros(1, dtype=np.int64)
        rng = np.random.default_rng(0)
        for _ in range(50):
            x = rng.uniform(-1.2, 1.2, 5) * al.state_limits(P)
            assert encode(self.FM.kind_code, ints, floats, x, out) == 1 and out[0] == self.cell(x)
        assert encode(self.FM.kind_code, ints, floats, np.full(5, np.nan), out) == 0
        assert FeatureMap.from_dict(self.FM.to_dict()) == self.FM

    @pytest.mark.parametrize("edges, message", [([[0, 0, 1]], "increasing"), ([[1]], "at least 2"), ([], "one sequence"),
                                                ([[0, math.inf]], "finite")])
    def test_bad_edges_are_one_clear_error(self, edges, message):
        with pytest.raises(ValueError, match=message):
            FeatureMap.sections(edges)


def pseudo(params, h_old, h_new, w=0.0, theta=0.0, k=1, action=7):
    return al.reward(params, state(h=h_old, k=k - 1), action, state(w=w, theta=theta, h=h_new, k=k))


class TestRewards:
    def test_eq_5_9(self):
        E = al.altitude_params(reward="eq5.9")
        assert pseudo(E, 50.0, 49.0) == 1.0 and pseudo(E, -50.0, -49.9) == 1.0
        assert pseudo(E, 50.0, 50.0) == -1.0 and pseudo(E, 50.0, -50.5) == -1.0 and pseudo(E, 1.0, 2.0) == -1.0
        assert pseudo(E, 350.0, 301.0) == 1.0  # a failing transition is rewarded as any other (no failure case)

    def test_pseudocode(self):
        # ḣ = 830·θ − w: h > 0 with the nose down (θ < 0) is moving toward zero: REWARD + REWARD1.
        assert pseudo(P, 60.0, 59.0, theta=-0.01) == pytest.approx(0.1)
        assert pseudo(P, 60.0, 59.0, theta=+0.01) == pytest.approx(-0.1)  # away (the new state's ḣ decides)
        assert pseudo(P, -60.0, -59.0, w=-5.0) == pytest.approx(0.1)  # h < 0, ḣ = −w = 5 > 0: toward
        assert pseudo(P, -60.0, -59.0, w=+5.0) == pytest.approx(-0.1)  # ḣ = −5: away
        assert pseudo(P, 5.0, 4.0, theta=-0.001) == pytest.approx(0.2)  # inside h_ideal: + REWARD2
        assert pseudo(P, 5.0, 4.0, theta=+0.001) == pytest.approx(0.0)
        assert pseudo(P, 5.0, 4.0) == pytest.approx(0.0)  # h·ḣ = 0 is not "< 0"
        assert pseudo(P, 290.0, 301.0, theta=-0.01) == -1.0  # failure: PUNISHMENT
        assert pseudo(P, 20.0, 12.0, theta=-0.01, k=2000) == -1.0  # past the deadline outside the band
        custom = al.parameters(punishment=-5.0, base_reward=1.0, toward_reward=0.5, ideal_reward=2.0, h_ideal=50.0)
        assert pseudo(custom, 30.0, 29.0, theta=-0.01) == pytest.approx(3.5)
        assert pseudo(custom, 400.0, 301.0) == -5.0

    def test_reward_kind_by_name(self):
        assert al.altitude_params(reward="eq5.9").reward_kind == 1.0 and P.reward_kind == 0.0
        with pytest.raises(ValueError, match="unknown altitude reward"):
            al.altitude_params(reward="shaped")


class TestVariant:
    def test_changed_a_differs_only_in_the_four_documented_entries(self):
        changed = al.altitude_params("changed")
        a, b = al.system_matrices(changed)
        assert a.tolist() == A_CHANGED.tolist() and b[:, 0].tolist() == B.tolist()
        differ = [name for name in al.PARAMETERS if getattr(changed, name) != getattr(P, name)]
        assert differ == ["a23", "a24", "a33", "a34"] == list(al.CHANGED_ENTRIES)
        assert np.array_equal(al.altitude_params("nominal"), P)

    def test_unknown_variant(self):
        with pytest.raises(ValueError, match="unknown altitude variant 'broken'"):
            al.altitude_params("broken")


class TestGym:
    def test_registered(self):
        register_envs()
        assert ALTITUDE_ENV_ID == "amrls/Altitude-v0" and gymnasium.spec(ALTITUDE_ENV_ID).max_episode_steps == 5000

    @pytest.mark.parametrize("kwargs", [{}, {"reward_kind": 1.0, "a23": 761.0}])
    def test_check_env(self, kwargs):
        env = gymnasium.make(ALTITUDE_ENV_ID, **kwargs)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            check_env(env.unwrapped, skip_render_check=True)

    def test_episode_equals_kernel(self):
        env = TaskEnv("altitude")
        obs, _ = env.reset(seed=0)
        assert obs.tolist() == [0, 0, 0, 0, 100.0] and env.observation_space.shape == (5,)
        s = state(h=100.0)
        for action in (14, 14, 3, 0, 7):
            obs, reward, terminated, truncated, _ = env.step(action)
            nxt = step(P, s, action)
            assert obs.tolist() == nxt[:5].tolist() and not terminated and not truncated
            assert reward == al.reward(P, s, action, nxt)
            s = nxt
