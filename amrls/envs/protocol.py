"""The task protocol: what a control task module exports, and the registry that dispatches on it.

A task is a module (``amrls.envs.cartpole``, ``amrls.envs.slippery_grid``, or a
user's own) that exports, in the spirit of Gymnasium's functional env
(``gymnasium.experimental.functional.FuncEnv``) and of gymnax's
``step_env(key, state, action, params)``, compiled functions over the task's
named *parameters* ``params``, the run's *random stream* ``rng`` and a float64
*state array*:

``initial(params, rng, state)``
    writes the start state into ``state``, drawing what it needs from ``rng``
    with :func:`random_uniform` / :func:`random_below` (nothing for a fixed start).
``transition(params, rng, state, action, next_state)``
    writes the state one step later; a stochastic task draws from ``rng``, a
    deterministic one ignores it.
``observation(params, state, obs)``
    writes what the agent sees into ``obs``.
``reward(params, state, action, next_state) -> float``
``terminal(params, state) -> bool``
    the episode ends in ``state`` (failure or goal).

and, as plain Python values: ``NAME``; ``PARAMETERS``, a mapping of parameter
names to default values (a number, or a NumPy array: a transition table, a
grid layout); ``STATE_SIZE``, ``OBS_SIZE``, ``N_ACTIONS`` and ``ACTION_NAMES``;
``observation_bounds(params) -> (low, high)`` for the Gymnasium ``Box``;
``SUCCESS``, how an episode succeeds (:data:`SUCCESS_KINDS`); and
``default_features()``, the :class:`~amrls.features.FeatureMap` the task is
learned with when none is given. Optional:

``RANDOM_START``
    the name of the parameter that switches the task's random (exploring)
    start on — ``run_control(random_start=True)`` sets it to 1; a task without
    it has no random start, and asking for one is an error.
``observation_cells(params) -> int``
    the observation is one cell number ``0 .. n − 1`` (``OBS_SIZE = 1``): a
    discrete observation space, learned with ``FeatureMap.tabular(n)``, and a
    Gymnasium ``Discrete(n)`` in :class:`~amrls.envs.classic_gym.TaskEnv`.
``episode_start(params, rng, episode)``
    a compiled event at the start of every episode (numbered as the run's
    exploration schedule numbers them: from 0, or from ``first_episode``), before
    the learners' own start and the task's ``initial``: it may draw from
    ``rng`` and change the array parameters named in ``RUN_ARRAYS`` (the
    maze's noise obstacle of Fig. 5.3, :mod:`amrls.envs.maze_task`).
``RUN_ARRAYS``
    the names of array parameters a run changes (through ``episode_start``):
    the control loop gives every run its own copy (:meth:`TaskInfo.run_task`),
    so runs never see each other's changes and the task's defaults stay as given.
``initial_draws(params) -> int``
    the start reads exactly this many uniform numbers: then callers that hold
    their own numbers (Gymnasium's ``env.np_random`` in ``TaskEnv``) give them
    to :func:`reset_once` as an array, so the start is Gymnasium's for the same
    seed; without it ``TaskEnv`` draws the start from a stream of its own.

Parameters are read by name: ``params.gravity``. They travel as a
:func:`params_class` instance, a ``namedtuple`` of the declared names (built
from ``PARAMETERS``, so reordering it moves nothing) whose numba type,
:class:`ParamsType`, is a struct of the fields with attribute access by name.

:func:`register_task` (one line) checks a module against this list and adds it
to :data:`TASKS`; :func:`check_task` steps it and names every mistake it
finds; the compiled control loop (:mod:`amrls.runner.control`) and the
Gymnasium wrapper (:class:`amrls.envs.classic_gym.TaskEnv`) then run it with no
edit anywhere else.

The random stream
-----------------
In the compiled loops ``rng`` is the run's own xoshiro256** state
(:mod:`amrls.utils.rng`, ``state.rng``): the task's draws and the learners'
come from one stream, in the order they are made, so a run is reproducible
from its seed whatever the number of jobs. :func:`random_uniform` also reads a
*drawn* source — a float64 array of numbers drawn by the caller, with a cursor
(:func:`reset_once`) — and ``None`` (the deterministic callers: GARL's
evaluator) is a typing error naming the task when a function draws from it.

How the compiled code finds a task's functions
----------------------------------------------
numba cannot cache a function that takes another compiled function as an
argument, and an integer task code would need a dispatch table edited for
every new task. Instead a task travels into compiled code as a :class:`Task`
— its parameters plus its name — whose numba type, :class:`TaskType`,
carries the name and a fingerprint of the module's source. The generic
functions below (:func:`task_reset`, :func:`task_step`, …) are numba
``overload``s that look the name up in :data:`TASKS` *at compile time*, so each
task gets its own specialised, inlined machine code, cached on disk like every
other kernel; editing a task module changes the fingerprint, hence the type,
hence the compiled code. An unregistered name is a ``ValueError`` in Python
(:func:`get_task`) and a typing error in compiled code: it never falls through
to another task. Both types pickle as strings and numba types (never the
parameters' Python class), so reading a loop's on-disk cache index — which
holds the entries of every task compiled with it — never imports a task
module, which may not be importable in that process (a script, a test file).
"""

