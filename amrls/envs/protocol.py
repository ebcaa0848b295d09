"""The task protocol: what a control task module exports, and the registry that dispatches on it.

A task is a module (``amrls.envs.cartpole``, ``amrls.envs.mountain_car``, or a
user's own) that exports, in the spirit of Gymnasium's functional env
(``gymnasium.experimental.functional.FuncEnv``), compiled functions over a
float64 *parameter array* ``params`` and a float64 *state array*:

``initial_draws(params) -> int``
    how many uniform numbers ``u ~ U[0, 1)`` :func:`initial` reads (0 for a
    fixed start); the caller draws them — the compiled loops from each run's
    own stream, the Gymnasium wrapper from ``env.np_random`` — so a random
    start is the same function on both paths.
``initial(params, u, state)``
    writes the start state into ``state``.
``transition(params, state, action, next_state)``
    writes the state one step later (deterministic dynamics).
``observation(params, state, obs)``
    writes what the agent sees into ``obs``.
``reward(params, state, action, next_state) -> float``
``terminal(params, state) -> bool``
    the episode ends in ``state`` (failure or goal).

and, as plain Python values: ``NAME``; ``PARAMETERS``, an ordered mapping of
parameter names to default values (the parameter array is their values, in
order); ``STATE_SIZE``, ``OBS_SIZE``, ``N_ACTIONS`` and ``ACTION_NAMES``;
``observation_bounds(params) -> (low, high)`` for the Gymnasium ``Box``;
``SUCCESS``, how an episode succeeds (:data:`SUCCESS_KINDS`); and
``default_features()``, the :class:`~amrls.features.FeatureMap` the task is
learned with when none is given.

:func:`register_task` (one line) checks a module against this list and adds it
to :data:`TASKS`; the compiled control loop (:mod:`amrls.runner.control`) and
the Gymnasium wrapper (:class:`amrls.envs.task_env.TaskEnv`) then run it with no
edit anywhere else.

How the compiled code finds a task's functions
----------------------------------------------
numba cannot cache a function that takes another compiled function as an
argument, and an integer task code would need a dispatch table edited for
every new task. Instead a task travels into compiled code as a :class:`Task`
— its parameter array plus its name — whose numba type, :class:`TaskType`,
carries the name and a fingerprint of the module's source. The generic
functions below (:func:`task_reset`, :func:`task_step`, …) are numba
``overload``s that look the name up in :data:`TASKS` *at compile time*, so each
task gets its own specialised, inlined machine code, cached on disk like every
other kernel; editing a task module changes the fingerprint, hence the type,
hence the compiled code. An unregistered name is a ``ValueError`` in Python
(:func:`get_task`) and a typing error in compiled code: it never falls through
to another task.
"""

from __future__ import annotations

import hashlib
import inspect
import types as pytypes
from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.core.errors import TypingError
from numba.extending import (
    NativeValue,
    make_attribute_wrapper,
    models,
    overload,
    register_model,
    typeof_impl,
    unbox,
)

__all__ = [
    "PROTOCOL_FUNCTIONS",
    "PROTOCOL_VALUES",
    "SUCCESS_KINDS",
    "TASKS",
    "Task",
    "TaskInfo",
    "TaskType",
    "get_task",
    "register_task",
    "task_initial_draws",
    "task_observe",
    "task_reset",
    "task_sizes",
    "task_step",
]

PROTOCOL_FUNCTIONS = ("initial_draws", "initial", "transition", "observation", "reward", "terminal")
"""The compiled functions every task module exports (module docstring)."""
PROTOCOL_VALUES = ("NAME", "PARAMETERS", "STATE_SIZE", "OBS_SIZE", "N_ACTIONS", "ACTION_NAMES", "SUCCESS",
                   "observation_bounds", "default_features")
"""The plain Python names every task module exports."""

SUCCESS_KINDS = {
    "goal": "the episode terminates (reaches the goal) before it is cut",
    "balance": "the episode lasts the run's success_steps steps without terminating (failing)",
}
"""How an episode of a task succeeds; a task module's ``SUCCESS`` is one of these keys."""

TASKS: dict[str, "TaskInfo"] = {}
"""Registered tasks by name (:func:`register_task`)."""


