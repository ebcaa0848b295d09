"""Tests of the mountain car (dissertation §5.4, Eq. 5.4): compiled dynamics and Gymnasium wrapper."""

from __future__ import annotations

import math
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.error import ResetNeeded
from gymnasium.utils.env_checker import check_env
from numba import njit

from amrls.envs import MOUNTAIN_CAR_ENV_ID, MountainCarEnv, register_envs
from amrls.envs import mountain_car as mc
from amrls.utils.jit import kernel

# The task protocol's functions (amrls.envs.protocol) at the default parameters, in scalar form.
P = mc.DEFAULT_PARAMS


@kernel
def mountain_car_step(x, v, action):
    return mc.mountain_car_step(P, x, v, action)


@njit
def mountain_car_reward(reached_goal):
    """The protocol's reward of a step that ends at the goal (or below it)."""
    end = np.zeros(2)
    if reached_goal:
        end[0] = mc.GOAL_POSITION
    return mc.reward(P, end, 1, end)


@njit
def mountain_car_start(u):
    state = np.zeros(2)
    mc.initial(P, (np.full(1, u), np.zeros(1, np.int64)), state)
    return state[0], state[1]


def pump(v):
    """Energy-pumping rule: throttle in the direction of motion (reaches the goal in ~100 steps)."""
    return 2 if v >= 0 else 0


class TestConstants:
    def test_eq_5_4_and_setup(self):
        assert (mc.MIN_POSITION, mc.MAX_POSITION, mc.MAX_SPEED) == (-1.2, 0.5, 0.07)
        assert (mc.FORCE, mc.GRAVITY, mc.GOAL_POSITION) == (0.001, 0.0025, 0.5)
        assert (mc.STEP_REWARD, mc.GOAL_REWARD) == (-1.0, 0.0)
        assert (mc.START_LOW, mc.START_HIGH, mc.MAX_EPISODE_STEPS) == (-0.6, -0.4, 10_000)
        assert (mc.REVERSE, mc.COAST, mc.FORWARD, mc.N_ACTIONS) == (0, 1, 2, 3)