from __future__ import annotations

import collections
import hashlib
import inspect
import keyword
import types as pytypes
from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.core.errors import TypingError
from numba.core.imputils import impl_ret_borrowed, lower_constant
from numba.core.typing.templates import AttributeTemplate
from numba.extending import (
    NativeValue,
    infer_getattr,
    lower_getattr_generic,
    make_attribute_wrapper,
    models,
    overload,
    register_model,
    typeof_impl,
    unbox,
)

from amrls.utils.jit import kernel
from amrls.utils.rng import uniform

__all__ = [
    "OPTIONAL_NAMES",
    "PROTOCOL_FUNCTIONS",
    "PROTOCOL_VALUES",
    "SUCCESS_KINDS",
    "TASKS",
    "ParamsType",
    "Task",
    "TaskInfo",
    "TaskType",
    "check_task",
    "default_parameters",
    "drawn",
    "get_task",
    "params_class",
    "random_below",
    "random_uniform",
    "register_task",
    "task_episode_start",
    "task_observe",
    "task_reset",
    "task_sizes",
    "task_step",
]

PROTOCOL_FUNCTIONS = ("initial", "transition", "observation", "reward", "terminal")
"""The compiled functions every task module exports (module docstring)."""
PROTOCOL_ARGUMENTS = {
    "initial": ("params", "rng", "state"),
    "transition": ("params", "rng", "state", "action", "next_state"),
    "observation": ("params", "state", "obs"),
    "reward": ("params", "state", "action", "next_state"),
    "terminal": ("params", "state"),
    "episode_start": ("params", "rng", "episode"),  # optional
}
"""What the protocol passes each function, in order."""
PROTOCOL_VALUES = ("NAME", "PARAMETERS", "STATE_SIZE", "OBS_SIZE", "N_ACTIONS", "ACTION_NAMES", "SUCCESS",
                   "observation_bounds", "default_features")
"""The plain Python names every task module exports."""
OPTIONAL_NAMES = ("RANDOM_START", "observation_cells", "initial_draws", "episode_start", "RUN_ARRAYS")
"""What a task module may export besides (module docstring)."""

SUCCESS_KINDS = {
    "goal": "the episode terminates (reaches the goal) before it is cut",
    "balance": "the episode lasts the run's success_steps steps without terminating (failing)",
}
"""How an episode of a task succeeds; a task module's ``SUCCESS`` is one of these keys."""

TASKS: dict[str, "TaskInfo"] = {}
"""Registered tasks by name (:func:`register_task`)."""

_RESERVED = frozenset({"count", "index", "tolist"})  # methods of the parameters' class


# --------------------------------------------------------------------------
# Named parameters
# --------------------------------------------------------------------------


_PARAMS_CLASSES: dict[tuple[str, tuple[str, ...]], type] = {}


def _params_tolist(self) -> list:
    """The values in declared order, arrays as nested lists (a JSON record of the parameters)."""
    return [v.tolist() if isinstance(v, np.ndarray) else v for v in self]


def _params_repr(self) -> str:
    def show(v):
        return f"array{v.shape}" if isinstance(v, np.ndarray) else f"{v:g}"

    return f"{type(self).__name__}({', '.join(f'{k}={show(v)}' for k, v in zip(self._fields, self))})"


def params_class(task_name: str, names) -> type:
    """The parameters' class of a task: a ``namedtuple`` of ``names`` (one class per task and names).

    Its instances are what a task's functions receive as ``params`` (``params.gravity``); their numba type is
    a :class:`ParamsType`. ``DEFAULT_PARAMS = default_parameters(NAME, PARAMETERS)`` in a task module gives
    the defaults before the task is registered.
    """
    key = (task_name, tuple(names))
    cls = _PARAMS_CLASSES.get(key)
    if cls is None:
        problems = _name_problems(key[1])
        if problems:
            raise ValueError(f"task {task_name!r}: {problems[0]}")
        base = collections.namedtuple(f"{task_name}_params", key[1])
        cls = type(base.__name__, (base,), {"__slots__": (), "_task_name": task_name, "tolist": _params_tolist,
                                             "__repr__": _params_repr})
        cls._numba_type = None  # the type of a class without array fields, once computed
        typeof_impl.register(cls)(_typeof_params)
        _PARAMS_CLASSES[key] = cls
    return cls


def _name_problems(names) -> list[str]:
    problems = []
    seen = set()
    for name in names:
        if not isinstance(name, str) or not name.isidentifier() or keyword.iskeyword(name) or name.startswith("_"):
            problems.append(f"parameter name {name!r} is not a name (an identifier not starting with '_')")
        elif name in _RESERVED:
            problems.append(f"parameter name {name!r} is reserved (a method of the parameters); rename it")
        elif name in seen:
            problems.append(f"parameter name {name!r} is declared twice")
        seen.add(name)
    return problems