# --------------------------------------------------------------------------
# The registry (Python side)
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class TaskInfo:
    """A registered task: its module's protocol names, checked once."""

    name: str
    module: pytypes.ModuleType
    parameters: tuple[tuple[str, float], ...]
    state_size: int
    obs_size: int
    n_actions: int
    action_names: tuple[str, ...]
    success: str
    fingerprint: str

    @property
    def functions(self) -> Mapping[str, Callable]:
        """The module's compiled protocol functions by name."""
        return {fn: getattr(self.module, fn) for fn in PROTOCOL_FUNCTIONS}

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.parameters)

    def make(self, params: Mapping[str, float] | None = None, **options: float) -> "Task":
        """A :class:`Task` with the default parameters, overridden by ``params`` and ``options`` (by name)."""
        values = dict(self.parameters)
        for key, value in {**(params or {}), **options}.items():
            if key not in values:
                raise ValueError(f"task {self.name!r} has no parameter {key!r}; "
                                 f"its parameters: {', '.join(self.parameter_names)}")
            try:
                number = float(value)
            except (TypeError, ValueError, OverflowError):
                raise ValueError(f"task {self.name!r}: parameter {key!r} must be a number, got {value!r}") from None
            if not np.isfinite(number):
                raise ValueError(f"task {self.name!r}: parameter {key!r} must be finite, got {value!r}")
            values[key] = number
        return Task(self.name, self.fingerprint, np.array(list(values.values()), dtype=np.float64))

    def observation_bounds(self, task: "Task") -> tuple[np.ndarray, np.ndarray]:
        low, high = self.module.observation_bounds(task.params)
        return np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)

    def default_features(self):
        return self.module.default_features()


class Task:
    """A task's parameter array, tagged with the registered task it belongs to.

    This is what compiled code receives: its numba type is
    :class:`TaskType` ``(name, fingerprint)``, its data the ``params`` array.
    Build one with :meth:`TaskInfo.make` (``get_task("cartpole").make(random_start=1)``).
    """

    __slots__ = ("name", "fingerprint", "params")

    def __init__(self, name: str, fingerprint: str, params: np.ndarray) -> None:
        self.name = name
        self.fingerprint = fingerprint
        self.params = np.ascontiguousarray(params, dtype=np.float64)

    @property
    def info(self) -> TaskInfo:
        return get_task(self.name)

    def with_params(self, **options: float) -> "Task":
        """This task with the parameters in ``options`` changed (by name)."""
        info = self.info
        return info.make(dict(zip(info.parameter_names, self.params)), **options)

    def __repr__(self) -> str:
        values = ", ".join(f"{k}={v:g}" for k, v in zip(self.info.parameter_names, self.params))
        return f"Task({self.name!r}, {values})"


def _fingerprint(module: pytypes.ModuleType) -> str:
    try:
        source = inspect.getsource(module)
    except (OSError, TypeError):  # no source file (built in an interpreter session): no cache sharing
        source = f"{module.__name__}@{id(module)}"
    return hashlib.sha256(source.encode()).hexdigest()[:16]


def register_task(module: pytypes.ModuleType) -> TaskInfo:
    """Check that ``module`` exports the task protocol (module docstring) and register it under ``module.NAME``.

    Registering the same module again is a no-op; another module under a
    registered name is an error. Returns the :class:`TaskInfo`.
    """
    missing = [name for name in PROTOCOL_FUNCTIONS + PROTOCOL_VALUES if not hasattr(module, name)]
    if missing:
        raise ValueError(f"task module {module.__name__} does not export the task protocol: "
                         f"missing {', '.join(missing)} (see amrls.envs.protocol)")
    name = module.NAME
    if not isinstance(name, str) or not name.isidentifier():
        raise ValueError(f"task module {module.__name__}: NAME must be an identifier, got {name!r}")
    if name in TASKS:
        if TASKS[name].module is module:
            return TASKS[name]
        raise ValueError(f"a task named {name!r} is registered already (from {TASKS[name].module.__name__})")
    if module.SUCCESS not in SUCCESS_KINDS:
        raise ValueError(f"task {name!r}: SUCCESS must be one of {', '.join(SUCCESS_KINDS)}, got {module.SUCCESS!r}")
    sizes = {key: getattr(module, key) for key in ("STATE_SIZE", "OBS_SIZE", "N_ACTIONS")}
    for key, value in sizes.items():
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"task {name!r}: {key} must be a positive integer, got {value!r}")
    if len(module.ACTION_NAMES) != module.N_ACTIONS:
        raise ValueError(f"task {name!r}: ACTION_NAMES has {len(module.ACTION_NAMES)} names for "
                         f"{module.N_ACTIONS} actions")
    info = TaskInfo(
        name=name, module=module,
        parameters=tuple((str(k), float(v)) for k, v in module.PARAMETERS.items()),
        state_size=module.STATE_SIZE, obs_size=module.OBS_SIZE, n_actions=module.N_ACTIONS,
        action_names=tuple(module.ACTION_NAMES), success=module.SUCCESS, fingerprint=_fingerprint(module),
    )
    TASKS[name] = info
    return info


def get_task(name: str) -> TaskInfo:
    """The registered task ``name``; an unknown name is a ``ValueError`` that lists the known ones."""
    if name not in TASKS:
        raise ValueError(f"unknown task {name!r}; registered tasks: {', '.join(sorted(TASKS)) or 'none'}")
    return TASKS[name]


# --------------------------------------------------------------------------
# The numba type of a Task
# --------------------------------------------------------------------------


