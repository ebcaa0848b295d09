"""Gymnasium wrapper of the maze world of dissertation §5.1 (Fig. 5.1).

:class:`MazeEnv` is a thin shell around :func:`amrls.envs.maze.maze_step`: the
compiled run loop and this class execute the very same transition function,
so results from the slow Python path and the fast compiled path agree step
for step. Registered as ``amrls/Maze-v0`` (see :func:`amrls.envs.register_envs`)
with a 10 000-step time limit applied by Gymnasium's ``TimeLimit`` wrapper.

Example
-------
>>> import gymnasium, amrls.envs
>>> env = gymnasium.make("amrls/Maze-v0", maze="dyna6x9")
>>> obs, info = env.reset(seed=0)
>>> obs, reward, terminated, truncated, info = env.step(2)  # right
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

from amrls.envs.gym_base import SteppedEnv, reset_options
from amrls.envs.maze import (
    ACTION_NAMES,
    DEFAULT_MAZE,
    GOAL_REWARD,
    STEP_REWARD,
    MazeLayout,
    load_maze,
    maze_step,
    random_free_state,
)

__all__ = ["MazeEnv"]


class MazeEnv(SteppedEnv):
    """Maze world (§5.1): reach the goal cell in as few steps as possible.

    Observation: the state index, ``row_from_bottom * width + col``
    (``Discrete(n_states)``; on the 10x10 maze, cell number of Fig. 5.1
    minus one). Actions: ``0`` left, ``1`` down, ``2`` right, ``3`` up
    (``Discrete(4)``); a move into a wall, the border or a blocked cell
    leaves the agent in place. Reward: ``goal_reward`` for the step into the
    goal, ``step_reward`` otherwise (both -1 by default). The episode
    terminates at the goal.

    Parameters
    ----------
    maze : str, path or MazeLayout, default "amrls10x10"
        A packaged map name (``"amrls10x10"``, ``"dyna6x9"``), a map file, or
        a layout.
    random_start : bool, default False
        Start each episode in a uniformly random unblocked non-goal cell
        ("from a randomly given initial state", §5.1.1) instead of the map's
        ``S`` cell.
    max_episode_steps : int, optional
        Truncate episodes after this many steps. For direct construction
        only: ``gymnasium.make`` consumes its own ``max_episode_steps`` and
        applies a ``TimeLimit`` wrapper (10 000 steps for ``amrls/Maze-v0``).
    step_reward, goal_reward : float, default -1 and -1
        The rewards (:data:`amrls.envs.maze.STEP_REWARD`, :data:`~amrls.envs.maze.GOAL_REWARD`).
    render_mode : {"ansi", None}
        ``"ansi"`` makes :meth:`render` return the maze drawing with the
        agent as ``@``.
    """

    # render_fps is only read by Gymnasium's checker and video wrappers; without
    # it check_env warns. 4 is FrozenLake's value.
    metadata = {"render_modes": ["ansi"], "render_fps": 4}
    action_names = ACTION_NAMES

    def __init__(
        self,
        maze: str | Path | MazeLayout = DEFAULT_MAZE,
        random_start: bool = False,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        step_reward: float = STEP_REWARD,
        goal_reward: float = GOAL_REWARD,
    ) -> None:
        self._configure(render_mode, max_episode_steps)
        if not (np.isfinite(step_reward) and np.isfinite(goal_reward)):
            raise ValueError(f"rewards must be finite numbers, got {step_reward!r} and {goal_reward!r}")
        self.step_reward, self.goal_reward = float(step_reward), float(goal_reward)
        self.layout = maze if isinstance(maze, MazeLayout) else load_maze(maze)
        self.random_start = bool(random_start)
        self.observation_space = spaces.Discrete(self.layout.n_states)
        self.action_space = spaces.Discrete(self.layout.n_actions)
        # The layout's arrays are read-only; obstacles change a private copy.
        self._blocked = self.layout.blocked.copy()

    # ------------------------------------------------------------------ API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[int, dict[str, Any]]:
        """Start an episode.

        Parameters
        ----------
        seed : int, optional
            Reseeds ``self.np_random`` (the Gymnasium convention).
        options : dict, optional
            ``{"start": state}`` starts in the given unblocked, non-goal
            state, overriding the map's start and ``random_start``.
        """
        super().reset(seed=seed)
        options = reset_options(options, "start")
        if "start" in options:
            start = self.layout.validate_state(options["start"])
            if self._blocked[start] or start == self.layout.goal:
                raise ValueError(f"start state {start} is blocked or is the goal")
        elif self.random_start:
            start = int(random_free_state(self._blocked, self.layout.goal, self.np_random.random()))
            if start < 0:
                raise RuntimeError("no free non-goal cell to start from: every cell but the goal is blocked")
        else:
            start = self.layout.start
            if self._blocked[start]:
                raise RuntimeError(f"the start state {start} is blocked")
        self._begin(start)
        return start, {}

    def step(self, action) -> tuple[int, float, bool, bool, dict[str, Any]]:
        """Apply ``action`` through the compiled :func:`~amrls.envs.maze.maze_step`."""
        action = self._checked_action(action)
        new_state, reward, terminated = maze_step(
            self.layout.next_state, self._blocked, self.layout.goal, self._state, action,
            self.step_reward, self.goal_reward,
        )
        self._state = int(new_state)
        return self._state, float(reward), bool(terminated), self._truncated(bool(terminated)), {}

    def render(self) -> str | None:
        """The maze drawing (``"ansi"`` mode) with the agent drawn as ``@``."""
        if not self._can_render():
            return None
        return self.layout.render(agent=self._state, blocked=self._blocked)

    # ------------------------------------------------------------ obstacles
    @property
    def state(self) -> int | None:
        """Current state (None before the first reset)."""
        return self._state

    @property
    def blocked(self) -> np.ndarray:
        """Current blocked cells: the map's plus added obstacles (a copy)."""
        return self._blocked.copy()

    def add_obstacle(self, state: int) -> None:
        """Block a cell from now on, e.g. the noise obstacle of Fig. 5.3.

        The map's start cell and the goal cannot be blocked. Blocking the
        cell the agent stands on is allowed: it can still move out, but
        cannot come back.
        """
        state = self.layout.validate_state(state)
        if state in (self.layout.start, self.layout.goal):
            raise ValueError(f"cannot put an obstacle on the start or goal state ({state})")
        self._blocked[state] = True

    def clear_obstacles(self) -> None:
        """Remove every added obstacle (the map's own ``#`` cells stay)."""
        self._blocked[:] = self.layout.blocked
