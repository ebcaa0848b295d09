"""What every amrls Gymnasium wrapper shares: input checks, the step count, the ansi-render guard.

The maze (:mod:`amrls.envs.maze_gym`), cart-pole and mountain car
(:mod:`amrls.envs.classic_gym`) wrap compiled dynamics in the same way; the
checks here give them the same one-line errors for the same bad inputs.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded

__all__ = ["SteppedEnv", "check_max_episode_steps", "check_render_mode", "reset_options"]


def check_render_mode(render_mode, metadata) -> None:
    if render_mode is not None and render_mode not in metadata["render_modes"]:
        raise ValueError(
            f"render_mode {render_mode!r} not supported; choose one of {metadata['render_modes']} or None"
        )


def check_max_episode_steps(max_episode_steps) -> int | None:
    if max_episode_steps is None:
        return None
    if (
        isinstance(max_episode_steps, (bool, np.bool_))
        or not isinstance(max_episode_steps, (int, np.integer))
        or max_episode_steps < 1
    ):
        raise ValueError(f"max_episode_steps must be a positive integer or None, got {max_episode_steps!r}")
    return int(max_episode_steps)


def reset_options(options: dict[str, Any] | None, key: str) -> dict[str, Any]:
    """``reset``'s options as a dict (``{}`` for None); a key other than ``key`` is an error."""
    options = options or {}
    unknown = set(options) - {key}
    if unknown:
        raise ValueError(f"unknown reset option(s) {sorted(unknown)}; the only option is {key!r}")
    return options


def _check_action(action, space: spaces.Discrete, names: tuple[str, ...]) -> int:
    if isinstance(action, (bool, np.bool_)) or not space.contains(action):
        raise ValueError(
            f"invalid action {action!r}: expected an integer in [0, {space.n}) "
            f"({', '.join(f'{a}={name}' for a, name in enumerate(names))})"
        )
    return int(action)


class SteppedEnv(gymnasium.Env):
    """A Gymnasium env over compiled dynamics; subclasses set ``action_names`` and ``metadata``.

    It keeps the current state (None before the first reset) and the number
    of steps since the reset, for the optional ``max_episode_steps``.
    """

    action_names: tuple[str, ...] = ()
    _state: Any = None
    _elapsed_steps = 0
    max_episode_steps: int | None = None

    def _configure(self, render_mode, max_episode_steps) -> None:
        """Check and keep the two constructor arguments every wrapper takes."""
        check_render_mode(render_mode, self.metadata)
        self.max_episode_steps = check_max_episode_steps(max_episode_steps)
        self.render_mode = render_mode

    def _begin(self, state) -> None:
        self._state = state
        self._elapsed_steps = 0

    def _checked_action(self, action) -> int:
        if self._state is None:
            raise ResetNeeded("call reset() before step()")
        return _check_action(action, self.action_space, self.action_names)

    def _truncated(self, terminated: bool) -> bool:
        """Count the step; with ``max_episode_steps`` set, truncate a non-terminal step that reaches it."""
        self._elapsed_steps += 1
        return bool(self.max_episode_steps is not None and self._elapsed_steps >= self.max_episode_steps
                    and not terminated)

    def _can_render(self) -> bool:
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without a render mode; create the env with render_mode='ansi'")
            return False
        return True