class TaskType(types.Type):
    """numba type of a :class:`Task`: one type per (task name, module fingerprint).

    The type pickles as two strings, so the on-disk cache of a loop compiled
    for a task never needs to import that task to be read.
    """

    def __init__(self, name: str, fingerprint: str) -> None:
        self.task_name = name
        self.fingerprint = fingerprint
        super().__init__(name=f"Task[{name}@{fingerprint}]")


@typeof_impl.register(Task)
def _typeof_task(value, context):
    return TaskType(value.name, value.fingerprint)


@register_model(TaskType)
class _TaskModel(models.StructModel):
    def __init__(self, dmm, fe_type):
        super().__init__(dmm, fe_type, [("params", types.float64[::1])])


make_attribute_wrapper(TaskType, "params", "params")


@unbox(TaskType)
def _unbox_task(typ, obj, c):
    params_obj = c.pyapi.object_getattr_string(obj, "params")
    params = c.unbox(types.float64[::1], params_obj)
    c.pyapi.decref(params_obj)
    task = cgutils.create_struct_proxy(typ)(c.context, c.builder)
    task.params = params.value
    return NativeValue(task._getvalue(), is_error=params.is_error)


def _functions(task_type) -> Mapping[str, Callable]:
    if not isinstance(task_type, TaskType):
        raise TypingError(f"expected a Task, got {task_type}")
    info = TASKS.get(task_type.task_name)
    if info is None or info.fingerprint != task_type.fingerprint:
        raise TypingError(f"task {task_type.task_name!r} is not registered (or its module changed since this "
                          f"Task was made); registered: {', '.join(sorted(TASKS))}")
    return info.functions


# --------------------------------------------------------------------------
# Generic compiled entry points (resolved per task at compile time)
# --------------------------------------------------------------------------


# The Python bodies run only with NUMBA_DISABLE_JIT=1; compiled code uses the overloads below.
def task_initial_draws(task):
    """How many uniform numbers the task's start needs."""
    return task.info.functions["initial_draws"](task.params)


def task_sizes(task):
    """``(STATE_SIZE, OBS_SIZE, N_ACTIONS)`` of the task; in compiled code, constants of the task's type."""
    info = task.info
    return info.state_size, info.obs_size, info.n_actions


def task_reset(task, u, state, obs):
    """``initial`` then ``observation``: the start state into ``state``, what the agent sees into ``obs``."""
    fns = task.info.functions
    fns["initial"](task.params, u, state)
    fns["observation"](task.params, state, obs)


def task_observe(task, state, obs):
    """``observation``: what the agent sees in ``state`` into ``obs`` (a start state given, not drawn)."""
    task.info.functions["observation"](task.params, state, obs)


def task_step(task, state, action, next_state, obs):
    """One step: ``next_state`` and ``obs`` written; returns ``(reward, terminated)``."""
    fns = task.info.functions
    fns["transition"](task.params, state, action, next_state)
    fns["observation"](task.params, next_state, obs)
    return fns["reward"](task.params, state, action, next_state), fns["terminal"](task.params, next_state)


@overload(task_initial_draws, inline="always")
def _task_initial_draws(task):
    initial_draws = _functions(task)["initial_draws"]

    def impl(task):
        return initial_draws(task.params)

    return impl


@overload(task_sizes, inline="always")
def _task_sizes(task):
    _functions(task)  # a registered task, or a typing error
    info = TASKS[task.task_name]
    state_size, obs_size, n_actions = info.state_size, info.obs_size, info.n_actions

    def impl(task):
        # Compile-time constants: arrays sized by them have a known length, so loops over a state or an
        # observation unroll (the GARL evaluator's per-step loops: ~35 % faster on the cart-pole).
        return state_size, obs_size, n_actions

    return impl


@overload(task_reset, inline="always")
def _task_reset(task, u, state, obs):
    fns = _functions(task)
    initial, observation = fns["initial"], fns["observation"]

    def impl(task, u, state, obs):
        initial(task.params, u, state)
        observation(task.params, state, obs)

    return impl


@overload(task_observe, inline="always")
def _task_observe(task, state, obs):
    observation = _functions(task)["observation"]

    def impl(task, state, obs):
        observation(task.params, state, obs)

    return impl


@overload(task_step, inline="always")
def _task_step(task, state, action, next_state, obs):
    fns = _functions(task)
    transition, observation, reward, terminal = fns["transition"], fns["observation"], fns["reward"], fns["terminal"]

    def impl(task, state, action, next_state, obs):
        transition(task.params, state, action, next_state)
        observation(task.params, next_state, obs)
        return reward(task.params, state, action, next_state), terminal(task.params, next_state)

    return impl


@njit(cache=True)
def reset_once(task, u, state, obs):
    """:func:`task_reset` as one compiled call from Python (the Gymnasium wrapper)."""
    task_reset(task, u, state, obs)


@njit(cache=True)
def step_once(task, state, action, next_state, obs):
    """:func:`task_step` as one compiled call from Python (the Gymnasium wrapper)."""
    return task_step(task, state, action, next_state, obs)