class TestDynamics:
    @pytest.mark.parametrize("x, v", [(-0.5, 0.0), (-0.9, 0.03), (0.2, -0.04), (-0.3, 0.06)])
    @pytest.mark.parametrize("action", [0, 1, 2])
    def test_hand_computed_steps(self, x, v, action):
        v_new = v + 0.001 * (action - 1) - 0.0025 * math.cos(3 * x)
        x_new = x + v_new  # the NEW velocity moves the car
        got = mountain_car_step(x, v, action)
        assert got[0] == pytest.approx(x_new, abs=1e-15) and got[1] == pytest.approx(v_new, abs=1e-15)
        assert got[2] is False

    def test_one_step_from_the_bottom_by_hand(self):
        x, v, goal = mountain_car_step(-0.5, 0.0, 2)
        # cos(-1.5) = 0.0707372...: gravity barely opposes the throttle there.
        assert v == pytest.approx(0.001 - 0.0025 * 0.0707372016677029, abs=1e-15)
        assert v == pytest.approx(0.000823156995830743, abs=1e-15)
        assert x == pytest.approx(-0.5 + 0.000823156995830743, abs=1e-15) and goal is False
        # Coasting at the valley floor (cos(3x) = 0 at x = -pi/6): nothing happens.
        x, v, _ = mountain_car_step(-math.pi / 6, 0.0, 1)
        assert x == pytest.approx(-math.pi / 6, abs=1e-15) and v == pytest.approx(0.0, abs=1e-15)

    def test_velocity_bound(self):
        # cos(-3) < 0: gravity helps; 0.0699 + 0.001 + 0.00247 > 0.07.
        assert mountain_car_step(-1.0, 0.0699, 2)[1] == 0.07
        assert mountain_car_step(0.0, -0.0699, 0)[1] == -0.07

    def test_left_wall_stops_the_car(self):
        x, v, goal = mountain_car_step(-1.19, -0.03, 0)
        assert (x, v, goal) == (-1.2, 0.0, False)
        # At the wall with v = 0, gravity pushes right even in reverse: no reset, the car moves off.
        x, v, _ = mountain_car_step(-1.2, 0.0, 0)
        assert v == pytest.approx(-0.001 - 0.0025 * math.cos(-3.6)) and v > 0 and x > -1.2
        # A positive velocity is never zeroed.
        x, v, _ = mountain_car_step(-1.2, 0.01, 1)
        assert v > 0 and x > -1.2

    def test_goal_and_reward(self):
        x, v, goal = mountain_car_step(0.49, 0.02, 2)
        assert x == 0.5 and goal is True  # bound1 clips at the goal
        assert v == pytest.approx(0.02 + 0.001 - 0.0025 * math.cos(1.47))
        assert mountain_car_reward(goal) == 0.0
        x, v, goal = mountain_car_step(0.45, 0.01, 1)
        assert x < 0.5 and goal is False and mountain_car_reward(goal) == -1.0
        # Starting at the top (e.g. a given start state), any step that stays there is a goal step.
        assert mountain_car_step(0.5, 0.07, 1)[::2] == (0.5, True)

    def test_start(self):
        assert mountain_car_start(0.0) == (-0.6, 0.0)
        x, v = mountain_car_start(np.nextafter(1.0, 0.0))
        assert -0.4 - 1e-12 < x < -0.4 + 1e-12 and v == 0.0
        assert mountain_car_start(0.5)[0] == pytest.approx(-0.5)

    @pytest.mark.parametrize("seed", [0, 1, 2])
    def test_agrees_with_gymnasium_step_for_step(self, seed):
        """Same start, same random actions: identical (x, v) while both stay below the goal."""
        gym = gymnasium.make("MountainCar-v0").unwrapped
        gym.reset(seed=seed)
        rng = np.random.default_rng(seed)
        x, v = gym.state
        n_wall = 0
        for t in range(500):
            action = int(rng.integers(3))
            x, v, goal = mountain_car_step(x, v, action)
            _, _, gym_terminated, _, _ = gym.step(action)
            assert (x, v) == pytest.approx(tuple(gym.state), abs=1e-15), f"step {t}"
            assert goal is False and gym_terminated is False
            n_wall += x == -1.2
        # Random actions do not reach the goal; start the second half near the left wall.
        gym.state = np.array([-1.15, -0.05])
        x, v = -1.15, -0.05
        for t in range(300):
            action = int(rng.integers(3))
            x, v, _ = mountain_car_step(x, v, action)
            gym.step(action)
            assert (x, v) == pytest.approx(tuple(gym.state), abs=1e-15), f"wall phase, step {t}"
            n_wall += x == -1.2
        assert n_wall >= 1  # the left-wall reset was exercised

    @pytest.mark.parametrize("seed", [0, 1, 2, 3])
    def test_agrees_with_gymnasium_up_to_the_goal(self, seed):
        """Energy pumping reaches the goal: same trajectory, same terminating step."""
        gym = gymnasium.make("MountainCar-v0").unwrapped
        gym.reset(seed=seed)
        x, v = gym.state
        for t in range(1000):
            action = pump(v)
            x, v, goal = mountain_car_step(x, v, action)
            _, gym_reward, gym_terminated, _, _ = gym.step(action)
            assert goal == gym_terminated, f"step {t}"
            assert v == pytest.approx(gym.state[1], abs=1e-15)
            if goal:
                assert x == 0.5 and gym.state[0] >= 0.5  # Gymnasium bounds x at 0.6, we at 0.5
                assert (mountain_car_reward(goal), gym_reward) == (0.0, -1.0)
                break
            assert x == pytest.approx(gym.state[0], abs=1e-15)
            assert mountain_car_reward(goal) == gym_reward == -1.0
        else:
            pytest.fail("the pumping policy never reached the goal")
        assert 50 < t < 200

    def test_callable_from_compiled_loop(self):
        @kernel
        def episode(u, max_steps):
            x, v = mountain_car_start(u)
            total = 0.0
            for t in range(max_steps):
                action = 2 if v >= 0.0 else 0
                x, v, goal = mountain_car_step(x, v, action)
                total += mountain_car_reward(goal)
                if goal:
                    return t + 1, total
            return -1, total

        steps, total = episode(0.5, 10_000)
        assert 50 < steps < 200 and total == -(steps - 1)


