"""Tests of the cart-pole system (dissertation §5.3): compiled dynamics and Gymnasium wrapper."""

from __future__ import annotations

import math
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.error import ResetNeeded
from gymnasium.utils.env_checker import check_env
from numba import njit

from amrls.envs import CARTPOLE_ENV_ID, CartPoleEnv, register_envs
from amrls.envs import cartpole as cp
from amrls.utils.jit import kernel

# The task protocol's functions (amrls.envs.protocol) at the default parameters, in scalar form.
P = cp.DEFAULT_PARAMS


@kernel
def cartpole_step(x, x_dot, theta, theta_dot, action):
    return cp.cartpole_step(P, x, x_dot, theta, theta_dot, action)


@kernel
def cartpole_failed(x, theta):
    return cp.cartpole_failed(P, x, theta)


@njit
def cartpole_reward(failed):
    """The protocol's reward of a step that ends failed (or balanced)."""
    end = np.zeros(4)
    if failed:
        end[0] = 3.0
    return cp.reward(P, end, 1, end)


def cartpole_random_start(u0, u1, u2, u3):
    return cp.cartpole_random_start(P, u0, u1, u2, u3)

DEG12 = 12 * 2 * math.pi / 360


def eq_5_2_5_3(x, x_dot, theta, theta_dot, force):
    """Eqs. (5.2)-(5.3) literally, with Table 5.7's symbols, then §5.3.1's update."""
    m, m_p, l, g, tau = 1.1, 0.1, 0.5, 9.8, 0.02
    s, c = math.sin(theta), math.cos(theta)
    theta_acc = (m * g * s - c * (force + m_p * l * theta_dot**2 * s)) / ((4 / 3) * m * l - m_p * l * c**2)
    x_acc = (force + m_p * l * (theta_dot**2 * s - theta_acc * c)) / m
    x_dot = x_dot + tau * x_acc
    theta_dot = theta_dot + tau * theta_acc
    return x + tau * x_dot, x_dot, theta + tau * theta_dot, theta_dot


def gym_semi_implicit():
    """Gymnasium's own CartPole switched to the dissertation's semi-implicit Euler.

    (``CartPoleEnv.__init__`` takes no ``kinematics_integrator`` argument in
    gymnasium 1.x, so the attribute is set on the unwrapped env.)
    """
    env = gymnasium.make("CartPole-v1", sutton_barto_reward=True).unwrapped
    env.kinematics_integrator = "semi-implicit euler"
    assert (env.gravity, env.masscart, env.masspole, env.length, env.force_mag, env.tau) == (
        9.8, 1.0, 0.1, 0.5, 10.0, 0.02,
    )
    return env


class TestConstants:
    def test_table_5_7_and_setup(self):
        assert (cp.GRAVITY, cp.POLE_MASS, cp.TOTAL_MASS, cp.POLE_HALF_LENGTH, cp.FORCE_MAG) == (
            9.8, 0.1, 1.1, 0.5, 10.0,
        )
        assert cp.TAU == 0.02
        assert cp.THETA_THRESHOLD == DEG12 and cp.X_THRESHOLD == 2.4
        assert (cp.BALANCED_REWARD, cp.FAILURE_REWARD) == (0.0, -2.0)
        assert cp.START_STATE == (0.0, 0.0, 0.0, 0.0)
        assert (cp.SUCCESS_STEPS, cp.MAX_FAILURES) == (100_000, 1_000)
        assert (cp.PUSH_LEFT, cp.PUSH_RIGHT, cp.N_ACTIONS) == (0, 1, 2)