class ParamsType(types.Type):
    """numba type of a task's parameters: the task's name and its ``(name, numba type)`` fields, in order.

    A struct passed by value; ``params.name`` reads a field (resolved at compile time, so a read costs what a
    local variable does). Pickles as strings and numba types, not as the Python class.
    """

    def __init__(self, task_name: str, fields: tuple[tuple[str, types.Type], ...]) -> None:
        self.task_name = task_name
        self.fields = tuple(fields)
        self._by_name = dict(self.fields)
        body = ", ".join(f"{n}: {t}" for n, t in self.fields)
        super().__init__(name=f"Params[{task_name}]({body})")

    def field_type(self, name: str):
        return self._by_name.get(name)


def _field_type(value, context):
    if isinstance(value, float):
        return types.float64
    return typeof_impl(value, context)


def _typeof_params(value, context):
    cls = type(value)
    if cls._numba_type is not None:
        return cls._numba_type
    fields = tuple((name, _field_type(v, context)) for name, v in zip(value._fields, value))
    if any(t is None for _, t in fields):
        return None
    typ = ParamsType(cls._task_name, fields)
    if all(t == types.float64 for _, t in fields) and all(isinstance(v, float) for v in value):
        cls._numba_type = typ  # the same type for every instance: skip the fields next time
    return typ


@register_model(ParamsType)
class _ParamsModel(models.StructModel):
    def __init__(self, dmm, fe_type):
        members = list(fe_type.fields) or [("_empty", types.int8)]  # an LLVM struct needs a member
        super().__init__(dmm, fe_type, members)


@infer_getattr
class _ParamsAttribute(AttributeTemplate):
    key = ParamsType

    def generic_resolve(self, typ, attr):
        return typ.field_type(attr)


@lower_getattr_generic(ParamsType)
def _params_getattr(context, builder, typ, value, attr):
    struct = cgutils.create_struct_proxy(typ)(context, builder, value=value)
    return impl_ret_borrowed(context, builder, typ.field_type(attr), getattr(struct, attr))


@unbox(ParamsType)
def _unbox_params(typ, obj, c):
    struct = cgutils.create_struct_proxy(typ)(c.context, c.builder)
    failed = cgutils.alloca_once_value(c.builder, cgutils.false_bit)
    for name, field in typ.fields:
        item = c.pyapi.object_getattr_string(obj, name)
        with cgutils.if_unlikely(c.builder, cgutils.is_null(c.builder, item)):
            c.builder.store(cgutils.true_bit, failed)
        native = c.unbox(field, item)
        c.pyapi.decref(item)
        setattr(struct, name, native.value)
        with c.builder.if_then(native.is_error):
            c.builder.store(cgutils.true_bit, failed)
    return NativeValue(struct._getvalue(), is_error=c.builder.load(failed))


@lower_constant(ParamsType)
def _params_constant(context, builder, typ, value):
    """Parameters read as a global of a compiled function: a constant struct (arrays as constant arrays)."""
    struct = cgutils.create_struct_proxy(typ)(context, builder)
    for name, field in typ.fields:
        item = getattr(value, name)
        if isinstance(field, types.Array):
            constant = context.make_constant_array(builder, field, item)
        else:
            constant = context.get_constant_generic(builder, field, item)
        setattr(struct, name, constant)
    return struct._getvalue()


def _check_value(task: str, name: str, value, default):
    """``value`` as parameter ``name`` of ``task`` (a finite float, or an array of the default's dtype and rank)."""
    if isinstance(default, np.ndarray):
        try:
            array = np.ascontiguousarray(value, dtype=default.dtype)
        except (TypeError, ValueError, OverflowError):
            raise ValueError(f"task {task!r}: parameter {name!r} must be an array of {default.dtype}, "
                             f"got {value!r}") from None
        if array.ndim != default.ndim:
            raise ValueError(f"task {task!r}: parameter {name!r} must have {default.ndim} dimensions, "
                             f"got shape {array.shape}")
        if array.dtype.kind == "f" and not np.isfinite(array).all():
            raise ValueError(f"task {task!r}: parameter {name!r} must be finite")
        return array
    try:
        number = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"task {task!r}: parameter {name!r} must be a number, got {value!r}") from None
    if not np.isfinite(number):
        raise ValueError(f"task {task!r}: parameter {name!r} must be finite, got {value!r}")
    return number


def default_parameters(task_name: str, parameters: Mapping):
    """The defaults of ``parameters`` (a task's ``PARAMETERS``) as its :func:`params_class` instance."""
    values = {name: _check_value(task_name, name, value, value if isinstance(value, np.ndarray) else 0.0)
              for name, value in parameters.items()}
    return params_class(task_name, tuple(values))(**values)


# --------------------------------------------------------------------------
# Random streams a task draws from
# --------------------------------------------------------------------------


def random_uniform(rng):
    """A float in [0, 1) from ``rng``: a run's xoshiro256** stream, or a drawn source ``(numbers, cursor)``.

    The body runs only with ``NUMBA_DISABLE_JIT=1``; compiled code uses the overload below, chosen by the
    stream's type at compile time.
    """
    if rng is None:
        raise ValueError("the task draws random numbers but its caller gave no random stream")
    if isinstance(rng, tuple):
        numbers, cursor = rng
        k = cursor[0]
        if k >= numbers.shape[0]:
            raise ValueError("the task's start read more numbers than its initial_draws declares")
        cursor[0] = k + 1
        return float(numbers[k])
    return uniform(rng)


