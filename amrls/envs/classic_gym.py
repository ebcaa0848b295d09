"""Gymnasium wrappers of the cart-pole (§5.3) and mountain car (§5.4) test beds.

Both classes are :class:`TaskEnv` — the Gymnasium env of any task that
follows the task protocol (:mod:`amrls.envs.protocol`) — over the task modules
:mod:`amrls.envs.cartpole` and :mod:`amrls.envs.mountain_car`: the compiled
run loops and these classes execute the very same protocol functions, so the
Python path and the compiled path agree step for step. Registered (see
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
from amrls.envs.protocol import Task, get_task, reset_once, step_once

__all__ = ["CartPoleEnv", "MountainCarEnv", "TaskEnv"]


def _finite_state(value, size: int, what: str) -> np.ndarray:
    try:
        state = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be {size} numbers, got {value!r}") from None
    if state.shape != (size,) or not np.isfinite(state).all():
        raise ValueError(f"{what} must be {size} finite numbers, got {value!r}")
    return state.copy()


def _spawned_stream(np_random: np.random.Generator) -> np.ndarray:
    """An amrls stream (:mod:`amrls.utils.rng`) from a child of ``np_random``'s seed sequence: ``np_random``
    itself draws nothing for it."""
    child = np_random.bit_generator.seed_seq.spawn(1)[0]
    stream = child.generate_state(4, np.uint64)
    if not stream.any():
        stream[0] = 1  # xoshiro must not start from the all-zero state
    return stream


class TaskEnv(SteppedEnv):
    """The Gymnasium env of a registered task (:mod:`amrls.envs.protocol`).

    Observation: the task's ``observation`` as float64 in a ``Box`` with the
    task's ``observation_bounds``, or the cell number (an int) in
    ``Discrete(n)`` for a task with ``observation_cells``; actions
    ``Discrete(N_ACTIONS)``. A task with ``initial_draws`` starts from that many
    uniform numbers of ``self.np_random`` (Gymnasium's seeding: the same seed,
    Gymnasium's start); the rest of the task's draws (another start, a
    stochastic transition) come from an amrls stream spawned from
    ``self.np_random``'s seed sequence, so they follow ``reset(seed=...)`` and
    leave ``self.np_random``'s own numbers as they were. Each ``step`` is one
    compiled call of the protocol's transition, observation, reward and
    terminal.

    Parameters
    ----------
    task : str or Task
        A registered task name, or a :class:`~amrls.envs.protocol.Task` (a
        parameter variant).
    max_episode_steps : int, optional
        Truncate episodes after this many steps (``gymnasium.make`` applies its
        own ``TimeLimit`` instead).
    render_mode : {"ansi", None}
    **params
        Parameter overrides by name (``TaskEnv("cartpole", pole_mass=0.2)``).

    ``reset(options={"state": [...]})`` starts from a given state.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 50}

    def __init__(self, task: str | Task = "cartpole", max_episode_steps: int | None = None,
                 render_mode: str | None = None, **params) -> None:
        self._configure(render_mode, max_episode_steps)
        if isinstance(task, Task):
            if params:
                raise ValueError("give parameter overrides or a Task, not both")
            self.task = task
        else:
            self.task = get_task(task).make(**params)
        self.info = self.task.info
        self.action_names = self.info.action_names
        cells = self.info.observation_cells(self.task)
        if cells is None:
            low, high = self.info.observation_bounds(self.task)
            self.observation_space = spaces.Box(low, high, dtype=np.float64)
        else:
            self.observation_space = spaces.Discrete(cells)
        self.action_space = spaces.Discrete(self.info.n_actions)
        self._rng = None
        self._now = np.zeros(self.info.state_size)
        self._next = np.zeros(self.info.state_size)
        self._obs_buffer = np.zeros(self.info.obs_size)

    def _check_start(self, state: np.ndarray) -> None:
        """Hook: refuse a given start state (subclasses)."""

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode at the task's start state (or at ``options["state"]``).

        ``seed`` reseeds ``self.np_random`` (the Gymnasium convention).
        """
        super().reset(seed=seed)
        if seed is not None or self._rng is None:
            self._rng = _spawned_stream(self.np_random)
        options = reset_options(options, "state")
        if "state" in options:
            given = _finite_state(options["state"], self.info.state_size, "the start state")
            self._check_start(given)
            self._now[:] = given
            self.info.module.observation(self.task.params, self._now, self._obs_buffer)
        elif self.info.drawn_start:
            draws = int(self.info.module.initial_draws(self.task.params))
            reset_once(self.task, self.np_random.random(draws), self._now, self._obs_buffer)
        else:
            reset_once(self.task, self._rng, self._now, self._obs_buffer)
        self._begin(self._now)
        return self._observation(), {}

    def _observation(self):
        if isinstance(self.observation_space, spaces.Discrete):
            return int(self._obs_buffer[0])
        return self._obs_buffer.copy()

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply ``action`` through the task's compiled protocol functions."""
        action = self._checked_action(action)
        reward, terminated = step_once(self.task, self._now, action, self._next, self._obs_buffer, self._rng)
        self._now, self._next = self._next, self._now
        self._state = self._now
        terminated = bool(terminated)
        return self._observation(), float(reward), terminated, self._truncated(terminated), {}

    @property
    def state(self) -> tuple[float, ...] | None:
        """The current state tuple (None before the first reset)."""
        return None if self._state is None else tuple(float(v) for v in self._state)

    def render(self) -> str | None:
        """The state as ``name=value`` pairs (``"ansi"`` mode)."""
        if not self._can_render():
            return None
        if self._state is None:
            return f"{self.info.name}: not reset"
        return self._describe(self.state)

    def _describe(self, state) -> str:
        return "  ".join(f"s{j}={v:+.4f}" for j, v in enumerate(state))