class TestDynamics:
    def test_push_right_from_rest_by_hand(self):
        # temp = F/m; theta_acc = -temp / (l (4/3 - m_p/m)); x_acc = temp - m_p l theta_acc / m.
        temp = 10 / 1.1
        theta_acc = -temp / (0.5 * (4 / 3 - 0.1 / 1.1))
        x_acc = temp - 0.05 * theta_acc / 1.1
        assert theta_acc == pytest.approx(-14.634146341463415)
        assert x_acc == pytest.approx(9.75609756097561)
        x, x_dot, theta, theta_dot, failed = cartpole_step(0.0, 0.0, 0.0, 0.0, 1)
        assert x_dot == pytest.approx(0.02 * x_acc) and x_dot > 0
        assert theta_dot == pytest.approx(0.02 * theta_acc) and theta_dot < 0
        # Positions move with the NEW velocities (semi-implicit Euler), so they move at once.
        assert x == pytest.approx(0.02 * x_dot) and theta == pytest.approx(0.02 * theta_dot)
        assert failed is False

    def test_push_left_is_the_mirror_image(self):
        rng = np.random.default_rng(0)
        for _ in range(50):
            s = tuple(rng.uniform(-0.2, 0.2, 4))
            right = cartpole_step(*s, 1)
            left = cartpole_step(*(-v for v in s), 0)
            np.testing.assert_allclose(right[:4], [-v for v in left[:4]], rtol=0, atol=1e-15)

    def test_equals_eqs_5_2_and_5_3(self):
        rng = np.random.default_rng(1)
        for _ in range(200):
            s = tuple(rng.uniform([-2.4, -3, -DEG12, -3], [2.4, 3, DEG12, 3]))
            for action, force in ((0, -10.0), (1, 10.0)):
                np.testing.assert_allclose(cartpole_step(*s, action)[:4], eq_5_2_5_3(*s, force), rtol=1e-12, atol=1e-14)

    def test_gravity_pulls_a_leaning_pole_down(self):
        # Leaning right, no net push over two steps (right then left): theta_dot grows positive.
        s = (0.0, 0.0, 0.1, 0.0)
        s = cartpole_step(*s, 1)[:4]
        s = cartpole_step(*s, 0)[:4]
        assert s[3] > 0

    def test_failure_thresholds(self):
        assert not cartpole_failed(0.0, 0.0)
        assert not cartpole_failed(2.4, DEG12) and not cartpole_failed(-2.4, -DEG12)  # boundary is balanced
        assert cartpole_failed(np.nextafter(2.4, 3), 0.0) and cartpole_failed(-2.41, 0.0)
        assert cartpole_failed(0.0, np.nextafter(DEG12, 1)) and cartpole_failed(0.0, -0.21)
        assert not cartpole_failed(0.0, 0.2094)  # 12 deg = 0.20944 rad

    def test_step_fails_on_the_new_state(self):
        # Cart running right at 1 m/s from 2.39 m crosses 2.4 m in one 0.02 s step.
        assert cartpole_step(2.39, 1.0, 0.0, 0.0, 1)[4] is True
        assert cartpole_step(2.0, 1.0, 0.0, 0.0, 1)[4] is False
        assert cartpole_step(0.0, 0.0, -0.2, -1.0, 1)[4] is True  # -0.2 - 0.02 * (>1) < -12 deg
        assert cartpole_step(-2.39, -1.0, 0.0, 0.0, 0)[4] is True

    def test_reward(self):
        assert cartpole_reward(False) == 0.0
        assert cartpole_reward(True) == -2.0

    def test_random_start(self):
        assert cartpole_random_start(0.0, 0.0, 0.0, 0.0) == (-0.05, -0.05, -0.05, -0.05)
        s = cartpole_random_start(0.5, 0.25, 0.75, np.nextafter(1.0, 0.0))
        np.testing.assert_allclose(s, [0.0, -0.025, 0.025, 0.05], atol=1e-15)
        assert max(s) < 0.05

    @pytest.mark.parametrize("seed", [0, 1])
    def test_agrees_with_gymnasium_step_for_step(self, seed):
        """Random pushes for 400 steps, restarting both from the same random state on failure."""
        gym = gym_semi_implicit()
        gym.reset(seed=seed)
        rng = np.random.default_rng(seed)
        state = tuple(gym.state)
        n_failures = 0
        for t in range(400):
            action = int(rng.integers(2))
            *new, failed = cartpole_step(*state, action)
            _, gym_reward, gym_terminated, _, _ = gym.step(action)
            np.testing.assert_allclose(new, gym.state, rtol=1e-12, atol=1e-15, err_msg=f"step {t}")
            assert failed == gym_terminated
            assert cartpole_reward(failed) == 2.0 * gym_reward  # Gymnasium's Sutton-Barto reward: 0 / -1
            state = tuple(new)
            if failed:
                n_failures += 1
                gym.reset()
                gym.state = rng.uniform(-0.05, 0.05, 4)
                state = tuple(gym.state)
        assert n_failures >= 5  # episodes of random pushes last a few dozen steps

    def test_agrees_with_gymnasium_under_a_balancing_controller(self):
        """Long episode (no failure) under a simple PD rule: the models still coincide."""
        gym = gym_semi_implicit()
        gym.reset(seed=3)
        state = tuple(gym.state)
        for t in range(500):
            action = int(state[2] + 0.5 * state[3] + 0.01 * state[0] + 0.02 * state[1] > 0)
            *new, failed = cartpole_step(*state, action)
            gym.step(action)
            np.testing.assert_allclose(new, gym.state, rtol=1e-12, atol=1e-15, err_msg=f"step {t}")
            assert not failed
            state = tuple(new)

    def test_callable_from_compiled_loop(self):
        @kernel
        def balance(n_steps):
            x, x_dot, theta, theta_dot = 0.0, 0.0, 0.0, 0.0
            total = 0.0
            for _ in range(n_steps):
                action = 1 if theta + 0.5 * theta_dot + 0.01 * x + 0.02 * x_dot > 0.0 else 0
                x, x_dot, theta, theta_dot, failed = cartpole_step(x, x_dot, theta, theta_dot, action)
                total += cartpole_reward(failed)
                if failed:
                    return -1, total
            return n_steps, total

        assert balance(10_000) == (10_000, 0.0)


