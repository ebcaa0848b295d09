"""Tests of the aircraft pitch task (dissertation §5.5.1): Euler step, limits, deadline, success, Gymnasium."""

from __future__ import annotations

import math
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from amrls.envs import PITCH_ENV_ID, TaskEnv, get_task, register_envs
from amrls.envs import pitch
from amrls.envs.protocol import drawn

DEG = math.pi / 180
P = pitch.DEFAULT_PARAMS
# §5.5.1, typed from the text.
A = np.array([[-0.313, 56.7, 0.0], [-0.0139, -0.426, 0.0], [0.0, 56.7, 0.0]])
B = np.array([0.232, 0.0203, 0.0])


def step(params, state, action):
    out = np.zeros(4)
    pitch.transition(params, None, np.asarray(state, dtype=float), action, out)
    return out


def failed(params, alpha=0.0, q=0.0, theta=0.0, k=0):
    return bool(pitch.failed(params, np.array([alpha, q, theta, float(k)])))


def hold(params, action, steps, state=None):
    """Apply ``action`` from ``state`` (default: the start) until failure; the states visited and whether it failed."""
    s = np.zeros(4)
    if state is None:
        pitch.initial(params, drawn([0.0]), s)
    else:
        s[:] = state
    visited = [s.copy()]
    for _ in range(steps):
        s = step(params, s, action)
        visited.append(s.copy())
        if pitch.terminal(params, s):
            return np.array(visited), True
    return np.array(visited), False


class TestDynamics:
    def test_parameters_are_the_texts_matrices(self):
        a, b = pitch.system_matrices(P)
        assert a.tolist() == A.tolist() and b[:, 0].tolist() == B.tolist()
        assert P.tau == 0.02

    def test_one_euler_step_by_hand(self):
        # X(k+1) = (A·X + B·δe)·TAU + X(k), for a few states and every elevator angle.
        for x in ([0.0, 0.0, 0.0], [0.05, -0.003, 0.1], [-0.2, 0.008, -0.25]):
            for action in range(11):
                delta = (-10 + 2 * action) * DEG
                expected = np.array(x) + 0.02 * (A @ np.array(x) + B * delta)
                got = step(P, [*x, 7.0], action)
                assert got[:3] == pytest.approx(expected, rel=1e-14, abs=1e-17)
                assert got[3] == 8.0  # the step count

    def test_the_eleven_elevator_angles(self):
        assert pitch.N_ACTIONS == 11 and pitch.ELEVATOR_DEGREES == (-10, -8, -6, -4, -2, 0, 2, 4, 6, 8, 10)
        angles = [pitch.elevator(P, a) / DEG for a in range(11)]
        assert angles == pytest.approx(list(range(-10, 11, 2)), abs=1e-12)
        assert pitch.ACTION_NAMES[0] == "δe=-10°" and pitch.ACTION_NAMES[pitch.NEUTRAL] == "δe=+0°"

    def test_no_input_keeps_the_disturbance_and_a_step_input_integrates(self):
        # Fig. 5.16(a): static stability, nothing moves without an input; (b): θ drifts under a held elevator.
        visited, _ = hold(P, pitch.NEUTRAL, 400)
        assert np.all(visited[:, 2] == pitch.THETA0) and np.all(visited[:, :2] == 0.0)
        visited, fell = hold(P, 6, 2000)  # δe = +2°
        assert fell and visited[-1, 2] > visited[0, 2] + 1 * DEG


class TestLimits:
    def test_state_limits_at_their_edges(self):
        for j, limit in ((0, 15 * DEG), (1, 0.5 * DEG), (2, 15 * DEG)):
            for sign in (1, -1):
                at = [0.0, 0.0, 0.0]
                at[j] = sign * limit
                assert not failed(P, *at)
                at[j] = sign * math.nextafter(limit, 1.0)
                assert failed(P, *at)

    def test_the_q_limit_as_written_bounds_the_pitch_rate_to_28_degrees_per_second_and_never_binds_first(self):
        # As written, |q| ≤ 0.5°/s on the model's q; θ̇ = 56.7·q, so that is |θ̇| ≤ 28.35°/s.
        assert pitch.Q_LIMIT * 56.7 / DEG == pytest.approx(28.35)
        # Full elevator held from rest: α leaves ±15° (after 2.28 s) while q stays below 0.2°/s.
        for action in (0, 10):
            visited, fell = hold(P, action, 5000, [0.0, 0.0, 0.0, 0.0])
            assert fell and abs(visited[-1, 0]) > 15 * DEG
            assert np.abs(visited[:, 1]).max() < 0.2 * DEG
            assert len(visited) == 115 and abs(visited[-1, 2]) < 15 * DEG

    def test_the_pitch_rate_reading_makes_a_0_2_rad_return_impossible_in_10_s(self):
        rate = get_task("pitch").make(q_limit_on_pitch_rate=1.0).params
        # The limit now bounds θ̇ = 56.7·q: q itself to 0.5/56.7 °/s.
        edge = 0.5 * DEG / 56.7
        assert not failed(rate, q=edge * (1 - 1e-12)) and failed(rate, q=edge * (1 + 1e-12))
        # Fastest possible return from 0.2 rad at |θ̇| ≤ 0.5°/s: 22.9 s, past the 10 s deadline.
        assert 0.2 / (0.5 * DEG) == pytest.approx(22.92, abs=0.01) and 0.2 / (0.5 * DEG) > pitch.REACH_TIME
        # Full elevator from the disturbance fails on q within 0.3 s, where the written limit lets it fly on.
        visited, fell = hold(rate, 10, 5000)
        assert fell and len(visited) < 15 and abs(visited[-1, 1]) * 56.7 > 0.5 * DEG
        assert not hold(P, 10, len(visited))[1]