class TestGym:
    def test_registered(self):
        register_envs()  # idempotent
        assert MOUNTAIN_CAR_ENV_ID == "amrls/MountainCar-v0" and MOUNTAIN_CAR_ENV_ID in gymnasium.registry
        assert gymnasium.spec(MOUNTAIN_CAR_ENV_ID).max_episode_steps == 10_000

    @pytest.mark.parametrize("kwargs", [{}, {"render_mode": "ansi"}])
    def test_check_env(self, kwargs):
        env = gymnasium.make(MOUNTAIN_CAR_ENV_ID, **kwargs)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            check_env(env.unwrapped)

    def test_spaces(self):
        env = MountainCarEnv()
        assert env.observation_space == gymnasium.spaces.Box(
            np.array([-1.2, -0.07]), np.array([0.5, 0.07]), dtype=np.float64
        )
        assert env.action_space == gymnasium.spaces.Discrete(3)

    def test_start_matches_gymnasium_and_is_seeded(self):
        env = MountainCarEnv()
        gym = gymnasium.make("MountainCar-v0").unwrapped
        for seed in (0, 1, 2):
            obs, info = env.reset(seed=seed)
            gym.reset(seed=seed)
            assert obs.dtype == np.float64 and info == {}
            assert obs.tolist() == gym.state.tolist()
            assert -0.6 <= obs[0] < -0.4 and obs[1] == 0.0
        first = [env.reset(seed=4)[0][0]] + [env.reset()[0][0] for _ in range(5)]
        again = [env.reset(seed=4)[0][0]] + [env.reset()[0][0] for _ in range(5)]
        assert first == again and len(set(first)) == 6

    def test_episode_equals_kernel(self):
        env = gymnasium.make(MOUNTAIN_CAR_ENV_ID)
        obs, _ = env.reset(seed=7)
        x, v = obs
        for _ in range(1000):
            action = pump(v)
            obs, reward, terminated, truncated, info = env.step(action)
            x, v, goal = mountain_car_step(x, v, action)
            assert obs.tolist() == [x, v]  # exactly: same compiled function, float64 throughout
            assert (reward, terminated, truncated, info) == (mountain_car_reward(goal), goal, False, {})
            if terminated:
                assert obs[0] == 0.5 and reward == 0.0
                break
            assert reward == -1.0
        else:
            pytest.fail("never reached the goal")

    def test_state_option(self):
        env = MountainCarEnv()
        obs, _ = env.reset(options={"state": (-1.19, -0.03)})
        assert obs.tolist() == [-1.19, -0.03] and env.state == (-1.19, -0.03)
        assert env.step(0)[0].tolist() == [-1.2, 0.0]
        with pytest.raises(ValueError, match="outside"):
            env.reset(options={"state": (0.6, 0.0)})
        with pytest.raises(ValueError, match="outside"):
            env.reset(options={"state": (0.0, 0.08)})
        with pytest.raises(ValueError, match="2 finite numbers"):
            env.reset(options={"state": (0.0, 0.0, 0.0)})
        with pytest.raises(ValueError, match="unknown reset option"):
            env.reset(options={"low": -0.5})

    def test_invalid_actions_and_order(self):
        env = MountainCarEnv()
        with pytest.raises(ResetNeeded):
            env.step(1)
        env.reset(seed=0)
        for bad in (3, -1, 2.0, "forward", False, None):
            with pytest.raises(ValueError, match=r"invalid action .*0=reverse, 1=coast, 2=forward"):
                env.step(bad)
        env.step(np.int64(2))

    def test_time_limits(self):
        env = MountainCarEnv(max_episode_steps=3)
        env.reset(seed=0)
        assert [env.step(1)[3] for _ in range(3)] == [False, False, True]
        env = gymnasium.make(MOUNTAIN_CAR_ENV_ID, max_episode_steps=2)
        env.reset(seed=0)
        assert [env.step(1)[3] for _ in range(2)] == [False, True]

    def test_render_and_bad_arguments(self):
        env = MountainCarEnv(render_mode="ansi")
        assert "not reset" in env.render()
        env.reset(options={"state": (-1.2, 0.0)})
        text = env.render()
        assert text.startswith("|C") and "G|" in text and "x=-1.2000" in text
        env.reset(options={"state": (0.5, 0.0)})
        assert "_C|" in env.render()
        with pytest.warns(UserWarning, match="render mode"):
            assert MountainCarEnv().render() is None
        with pytest.raises(ValueError, match="render_mode"):
            MountainCarEnv(render_mode="rgb_array")
        with pytest.raises(ValueError, match="max_episode_steps"):
            MountainCarEnv(max_episode_steps=0)