@overload(random_uniform, inline="always")
def _random_uniform(rng):
    if isinstance(rng, (types.NoneType, types.Omitted)):
        raise TypingError("the task draws random numbers (random_uniform) but its caller gave no random stream: "
                          "a stochastic task runs in the compiled loops and TaskEnv, which pass one")
    if isinstance(rng, types.BaseTuple):
        def drawn(rng):
            numbers, cursor = rng
            k = cursor[0]
            if k >= numbers.shape[0]:
                raise ValueError("the task's start read more numbers than its initial_draws declares")
            cursor[0] = k + 1
            return numbers[k]

        return drawn
    if isinstance(rng, types.Array) and rng.dtype == types.uint64 and rng.ndim == 1:
        return lambda rng: uniform(rng)
    raise TypingError(f"a random stream is a run's uint64 xoshiro state (amrls.utils.rng) or (numbers, cursor); "
                      f"got {rng}")


@kernel(inline="always")
def random_below(rng, n):
    """An integer uniform in ``0 .. n − 1`` from ``rng`` (:func:`random_uniform`; n small)."""
    return int(random_uniform(rng) * n)


def drawn(numbers) -> tuple[np.ndarray, np.ndarray]:
    """A drawn source for a task function called from Python: ``numbers`` read in order (then an error)."""
    return np.ascontiguousarray(numbers, dtype=np.float64), np.zeros(1, dtype=np.int64)


# --------------------------------------------------------------------------
# The registry (Python side)
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class TaskInfo:
    """A registered task: its module's protocol names, checked once."""

    name: str
    module: pytypes.ModuleType
    parameters: tuple[tuple[str, float | np.ndarray], ...]
    state_size: int
    obs_size: int
    n_actions: int
    action_names: tuple[str, ...]
    success: str
    fingerprint: str
    random_start: str | None = None
    """The parameter that switches the random start on (``RANDOM_START``), or None: the task has none."""

    @property
    def functions(self) -> Mapping[str, Callable]:
        """The module's compiled protocol functions by name."""
        return {fn: getattr(self.module, fn) for fn in PROTOCOL_FUNCTIONS}

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.parameters)

    @property
    def params_class(self) -> type:
        return params_class(self.name, self.parameter_names)

    @property
    def discrete(self) -> bool:
        """The observation is a cell number (the module exports ``observation_cells``)."""
        return hasattr(self.module, "observation_cells")

    @property
    def drawn_start(self) -> bool:
        """The start reads a fixed count of numbers (the module exports ``initial_draws``)."""
        return hasattr(self.module, "initial_draws")

    def make(self, params: Mapping | None = None, **options) -> "Task":
        """A :class:`Task` with the default parameters, overridden by ``params`` and ``options`` (by name)."""
        defaults = dict(self.parameters)
        values = dict(defaults)
        for key, value in {**(params or {}), **options}.items():
            if key not in values:
                raise ValueError(f"task {self.name!r} has no parameter {key!r}; "
                                 f"its parameters: {', '.join(self.parameter_names)}")
            values[key] = _check_value(self.name, key, value, defaults[key])
        return Task(self.name, self.fingerprint, self.params_class(**values))

    def observation_bounds(self, task: "Task") -> tuple[np.ndarray, np.ndarray]:
        low, high = self.module.observation_bounds(task.params)
        return np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)

    def observation_cells(self, task: "Task") -> int | None:
        """The number of observation cells (``observation_cells``), or None for a continuous observation."""
        return int(self.module.observation_cells(task.params)) if self.discrete else None

    def random_start_task(self, task: "Task", value: float = 1.0) -> "Task":
        """``task`` with its random start switched on (``value`` 0: off); a task that declares none is a
        ``ValueError``."""
        if self.random_start is None:
            raise ValueError(f"task {self.name!r} has no random start (its module declares no RANDOM_START); "
                             "run it with random_start=False")
        return task.with_params(**{self.random_start: value})

    def default_features(self):
        return self.module.default_features()

    def run_task(self, task: "Task") -> "Task":
        """``task`` with fresh copies of the parameters a run changes (``RUN_ARRAYS``); ``task`` itself if none."""
        names = getattr(self.module, "RUN_ARRAYS", ())
        if not names:
            return task
        return Task(self.name, self.fingerprint, task.params._replace(**{k: getattr(task.params, k).copy()
                                                                          for k in names}))


class Task:
    """A task's parameters, tagged with the registered task they belong to.

    This is what compiled code receives: its numba type is :class:`TaskType`
    ``(name, fingerprint, parameters' type)``, its data the ``params``. Build one
    with :meth:`TaskInfo.make` (``get_task("cartpole").make(random_start=1)``).
    """

    __slots__ = ("name", "fingerprint", "params")

    def __init__(self, name: str, fingerprint: str, params) -> None:
        self.name = name
        self.fingerprint = fingerprint
        self.params = params

    @property
    def info(self) -> TaskInfo:
        return get_task(self.name)

    def with_params(self, **options) -> "Task":
        """This task with the parameters in ``options`` changed (by name)."""
        return self.info.make(self.params._asdict(), **options)

    def __repr__(self) -> str:
        return f"Task({self.name!r}, {self.params!r})"