class CartPoleEnv(TaskEnv):
    """Cart-pole balancing (§5.3): keep the pole within 12° and the cart within ±2.4 m.

    Observation: ``(x, x_dot, theta, theta_dot)`` as float64 in a
    ``Box(4,)`` with Gymnasium's CartPole bounds — twice the failure
    thresholds for ``x`` (±4.8) and ``theta`` (±24°), unbounded velocities.
    Actions: ``0`` push left (-10 N), ``1`` push right (+10 N)
    (``Discrete(2)``). Reward: 0 while balanced, -2 on the failing step
    (§5.3.1). The episode terminates on failure. Dynamics:
    :mod:`amrls.envs.cartpole` (Eqs. 5.2-5.3, semi-implicit Euler with
    ``TAU = 0.02`` s).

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

    def __init__(self, random_start: bool = False, max_episode_steps: int | None = None,
                 render_mode: str | None = None) -> None:
        self.random_start = bool(random_start)
        super().__init__(cp.NAME, max_episode_steps, render_mode, random_start=float(self.random_start))

    def _describe(self, state) -> str:
        x, x_dot, theta, theta_dot = state
        return (
            f"x={x:+.4f} m  x_dot={x_dot:+.4f} m/s  theta={np.degrees(theta):+.3f} deg  "
            f"theta_dot={np.degrees(theta_dot):+.3f} deg/s"
        )


class MountainCarEnv(TaskEnv):
    """Mountain car (§5.4): drive the underpowered car to the top of the right slope, ``x = 0.5``.

    Observation: ``(x, v)`` as float64 in ``Box([-1.2, -0.07], [0.5, 0.07])``
    (Eq. 5.4's bound1 and bound2). Actions: ``0``, ``1``, ``2`` for throttle
    ``-1, 0, +1`` (``Discrete(3)``). Reward: -1 per step, 0 on the step that
    reaches the goal (§5.4.1); the episode terminates there. Start:
    ``x ~ U[-0.6, -0.4]``, ``v = 0`` (Gymnasium's; the dissertation gives
    none), one uniform number per reset as Gymnasium's ``MountainCar`` draws,
    so the same seed gives the same start. Dynamics: :mod:`amrls.envs.mountain_car`.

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

    def __init__(self, max_episode_steps: int | None = None, render_mode: str | None = None) -> None:
        super().__init__(mc.NAME, max_episode_steps, render_mode)

    def _check_start(self, state: np.ndarray) -> None:
        if not self.observation_space.contains(state):
            raise ValueError(
                f"start state {tuple(float(s) for s in state)} outside x in [{mc.MIN_POSITION}, {mc.MAX_POSITION}], "
                f"v in [{-mc.MAX_SPEED}, {mc.MAX_SPEED}]"
            )

    def _describe(self, state) -> str:
        """The track from -1.2 to 0.5 with the car as ``C`` and the goal as ``G``."""
        x, v = state
        width = 52
        track = ["_"] * width
        track[-1] = "G"
        track[round((x - mc.MIN_POSITION) / (mc.MAX_POSITION - mc.MIN_POSITION) * (width - 1))] = "C"
        return f"|{''.join(track)}|  x={x:+.4f}  v={v:+.5f}"
