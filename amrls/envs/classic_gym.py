"""Gymnasium wrappers of the cart-pole (§5.3) and mountain car (§5.4) test beds.

Both classes are thin shells around the compiled kernels of
:mod:`amrls.envs.cartpole` and :mod:`amrls.envs.mountain_car`: the compiled
run loops and these classes execute the very same transition functions, so
the Python path and the compiled path agree step for step. Registered (see
:func:`amrls.envs.register_envs`) as

* ``amrls/CartPole-v0`` — :class:`CartPoleEnv`, truncated by Gymnasium's
  ``TimeLimit`` after 100 000 steps, the dissertation's success criterion
  ("the pole stays in balance through more than 100,000 continuous steps",
  §5.3.1);
* ``amrls/MountainCar-v0`` — :class:`MountainCarEnv`, truncated after
  :data:`~amrls.envs.mountain_car.MAX_EPISODE_STEPS` = 10 000 steps.

Observations are float64 (Gymnasium's classic-control envs use float32) so
that what a Python agent sees is exactly the state the compiled loop works
on; a feature map (Barto's boxes, tile coding) then puts both in the same
cell even on a boundary.

Example
-------
>>> import gymnasium, amrls.envs
>>> env = gymnasium.make("amrls/CartPole-v0")
>>> obs, info = env.reset(seed=0)            # the zero state of §5.3.1
>>> obs, reward, terminated, truncated, info = env.step(1)  # push right
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from amrls.envs import cartpole as cp
from amrls.envs import mountain_car as mc
from amrls.envs.gym_base import SteppedEnv, reset_options

__all__ = ["CartPoleEnv", "MountainCarEnv"]


def _finite_state(value, size: int, what: str) -> tuple[float, ...]:
    try:
        state = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be {size} numbers, got {value!r}") from None
    if state.shape != (size,) or not np.isfinite(state).all():
        raise ValueError(f"{what} must be {size} finite numbers, got {value!r}")
    return tuple(float(s) for s in state)


class _ClassicControlEnv(SteppedEnv):
    """What the two wrappers add to :class:`~amrls.envs.gym_base.SteppedEnv`: a float state tuple."""

    _state: tuple[float, ...] | None = None

    def _obs(self) -> np.ndarray:
        return np.array(self._state, dtype=np.float64)

    def _start(self, state) -> tuple[np.ndarray, dict[str, Any]]:
        self._begin(tuple(state))
        return self._obs(), {}

    @property
    def state(self) -> tuple[float, ...] | None:
        """The current state tuple (None before the first reset)."""
        return self._state


class CartPoleEnv(_ClassicControlEnv):
    """Cart-pole balancing (§5.3): keep the pole within 12° and the cart within ±2.4 m.

    Observation: ``(x, x_dot, theta, theta_dot)`` as float64 in a
    ``Box(4,)`` with Gymnasium's CartPole bounds — twice the failure
    thresholds for ``x`` (±4.8) and ``theta`` (±24°), unbounded velocities.
    Actions: ``0`` push left (-10 N), ``1`` push right (+10 N)
    (``Discrete(2)``). Reward: 0 while balanced, -2 on the failing step
    (§5.3.1). The episode terminates on failure. Dynamics:
    :func:`amrls.envs.cartpole.cartpole_step` (Eqs. 5.2-5.3, semi-implicit
    Euler with ``TAU = 0.02`` s).

    Parameters
    ----------
    random_start : bool, default False
        Start each episode with every state variable uniform in ``±0.05``
        (Gymnasium's start) instead of the dissertation's zero state.
    max_episode_steps : int, optional
        Truncate episodes after this many steps. For direct construction
        only: ``gymnasium.make`` consumes its own ``max_episode_steps`` and
        applies a ``TimeLimit`` wrapper (100 000 steps for ``amrls/CartPole-v0``).
    render_mode : {"ansi", None}
        ``"ansi"`` makes :meth:`render` return a one-line text description
        of the state.

    Notes
    -----
    ``reset(options={"state": (x, x_dot, theta, theta_dot)})`` starts from a
    given state. Stepping after termination keeps integrating the equations
    (undefined behaviour, as in Gymnasium); call :meth:`reset` instead.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 50}
    action_names = ("push left", "push right")

    def __init__(
        self,
        random_start: bool = False,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
    ) -> None:
        self._configure(render_mode, max_episode_steps)
        self.random_start = bool(random_start)
        high = np.array([2 * cp.X_THRESHOLD, np.inf, 2 * cp.THETA_THRESHOLD, np.inf], dtype=np.float64)
        self.observation_space = spaces.Box(-high, high, dtype=np.float64)
        self.action_space = spaces.Discrete(cp.N_ACTIONS)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode at the zero state (or a random or given one).

        Parameters
        ----------
        seed : int, optional
            Reseeds ``self.np_random`` (the Gymnasium convention).
        options : dict, optional
            ``{"state": (x, x_dot, theta, theta_dot)}`` starts there,
            overriding ``random_start``.
        """
        super().reset(seed=seed)
        options = reset_options(options, "state")
        if "state" in options:
            state = _finite_state(options["state"], 4, "the start state (x, x_dot, theta, theta_dot)")
        elif self.random_start:
            u = self.np_random.random(4)
            state = tuple(float(s) for s in cp.cartpole_random_start(u[0], u[1], u[2], u[3]))
        else:
            state = cp.START_STATE
        return self._start(state)

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply ``action`` through the compiled :func:`~amrls.envs.cartpole.cartpole_step`."""
        action = self._checked_action(action)
        x, x_dot, theta, theta_dot, failed = cp.cartpole_step(*self._state, action)
        self._state = (float(x), float(x_dot), float(theta), float(theta_dot))
        return self._obs(), float(cp.cartpole_reward(failed)), bool(failed), self._truncated(bool(failed)), {}

    def render(self) -> str | None:
        """A one-line description of the state (``"ansi"`` mode)."""
        if not self._can_render():
            return None
        if self._state is None:
            return "cart-pole: not reset"
        x, x_dot, theta, theta_dot = self._state
        return (
            f"x={x:+.4f} m  x_dot={x_dot:+.4f} m/s  theta={np.degrees(theta):+.3f} deg  "
            f"theta_dot={np.degrees(theta_dot):+.3f} deg/s"
        )