class TestEpisodes:
    def test_deadline_at_10_s(self):
        late, almost = 1.5 * DEG, math.nextafter(1 * DEG, 0.0)
        assert pitch.reach_steps(P) == 500
        assert not failed(P, theta=late, k=499) and failed(P, theta=late, k=500)
        assert not failed(P, theta=almost, k=10_000) and failed(P, theta=1 * DEG, k=500)
        assert failed(P, theta=-1 * DEG, k=500) and not failed(P, theta=-almost, k=500)

    def test_success_is_5500_steps_in_the_band(self):
        assert pitch.success_steps(P) == 5500  # (10 s + 100 s) / 0.02 s
        inside = get_task("pitch").make(theta0=0.5 * DEG).params
        visited, fell = hold(inside, pitch.NEUTRAL, pitch.success_steps(inside))
        assert not fell and len(visited) == 5501  # at rest in the band: the task is held

    def test_the_step_command_has_the_disturbances_error_dynamics(self):
        command = pitch.step_command_params(0.2)
        disturbance = get_task("pitch").make(theta0=-0.2).params
        rng = np.random.default_rng(0)
        a, b = np.zeros(4), np.zeros(4)
        pitch.initial(command, drawn([0.0]), a)
        pitch.initial(disturbance, drawn([0.0]), b)
        oa, ob = np.zeros(3), np.zeros(3)
        for action in rng.integers(3, 8, 300):
            pitch.observation(command, a, oa)
            pitch.observation(disturbance, b, ob)
            assert oa.tolist() == pytest.approx(ob.tolist(), abs=1e-15)
            assert pitch.reward(command, a, action, step(command, a, action)) == \
                pitch.reward(disturbance, b, action, step(disturbance, b, action))
            a, b = step(command, a, action), step(disturbance, b, action)
        pitch.observation(command, a, oa)
        assert oa[2] == a[2] - 0.2 and oa[2] == pytest.approx(b[2], abs=1e-15)

    def test_random_start(self):
        params = get_task("pitch").make(random_start=1.0).params
        assert pitch.initial_draws(params) == 1 and pitch.initial_draws(P) == 0
        s = np.zeros(4)
        for u, theta in ((0.0, -0.2), (0.5, 0.0), (0.75, 0.1)):
            pitch.initial(params, drawn([u]), s)
            assert s.tolist() == pytest.approx([0.0, 0.0, theta, 0.0])

    def test_reward(self):
        # §5.5.2's form on e: +0.1 moving toward 0, −0.1 otherwise, +0.1 inside 1°, −1 on failure.
        def r(theta, q, k=1):
            end = np.array([0.0, q, theta, float(k)])
            return pitch.reward(P, end, 0, end)

        assert r(-0.1, 0.001) == pytest.approx(0.1) and r(-0.1, -0.001) == pytest.approx(-0.1)
        assert r(0.5 * DEG, -0.001) == pytest.approx(0.2) and r(0.5 * DEG, 0.0) == pytest.approx(0.0)
        assert r(0.3, 0.0) == -1.0 and r(-0.1, 0.0, k=500) == -1.0


class TestGym:
    def test_registered(self):
        register_envs()
        assert PITCH_ENV_ID == "amrls/Pitch-v0" and gymnasium.spec(PITCH_ENV_ID).max_episode_steps == 5500

    @pytest.mark.parametrize("kwargs", [{}, {"theta0": 0.0, "theta_ref": 0.2}])
    def test_check_env(self, kwargs):
        env = gymnasium.make(PITCH_ENV_ID, **kwargs)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            check_env(env.unwrapped, skip_render_check=True)

    def test_episode_equals_kernel(self):
        env = TaskEnv("pitch")
        obs, _ = env.reset(seed=0)
        assert obs.tolist() == [0.0, 0.0, -0.2] and env.observation_space.shape == (3,)
        s = np.array([0.0, 0.0, -0.2, 0.0])
        for action in (10, 10, 3, 0, 5):
            obs, reward, terminated, truncated, _ = env.step(action)
            nxt = step(P, s, action)
            assert obs.tolist() == nxt[:3].tolist() and not terminated and not truncated
            assert reward == pitch.reward(P, s, action, nxt)
            s = nxt

    def test_bad_parameter_is_one_clear_error(self):
        with pytest.raises(ValueError, match="task 'pitch' has no parameter 'mach'"):
            TaskEnv("pitch", mach=0.8)


class TestLearning:
    def test_a_short_seeded_sarsa_lambda_run_brings_theta_within_1_degree(self):
        from amrls.ensemble import EnsembleSpec
        from amrls.exploration import ExplorationSpec
        from amrls.learners import LearnerSpec
        from amrls.runner.control import run_control

        spec = EnsembleSpec((LearnerSpec("sarsa_lambda", alpha=0.02, gamma=0.99, lam=0.8),),
                            exploration=ExplorationSpec(start=0.1, rate=0.99, schedule="exponential"))
        steps = pitch.success_steps(P)
        records = run_control(spec, "pitch", runs=4, max_episodes=80, episode_cap=steps, success_steps=steps, seed=0)
        # Every run ends with an episode in which θ came within 1° by 10 s and stayed there for 100 s ...
        assert records.success.all(), records.episodes
        last = records.steps[np.arange(4), records.episodes - 1]
        assert (last == steps).all() and not records.terminated[np.arange(4), records.episodes - 1].any()
        # ... after first episodes that failed: the untrained controller does not hold the pitch.
        assert (records.episodes > 1).all() and records.terminated[:, 0].all()
        assert records.steps[:, 0].max() < 1000  # around the 10 s deadline (500 steps)