def _fingerprint(module: pytypes.ModuleType) -> str:
    """A hash of the module's source. A module built at run time (:func:`amrls.envs.tabular.tabular_task`) names
    the module whose functions it holds and what it adds, ``FINGERPRINT_SOURCE = (module, text)``."""
    source_module, extra = getattr(module, "FINGERPRINT_SOURCE", (module, ""))
    try:
        source = inspect.getsource(source_module) + extra
    except (OSError, TypeError):  # no source file (built in an interpreter session): no cache sharing
        source = f"{module.__name__}@{id(module)}"
    return hashlib.sha256(source.encode()).hexdigest()[:16]


def _python_function(fn):
    return getattr(fn, "py_func", fn)


def structure_problems(module: pytypes.ModuleType) -> list[str]:  # noqa: C901  (one check after another)
    """The protocol mistakes of ``module`` that need no call: missing names, bad values, wrong argument counts."""
    problems = [f"missing function {name}({', '.join(PROTOCOL_ARGUMENTS[name])})"
                for name in PROTOCOL_FUNCTIONS if not hasattr(module, name)]
    problems += [f"missing value {name}" for name in PROTOCOL_VALUES if not hasattr(module, name)]
    for name, expected in PROTOCOL_ARGUMENTS.items():
        fn = getattr(module, name, None)  # a missing one is reported above (episode_start is optional)
        if fn is None:
            continue
        if not callable(fn):
            problems.append(f"{name} is not a function")
            continue
        try:
            n = len(inspect.signature(_python_function(fn)).parameters)
        except (TypeError, ValueError):
            continue
        if n != len(expected):
            problems.append(f"{name} takes {n} arguments; the protocol passes {len(expected)}: "
                            f"{name}({', '.join(expected)})")
    name = getattr(module, "NAME", None)
    if hasattr(module, "NAME") and (not isinstance(name, str) or not name.isidentifier()):
        problems.append(f"NAME must be an identifier, got {name!r}")
    if hasattr(module, "PARAMETERS"):
        parameters = module.PARAMETERS
        if not isinstance(parameters, Mapping):
            problems.append(f"parameters without names: PARAMETERS must map each name to its default, "
                            f"got a {type(parameters).__name__}")
        else:
            problems += _name_problems(parameters)
            for key, value in parameters.items():
                if not isinstance(value, np.ndarray) and not (isinstance(value, (int, float, np.number))
                                                              and np.isfinite(value)):
                    problems.append(f"parameter {key!r}: default {value!r} is neither a finite number nor an array")
            random_start = getattr(module, "RANDOM_START", None)
            if random_start is not None and random_start not in parameters:
                problems.append(f"RANDOM_START names {random_start!r}, which is not one of PARAMETERS")
            for key in getattr(module, "RUN_ARRAYS", ()):
                if not isinstance(parameters.get(key), np.ndarray):
                    problems.append(f"RUN_ARRAYS names {key!r}, which is not an array parameter")
    if hasattr(module, "SUCCESS") and module.SUCCESS not in SUCCESS_KINDS:
        problems.append(f"SUCCESS must be one of {', '.join(SUCCESS_KINDS)}, got {module.SUCCESS!r}")
    for key in ("STATE_SIZE", "OBS_SIZE", "N_ACTIONS"):
        value = getattr(module, key, 1)
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            problems.append(f"{key} must be a positive integer, got {value!r}")
    names, n_actions = getattr(module, "ACTION_NAMES", None), getattr(module, "N_ACTIONS", None)
    if names is not None and isinstance(n_actions, int) and len(names) != n_actions:
        problems.append(f"ACTION_NAMES has {len(names)} names for {n_actions} actions")
    if hasattr(module, "observation_cells") and getattr(module, "OBS_SIZE", 1) != 1:
        problems.append(f"a task with observation_cells observes one cell number: OBS_SIZE must be 1, "
                        f"got {module.OBS_SIZE}")
    return problems