class MountainCarEnv(_ClassicControlEnv):
    """Mountain car (§5.4): drive the underpowered car to the top of the right slope, ``x = 0.5``.

    Observation: ``(x, v)`` as float64 in ``Box([-1.2, -0.07], [0.5, 0.07])``
    (Eq. 5.4's bound1 and bound2). Actions: ``0``, ``1``, ``2`` for throttle
    ``-1, 0, +1`` (``Discrete(3)``). Reward: -1 per step, 0 on the step that
    reaches the goal (§5.4.1); the episode terminates there. Start:
    ``x ~ U[-0.6, -0.4]``, ``v = 0`` (Gymnasium's; the dissertation gives
    none). Dynamics: :func:`amrls.envs.mountain_car.mountain_car_step`.

    Parameters
    ----------
    max_episode_steps : int, optional
        Truncate episodes after this many steps. For direct construction
        only: ``gymnasium.make`` consumes its own ``max_episode_steps`` and
        applies a ``TimeLimit`` wrapper (10 000 steps for ``amrls/MountainCar-v0``).
    render_mode : {"ansi", None}
        ``"ansi"`` makes :meth:`render` return a text drawing of the track.

    Notes
    -----
    ``reset(options={"state": (x, v)})`` starts from a given state inside the
    bounds.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 30}
    action_names = ("reverse", "coast", "forward")

    def __init__(self, max_episode_steps: int | None = None, render_mode: str | None = None) -> None:
        self._configure(render_mode, max_episode_steps)
        self.observation_space = spaces.Box(
            np.array([mc.MIN_POSITION, -mc.MAX_SPEED]), np.array([mc.MAX_POSITION, mc.MAX_SPEED]), dtype=np.float64
        )
        self.action_space = spaces.Discrete(mc.N_ACTIONS)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode at ``x ~ U[-0.6, -0.4]``, ``v = 0``.

        Parameters
        ----------
        seed : int, optional
            Reseeds ``self.np_random`` (the Gymnasium convention). One uniform
            number is drawn per reset, as Gymnasium's ``MountainCar`` does, so
            the same seed gives the same start position as Gymnasium.
        options : dict, optional
            ``{"state": (x, v)}`` starts there (inside the observation bounds).
        """
        super().reset(seed=seed)
        options = reset_options(options, "state")
        if "state" in options:
            state = _finite_state(options["state"], 2, "the start state (x, v)")
            if not self.observation_space.contains(np.array(state)):
                raise ValueError(
                    f"start state {state} outside x in [{mc.MIN_POSITION}, {mc.MAX_POSITION}], "
                    f"v in [{-mc.MAX_SPEED}, {mc.MAX_SPEED}]"
                )
        else:
            x, v = mc.mountain_car_start(self.np_random.random())
            state = (float(x), float(v))
        return self._start(state)

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply ``action`` through the compiled :func:`~amrls.envs.mountain_car.mountain_car_step`."""
        action = self._checked_action(action)
        x, v, reached_goal = mc.mountain_car_step(self._state[0], self._state[1], action)
        self._state = (float(x), float(v))
        return (self._obs(), float(mc.mountain_car_reward(reached_goal)), bool(reached_goal),
                self._truncated(bool(reached_goal)), {})

    def render(self) -> str | None:
        """The track from -1.2 to 0.5 with the car as ``C`` and the goal as ``G`` (``"ansi"`` mode)."""
        if not self._can_render():
            return None
        if self._state is None:
            return "mountain car: not reset"
        x, v = self._state
        width = 52
        track = ["_"] * width
        track[-1] = "G"
        track[round((x - mc.MIN_POSITION) / (mc.MAX_POSITION - mc.MIN_POSITION) * (width - 1))] = "C"
        return f"|{''.join(track)}|  x={x:+.4f}  v={v:+.5f}"