class TestGym:
    def test_registered(self):
        register_envs()  # idempotent
        assert CARTPOLE_ENV_ID == "amrls/CartPole-v0" and CARTPOLE_ENV_ID in gymnasium.registry
        assert gymnasium.spec(CARTPOLE_ENV_ID).max_episode_steps == 100_000

    @pytest.mark.parametrize("kwargs", [{}, {"random_start": True, "render_mode": "ansi"}])
    def test_check_env(self, kwargs):
        env = gymnasium.make(CARTPOLE_ENV_ID, **kwargs)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            # Unbounded velocities are Gymnasium's own CartPole convention.
            warnings.filterwarnings("ignore", message=".*Box observation space (minimum|maximum) value is")
            check_env(env.unwrapped)

    def test_spaces(self):
        env = CartPoleEnv()
        high = np.array([4.8, np.inf, 2 * DEG12, np.inf])
        assert env.observation_space == gymnasium.spaces.Box(-high, high, dtype=np.float64)
        assert env.action_space == gymnasium.spaces.Discrete(2)

    def test_zero_start_and_steps_equal_kernel(self):
        env = gymnasium.make(CARTPOLE_ENV_ID)
        obs, info = env.reset(seed=0)
        assert obs.dtype == np.float64 and obs.tolist() == [0.0] * 4 and info == {}
        state = (0.0, 0.0, 0.0, 0.0)
        rng = np.random.default_rng(5)
        for _ in range(300):
            action = int(rng.integers(2))
            obs, reward, terminated, truncated, info = env.step(action)
            *expected, failed = cartpole_step(*state, action)
            assert obs.tolist() == expected  # exactly: same compiled function, float64 throughout
            assert (reward, terminated, truncated, info) == (cartpole_reward(failed), failed, False, {})
            state = tuple(expected)
            if terminated:
                assert reward == -2.0
                obs, _ = env.reset()
                state = (0.0, 0.0, 0.0, 0.0)
            else:
                assert reward == 0.0

    def test_random_start_matches_gymnasium_and_is_seeded(self):
        env = CartPoleEnv(random_start=True)
        gym = gymnasium.make("CartPole-v1").unwrapped
        for seed in (0, 1, 2):
            obs, _ = env.reset(seed=seed)
            gym.reset(seed=seed)
            assert obs.tolist() == gym.state.tolist()
            assert np.all(np.abs(obs) <= 0.05)
        first = [env.reset(seed=9)[0].tolist()] + [env.reset()[0].tolist() for _ in range(5)]
        again = [env.reset(seed=9)[0].tolist()] + [env.reset()[0].tolist() for _ in range(5)]
        assert first == again and len({tuple(s) for s in first}) == 6

    def test_state_option(self):
        env = CartPoleEnv()
        obs, _ = env.reset(options={"state": [0.1, -0.2, 0.03, 0.4]})
        assert obs.tolist() == [0.1, -0.2, 0.03, 0.4] and env.state == (0.1, -0.2, 0.03, 0.4)
        with pytest.raises(ValueError, match="4 finite numbers"):
            env.reset(options={"state": [0.0, 0.0, 0.0]})
        with pytest.raises(ValueError, match="4 finite numbers"):
            env.reset(options={"state": [0.0, np.nan, 0.0, 0.0]})
        with pytest.raises(ValueError, match="unknown reset option"):
            env.reset(options={"start": 0})

    def test_invalid_actions_and_order(self):
        env = CartPoleEnv()
        with pytest.raises(ResetNeeded):
            env.step(0)
        env.reset()
        for bad in (2, -1, 1.0, "left", True, None):
            with pytest.raises(ValueError, match=r"invalid action .*0=push left, 1=push right"):
                env.step(bad)
        assert env.step(np.int64(1))[0][1] > 0

    def test_time_limits(self):
        def controller(obs):
            return int(obs[2] + 0.5 * obs[3] + 0.01 * obs[0] + 0.02 * obs[1] > 0)

        env = CartPoleEnv(max_episode_steps=3)
        obs, _ = env.reset()
        truncated = []
        for _ in range(3):
            obs, _, _, trunc, _ = env.step(controller(obs))
            truncated.append(trunc)
        assert truncated == [False, False, True]
        env = gymnasium.make(CARTPOLE_ENV_ID, max_episode_steps=2)
        obs, _ = env.reset(seed=0)
        assert [env.step(controller(obs))[3] for _ in range(2)] == [False, True]

    def test_render_and_bad_arguments(self):
        env = CartPoleEnv(render_mode="ansi")
        assert "not reset" in env.render()
        env.reset()
        env.step(1)
        assert env.render().startswith("x=+0.0039 m")
        with pytest.warns(UserWarning, match="render mode"):
            assert CartPoleEnv().render() is None
        with pytest.raises(ValueError, match="render_mode"):
            CartPoleEnv(render_mode="human")
        for bad in (0, -5, 2.5, True):
            with pytest.raises(ValueError, match="max_episode_steps"):
                CartPoleEnv(max_episode_steps=bad)
