"""Environments: the dissertation's test beds as compiled functions plus Gymnasium wrappers.

So far: the maze world of §5.1 (:mod:`amrls.envs.maze` for the layout and
the compiled dynamics, :mod:`amrls.envs.maze_gym` for ``amrls/Maze-v0``),
the cart-pole of §5.3 (:mod:`amrls.envs.cartpole`) and the mountain car of
§5.4 (:mod:`amrls.envs.mountain_car`), with their Gymnasium wrappers
``amrls/CartPole-v0`` and ``amrls/MountainCar-v0`` in
:mod:`amrls.envs.classic_gym`; the aircraft pitch control of §5.5.1
(:mod:`amrls.envs.pitch`, ``amrls/Pitch-v0``, a :class:`TaskEnv`); the Boeing 747 altitude
control of §5.5.2 (:mod:`amrls.envs.altitude`, ``amrls/Altitude-v0``, a :class:`TaskEnv`); a slippery grid,
the example of a stochastic tabular task (:mod:`amrls.envs.slippery_grid`); the pursuit domain of §5.2
(:mod:`amrls.envs.pursuit`, compiled dynamics and state codings) with its
PettingZoo ``PursuitEnv`` (:mod:`amrls.envs.pursuit_pz`).

Importing this package registers the Gymnasium ids (:func:`register_envs`)
and does nothing else.
"""

from __future__ import annotations

from amrls.envs.maze import (
    ACTION_NAMES,
    DOWN,
    LEFT,
    MAPS_DIR,
    RIGHT,
    GOAL_REWARD,
    STEP_REWARD,
    UP,
    MazeLayout,
    available_mazes,
    cell_number,
    load_maze,
    maze_step,
    random_free_state,
    random_obstacle_state,
)
from amrls.envs.maze_gym import MazeEnv
from amrls.envs.pursuit import (
    PursuitConfig,
    n_observations,
    observe,
    observe_all,
    pursuit_reset,
    pursuit_step,
    pursuit_step_given,
    random_baseline,
    relative_state,
)
from amrls.envs import altitude, cartpole, maze_task, mountain_car, pitch, slippery_grid
from amrls.envs.protocol import TASKS, Task, TaskInfo, check_task, get_task, register_task

# The control tasks of the compiled loop and of TaskEnv (amrls.envs.protocol): one line a task.
for _task_module in (cartpole, mountain_car, pitch, altitude, slippery_grid, maze_task):
    register_task(_task_module)

from amrls.envs.classic_gym import CartPoleEnv, MountainCarEnv, TaskEnv  # noqa: E402 (after the registrations)

__all__ = [
    "ACTION_NAMES",
    "ALTITUDE_ENV_ID",
    "CARTPOLE_ENV_ID",
    "CartPoleEnv",
    "MOUNTAIN_CAR_ENV_ID",
    "PITCH_ENV_ID",
    "MountainCarEnv",
    "TASKS",
    "Task",
    "TaskEnv",
    "TaskInfo",
    "check_task",
    "get_task",
    "register_task",
    "DOWN",
    "LEFT",
    "MAPS_DIR",
    "MAZE_ENV_ID",
    "RIGHT",
    "GOAL_REWARD",
    "STEP_REWARD",
    "UP",
    "MazeEnv",
    "MazeLayout",
    "PursuitConfig",
    "PursuitEnv",
    "available_mazes",
    "cell_number",
    "load_maze",
    "maze_step",
    "n_observations",
    "observe",
    "observe_all",
    "pursuit_reset",
    "pursuit_step",
    "pursuit_step_given",
    "random_baseline",
    "random_free_state",
    "random_obstacle_state",
    "register_envs",
    "relative_state",
]

MAZE_ENV_ID = "amrls/Maze-v0"
CARTPOLE_ENV_ID = "amrls/CartPole-v0"
MOUNTAIN_CAR_ENV_ID = "amrls/MountainCar-v0"
PITCH_ENV_ID = "amrls/Pitch-v0"
ALTITUDE_ENV_ID = "amrls/Altitude-v0"


def __getattr__(name: str):
    # PettingZoo is not a hard dependency: PursuitEnv is imported on first use.
    if name == "PursuitEnv":
        from amrls.envs.pursuit_pz import PursuitEnv

        return PursuitEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def register_envs() -> None:
    """Register ``amrls/Maze-v0``, ``amrls/CartPole-v0``, ``amrls/MountainCar-v0``, ``amrls/Pitch-v0`` and
    ``amrls/Altitude-v0`` (idempotent); every registered task is also ``TaskEnv(NAME)``.

    The maze is chosen with ``gymnasium.make("amrls/Maze-v0", maze=...)``;
    maze episodes are truncated after 10 000 steps. Cart-pole episodes are
    truncated after 100 000 steps (the dissertation's success criterion,
    §5.3.1), mountain car episodes after 10 000
    (:data:`amrls.envs.mountain_car.MAX_EPISODE_STEPS`), pitch episodes after
    :func:`amrls.envs.pitch.success_steps` = 5,500 (a success, §5.5.1).
    ``gymnasium.make("amrls/Pitch-v0", theta0=0.0, theta_ref=0.2)`` is the
    step-command variant (any parameter of :data:`amrls.envs.pitch.PARAMETERS`).
    ``amrls/Altitude-v0`` episodes are truncated after
    :func:`amrls.envs.altitude.success_steps` = 5,000 (a success, §5.5.2); its
    parameters are those of :data:`amrls.envs.altitude.PARAMETERS`.
    """
    import gymnasium

    if MAZE_ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=MAZE_ENV_ID,
            entry_point="amrls.envs.maze_gym:MazeEnv",
            max_episode_steps=10_000,
        )
    if CARTPOLE_ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=CARTPOLE_ENV_ID,
            entry_point="amrls.envs.classic_gym:CartPoleEnv",
            max_episode_steps=100_000,
        )
    if MOUNTAIN_CAR_ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=MOUNTAIN_CAR_ENV_ID,
            entry_point="amrls.envs.classic_gym:MountainCarEnv",
            max_episode_steps=10_000,
        )
    # The flight tasks through the generic TaskEnv; an episode ends at its success length (pitch 5,500 steps,
    # 110 s; altitude 5,000 steps, 100 s).
    for env_id, module in ((PITCH_ENV_ID, pitch), (ALTITUDE_ENV_ID, altitude)):
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point="amrls.envs.classic_gym:TaskEnv",
                kwargs={"task": module.NAME},
                max_episode_steps=module.success_steps(module.DEFAULT_PARAMS),
            )


register_envs()