def register_task(module: pytypes.ModuleType) -> TaskInfo:
    """Check that ``module`` exports the task protocol (module docstring) and register it under ``module.NAME``.

    Registering the same module again is a no-op; another module under a
    registered name is an error. Returns the :class:`TaskInfo`. The check here
    needs no call (:func:`structure_problems`); :func:`check_task` also steps the task.
    """
    problems = structure_problems(module)
    if problems:
        raise ValueError(f"task module {module.__name__} does not follow the task protocol "
                         f"(amrls.envs.protocol): {'; '.join(problems)}")
    name = module.NAME
    if name in TASKS:
        if TASKS[name].module is module:
            return TASKS[name]
        raise ValueError(f"a task named {name!r} is registered already (from {TASKS[name].module.__name__})")
    defaults = default_parameters(name, module.PARAMETERS)
    info = TaskInfo(
        name=name, module=module, parameters=tuple(zip(defaults._fields, defaults)),
        state_size=module.STATE_SIZE, obs_size=module.OBS_SIZE, n_actions=module.N_ACTIONS,
        action_names=tuple(module.ACTION_NAMES), success=module.SUCCESS, fingerprint=_fingerprint(module),
        random_start=getattr(module, "RANDOM_START", None),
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
    """numba type of a :class:`Task`: one type per (task name, module fingerprint, parameters' type).

    The type pickles as strings and numba types, so the on-disk cache of a loop
    compiled for a task never needs to import that task to be read.
    """

    def __init__(self, name: str, fingerprint: str, params_type: ParamsType) -> None:
        self.task_name = name
        self.fingerprint = fingerprint
        self.params_type = params_type
        super().__init__(name=f"Task[{name}@{fingerprint}]({params_type})")


@typeof_impl.register(Task)
def _typeof_task(value, context):
    params_type = typeof_impl(value.params, context)
    if not isinstance(params_type, ParamsType):
        return None
    return TaskType(value.name, value.fingerprint, params_type)


@register_model(TaskType)
class _TaskModel(models.StructModel):
    def __init__(self, dmm, fe_type):
        super().__init__(dmm, fe_type, [("params", fe_type.params_type)])


make_attribute_wrapper(TaskType, "params", "params")


@unbox(TaskType)
def _unbox_task(typ, obj, c):
    params_obj = c.pyapi.object_getattr_string(obj, "params")
    params = c.unbox(typ.params_type, params_obj)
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


def _no_stream(rng) -> bool:
    return rng is None or isinstance(rng, (types.NoneType, types.Omitted))


def _drawn_numbers(rng) -> bool:
    """``rng`` is a float array: numbers drawn by the caller (``reset_once``), read with a cursor."""
    return isinstance(rng, types.Array) and isinstance(rng.dtype, types.Float)


# --------------------------------------------------------------------------
# Generic compiled entry points (resolved per task at compile time)
# --------------------------------------------------------------------------


# The Python bodies run only with NUMBA_DISABLE_JIT=1; compiled code uses the overloads below.
def task_sizes(task):
    """``(STATE_SIZE, OBS_SIZE, N_ACTIONS)`` of the task; in compiled code, constants of the task's type."""
    info = task.info
    return info.state_size, info.obs_size, info.n_actions


def _python_stream(rng):
    if isinstance(rng, np.ndarray) and rng.dtype.kind == "f":
        return rng, np.zeros(1, dtype=np.int64)
    return rng


def task_reset(task, rng, state, obs):
    """``initial`` then ``observation``: the start state into ``state``, what the agent sees into ``obs``.

    ``rng``: the run's stream, or a float array of numbers the caller drew (a task with ``initial_draws``).
    """
    fns = task.info.functions
    fns["initial"](task.params, _python_stream(rng), state)
    fns["observation"](task.params, state, obs)


def task_episode_start(task, rng, episode):
    """The task's ``episode_start`` event (nothing for a task without one) at the start of episode ``episode``."""
    fn = getattr(task.info.module, "episode_start", None)
    if fn is not None:
        fn(task.params, rng, episode)


def task_observe(task, state, obs):
    """``observation``: what the agent sees in ``state`` into ``obs`` (a start state given, not drawn)."""
    task.info.functions["observation"](task.params, state, obs)


def task_step(task, state, action, next_state, obs, rng=None):
    """One step: ``next_state`` and ``obs`` written; returns ``(reward, terminated)``.

    ``rng``: the run's stream, which a stochastic ``transition`` draws from; a caller that gives none can
    step only deterministic tasks (a typing error names the task otherwise).
    """
    fns = task.info.functions
    fns["transition"](task.params, rng, state, action, next_state)
    fns["observation"](task.params, next_state, obs)
    return fns["reward"](task.params, state, action, next_state), fns["terminal"](task.params, next_state)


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
def _task_reset(task, rng, state, obs):
    fns = _functions(task)
    initial, observation = fns["initial"], fns["observation"]
    if _drawn_numbers(rng):
        def drawn(task, rng, state, obs):
            initial(task.params, (rng, np.zeros(1, np.int64)), state)
            observation(task.params, state, obs)

        return drawn

    def impl(task, rng, state, obs):
        initial(task.params, rng, state)
        observation(task.params, state, obs)

    return impl


@overload(task_episode_start, inline="always")
def _task_episode_start(task, rng, episode):
    _functions(task)
    event = getattr(TASKS[task.task_name].module, "episode_start", None)
    if event is None:
        return lambda task, rng, episode: None

    def impl(task, rng, episode):
        event(task.params, rng, episode)

    return impl


@overload(task_observe, inline="always")
def _task_observe(task, state, obs):
    observation = _functions(task)["observation"]

    def impl(task, state, obs):
        observation(task.params, state, obs)

    return impl


@overload(task_step, inline="always")
def _task_step(task, state, action, next_state, obs, rng=None):
    fns = _functions(task)
    transition, observation, reward, terminal = fns["transition"], fns["observation"], fns["reward"], fns["terminal"]
    if _no_stream(rng):
        def deterministic(task, state, action, next_state, obs, rng=None):
            transition(task.params, None, state, action, next_state)
            observation(task.params, next_state, obs)
            return reward(task.params, state, action, next_state), terminal(task.params, next_state)

        return deterministic

    def impl(task, state, action, next_state, obs, rng=None):
        transition(task.params, rng, state, action, next_state)
        observation(task.params, next_state, obs)
        return reward(task.params, state, action, next_state), terminal(task.params, next_state)

    return impl


@njit(cache=True)
def reset_once(task, rng, state, obs):
    """:func:`task_reset` as one compiled call from Python (the Gymnasium wrapper, GARL's starts)."""
    task_reset(task, rng, state, obs)


@njit(cache=True)
def step_once(task, state, action, next_state, obs, rng=None):
    """:func:`task_step` as one compiled call from Python (the Gymnasium wrapper)."""
    return task_step(task, state, action, next_state, obs, rng)


# --------------------------------------------------------------------------
# check_task: step a task module and name its mistakes
# --------------------------------------------------------------------------


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"


def _stream(seed: int) -> np.ndarray:
    from amrls.utils.rng import make_states

    return make_states(seed, 1)[0]


def check_task(module: pytypes.ModuleType, *, steps: int = 300, seed: int = 0) -> list[str]:  # noqa: C901  (one list of checks, read top to bottom)
    """Every protocol mistake of the task module ``module``, one line each (an empty list: none found).

    In the spirit of Stable-Baselines3's ``check_env``: first what needs no call
    (:func:`structure_problems`: a missing function or value, a wrong argument
    count, parameters without names, …), then ``steps`` steps under the
    declared spaces with the default parameters, random actions and a fixed
    random stream: a function that cannot be called, one that returns the
    wrong number of values, a state or observation that is not finite or
    leaves its space (``observation_bounds``, or the cells of
    ``observation_cells``), a default feature map that does not read the
    observation, a start that reads another count of numbers than its
    ``initial_draws``, an ``episode_start`` that fails or changes an array
    parameter ``RUN_ARRAYS`` does not name (called before every episode, on
    the run's own copies as in the control loop), and a task that is not a
    function of its stream (two runs from the same stream that differ). The
    module need not be registered.
    """
    problems = structure_problems(module)
    if any(p.startswith(("missing", "parameters without names")) or " takes " in p or "not a name" in p
           for p in problems):
        return problems  # stepping needs the functions and the names
    try:
        params = defaults = default_parameters(module.NAME, module.PARAMETERS)
    except ValueError as exc:
        return problems + [str(exc)]
    n_actions, state_size, obs_size = module.N_ACTIONS, module.STATE_SIZE, module.OBS_SIZE
    cells = None
    if hasattr(module, "observation_cells"):
        try:
            cells = int(module.observation_cells(params))
        except Exception as exc:  # noqa: BLE001  (any failure is the finding)
            return problems + [f"observation_cells(params) fails: {_first_line(exc)}"]
        if cells < 1:
            problems.append(f"observation_cells(params) must be ≥ 1, got {cells}")
    else:
        try:
            low, high = (np.asarray(b, dtype=np.float64) for b in module.observation_bounds(params))
        except Exception as exc:  # noqa: BLE001
            return problems + [f"observation_bounds(params) fails: {_first_line(exc)}"]
        if low.shape != (obs_size,) or high.shape != (obs_size,):
            problems.append(f"observation_bounds(params) gives bounds of shapes {low.shape} and {high.shape}; "
                            f"OBS_SIZE is {obs_size}")
            low, high = np.full(obs_size, -np.inf), np.full(obs_size, np.inf)
    problems += _check_features(module, cells, obs_size)
    if hasattr(module, "initial_draws"):
        problems += _check_draws(module, params, state_size)

    event = getattr(module, "episode_start", None)
    run_arrays = tuple(getattr(module, "RUN_ARRAYS", ()))

    def rollout(stream_seed):
        """What a run of ``steps`` steps from a stream of ``stream_seed`` makes, or the first problem."""
        rng, actions = _stream(stream_seed), np.random.default_rng(stream_seed)
        state, nxt, obs = np.zeros(state_size), np.zeros(state_size), np.zeros(obs_size)
        # The run's own copies of the arrays it may change, as the control loop gives them (TaskInfo.run_task);
        # every other array parameter is shared by all runs, so an event must leave it as it was.
        params = defaults._replace(**{k: np.array(getattr(defaults, k)) for k in run_arrays
                                      if isinstance(getattr(defaults, k, None), np.ndarray)})
        shared = {k: np.array(v) for k, v in zip(params._fields, params)
                  if isinstance(v, np.ndarray) and k not in run_arrays}
        trace = []
        done = True  # the first step starts an episode
        episode = 0
        for _ in range(steps):
            if done:
                if event is not None:
                    call = "episode_start(params, rng, episode)"
                    if _call(event, (params, rng, episode), call, trace):
                        return trace
                    changed = [k for k, v in shared.items() if not np.array_equal(getattr(params, k), v)]
                    if changed:
                        trace.append(("problem", f"episode_start changes the array parameter(s) {', '.join(changed)}, "
                                                 "which RUN_ARRAYS does not name (every run would share the change)"))
                        return trace
                    episode += 1
                call = "initial(params, rng, state)"
                if _call(module.initial, (params, rng, state), call, trace) or _finite(state, call, trace):
                    return trace
                call = "observation(params, state, obs)"
                if _call(module.observation, (params, state, obs), call, trace) or _finite(obs, call, trace):
                    return trace
                trace.append(("obs", obs.copy()))
            action = int(actions.integers(n_actions))
            call = "transition(params, rng, state, action, next_state)"
            if _call(module.transition, (params, rng, state, action, nxt), call, trace) or \
                    _finite(nxt, call, trace):
                return trace
            call = "observation(params, next_state, obs)"
            if _call(module.observation, (params, nxt, obs), call, trace) or _finite(obs, call, trace):
                return trace
            trace.append(("obs", obs.copy()))
            reward = _value(module.reward, (params, state, action, nxt), "reward(params, state, action, next_state)",
                            "a number", trace)
            done = _value(module.terminal, (params, nxt), "terminal(params, state)", "a bool", trace)
            if reward is None or done is None:
                return trace
            trace.append(("step", nxt.copy(), reward, done))
            state, nxt = nxt, state
        return trace

    first, again = rollout(seed), rollout(seed)
    found = [item[1] for item in first if item[0] == "problem"]
    problems += found
    if not found:
        problems += _space_problems(first, cells, None if cells is not None else (low, high))
        if not _same_trace(first, again):
            problems.append("not a function of its random stream: two runs from the same stream and actions "
                            "differ (draw only from rng, keep no state outside the state array)")
    return problems


def _call(fn, args, call, trace) -> bool:
    """Call a function that writes into an array and returns nothing; True (and a problem) when it does not."""
    try:
        result = fn(*args)
    except Exception as exc:  # noqa: BLE001
        trace.append(("problem", f"{call} fails: {_first_line(exc)}"))
        return True
    if result is not None:
        trace.append(("problem", f"{call} returns {result!r}; it writes its result into the array it is given "
                                 "and returns nothing"))
        return True
    return False


def _finite(array, call, trace) -> bool:
    if not np.isfinite(array).all():
        trace.append(("problem", f"{call} writes a value that is not finite: {array.tolist()}"))
        return True
    return False


def _value(fn, args, call, kind, trace):
    """Call a function that returns one number (``kind`` "a number") or one flag ("a bool")."""
    try:
        result = fn(*args)
    except Exception as exc:  # noqa: BLE001
        trace.append(("problem", f"{call} fails: {_first_line(exc)}"))
        return None
    ok = (isinstance(result, (bool, np.bool_)) if kind == "a bool"
          else isinstance(result, (int, float, np.integer, np.floating)) and not isinstance(result, (bool, np.bool_))
          and np.isfinite(result))
    if not ok:
        trace.append(("problem", f"{call} must return {kind}, got {result!r}"))
        return None
    return bool(result) if kind == "a bool" else float(result)


def _space_problems(trace, cells, box) -> list[str]:
    for item in trace:
        if item[0] != "obs":
            continue
        obs = item[1]
        if cells is not None:
            if not (obs[0] == int(obs[0]) and 0 <= obs[0] < cells):
                return [f"observation {obs[0]!r} is not a cell number 0 .. {cells - 1} (observation_cells)"]
        elif (obs < box[0]).any() or (obs > box[1]).any():
            return [f"observation {obs.tolist()} is outside observation_bounds {box[0].tolist()} .. {box[1].tolist()}"]
    return []


def _same_trace(a, b) -> bool:
    if len(a) != len(b):
        return False
    for x, y in zip(a, b):
        if x[0] != y[0] or not np.array_equal(x[1], y[1]) or x[2:] != y[2:]:
            return False
    return True


def _check_features(module, cells, obs_size) -> list[str]:
    try:
        fm = module.default_features()
    except Exception as exc:  # noqa: BLE001
        return [f"default_features() fails: {_first_line(exc)}"]
    if getattr(fm, "kind", None) == "tabular":
        if cells is None:
            return [f"default_features() is {fm.label}, which reads a cell number, but the task declares no "
                    "observation_cells"]
        if fm.n_states < cells:
            return [f"default_features() is {fm.label}, fewer states than the task's {cells} cells"]
        return []
    dim = getattr(fm, "dim", None)
    if dim != obs_size:
        return [f"default_features() reads {dim} numbers; OBS_SIZE is {obs_size}"]
    return []


def _check_draws(module, params, state_size) -> list[str]:
    try:
        n = int(module.initial_draws(params))
    except Exception as exc:  # noqa: BLE001
        return [f"initial_draws(params) fails: {_first_line(exc)}"]
    numbers, cursor = drawn(np.full(n, 0.5))
    try:
        module.initial(params, (numbers, cursor), np.zeros(state_size))
    except Exception as exc:  # noqa: BLE001
        return [f"initial reads more numbers than initial_draws(params) = {n}: {_first_line(exc)}"]
    if int(cursor[0]) != n:
        return [f"initial reads {int(cursor[0])} numbers; initial_draws(params) says {n}"]
    return []
