"""The one compilation setting every per-step kernel uses.

Kernels are compiled with ``cache=True`` (compile time is part of the user's
wait; the on-disk cache makes it a one-time cost) and with numba's runtime
(NRT) reference counting switched off. Kernels never allocate — every buffer
comes from the caller — and a non-inlined call to a function with array
arguments otherwise pays an atomic incref/decref per array: measured here,
a selection step went from ~130 ns to ~24 ns without it.

:func:`flat_view` gives a kernel the 1-D view of a C-contiguous array that
the sparse trace lists index (``amrls.learners.kernels``); :func:`clear_cache`
deletes the package's compiled kernels from numba's on-disk cache.

Without the JIT
---------------
With ``NUMBA_DISABLE_JIT=1`` numba's decorators return the plain Python
functions, so the kernels can be stepped through in a debugger. Two things in
this package do not run as plain Python and get a pure-Python twin, chosen
once at import (numba reads the variable at import, too): :func:`flat_view`,
a numba intrinsic (code generation only), and
``amrls.utils.clock.thread_cpu_time``, which calls libc through a numba
external function. With the JIT on, the names are bound to the compiled
objects themselves, so the switch costs the compiled path nothing. Kernels
whose integer arithmetic wraps around on purpose say so
(``@kernel(wraparound=True)``), so that NumPy does not warn about it.
"""

from __future__ import annotations

import functools
import hashlib
import os
import sys
from pathlib import Path

import numpy as np
from numba import config, njit, types
from numba.core import event as numba_event
from numba.core.imputils import impl_ret_borrowed
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array

#: The folder of the ``amrls`` package, whose kernels :func:`clear_cache` removes.
PACKAGE_DIR = Path(os.path.abspath(__file__)).parent.parent
#: numba's cache files: an index per source file and function, and its machine code.
CACHE_SUFFIXES = (".nbi", ".nbc")

#: True when numba runs every decorated function as plain Python (``NUMBA_DISABLE_JIT=1``).
JIT_DISABLED = bool(config.DISABLE_JIT)


COMPILE_NOTICE = "amrls: compiling kernels, once"
"""The start of the line printed (to stderr) when numba starts compiling one of the package's loops: the wait that
follows is a one-time cost, the on-disk cache makes later runs load the machine code instead. The line goes on
with an estimate (:func:`compile_estimate`)."""

COMPILE_CPU = {
    "amrls.runner.control._run_one": ("the control loop", 18.0),
    "amrls.runner.pursuit._run_batch": ("the pursuit loop", 35.0),
    "amrls.ensemble._agent_": ("the agent's step", 35.0),
    "amrls.evolution.evaluate._evaluate": ("the GARL evaluator", 15.0),
}
"""What the first compile of one of the package's loops (module.function, or a prefix of it) goes on to compile,
and the CPU seconds that took with an empty cache on the project's 2-core machine, shared (``python
benchmarks/cold_start.py`` and ``amrls compile``, docs/performance.md: the maze loop 32 s, the agent's step 35 s,
the control loop 16 s for the cart-pole, pursuit 36 s and GARL 15 s; the last two before the compile moved to a
fresh thread, which saved the maze 20–30 %). A loop compiles the whole step of every learner, rule and weight
method, once for every ensemble; the control loop once per task. Other compiles (the random streams, small
helpers) take about a second each and announce nothing."""


def compile_estimate(function: str) -> tuple[str, float] | None:
    """``(what, CPU seconds)`` that a compile of ``function`` (``module.qualname``) announces, or None."""
    for prefix, estimate in COMPILE_CPU.items():
        if function.startswith(prefix):
            return estimate
    return None


class _CompileNotice(numba_event.Listener):
    """Announces, once per process, that numba starts compiling one of the package's loops (:data:`COMPILE_NOTICE`).

    numba broadcasts ``"numba:compile"`` only on a cache miss, just before it compiles (its
    ``Dispatcher.compile``: a function loaded from the on-disk cache sends nothing), so the notice
    appears exactly when a compile is about to make the user wait, and never when the cache is warm.
    It names what is compiled and the CPU time that took on an empty cache (:data:`COMPILE_CPU`);
    compiles of modules without an estimate (a second or so each) pass silently. One line per
    process: a later loop (another runner in ``reproduce all``) compiles without a second one.
    """

    def __init__(self):
        self.enabled = os.environ.get("AMRLS_QUIET", "") in ("", "0")
        self.shown = 0
        self.echo = lambda text: print(text, file=sys.stderr, flush=True)

    @staticmethod
    def _function(event) -> str:
        """``module.qualname`` of the function an event compiles ("" when the event names none)."""
        function = getattr((event.data or {}).get("dispatcher"), "py_func", None)
        return f"{getattr(function, '__module__', '')}.{getattr(function, '__qualname__', '')}"

    def on_start(self, event):
        if self.shown or not self.enabled:
            return
        estimate = compile_estimate(self._function(event))
        if estimate is not None:
            what, seconds = estimate
            self.echo(f"{COMPILE_NOTICE}: {what}, ~{seconds:.0f} s of CPU (later runs load it from the cache)")
            self.shown += 1

    def on_end(self, event):
        pass


compile_notice = _CompileNotice()
"""The listener: ``compile_notice.enabled = False`` silences it (``--quiet``; or ``AMRLS_QUIET=1``),
``compile_notice.echo`` is how it prints."""
numba_event.register("numba:compile", compile_notice)


def kernel(fn=None, *, inline="never", wraparound=False, nogil=False):
    """Compile ``fn`` as a cached, non-allocating, reference-count-free numba kernel.

    ``@kernel(inline="always")`` marks the small kernels of the per-step path
    (action selection, aggregation, the TD update): numba then inlines their
    IR into each caller, which removes the call (arguments are passed as
    exploded array headers, dozens of words per call) and lets LLVM optimise
    across them. It costs compile time, so only the hot path uses it.

    ``wraparound=True`` marks a kernel whose unsigned integer arithmetic is
    modulo 2**64 on purpose (the random streams, the feature hashes). Compiled
    code wraps silently; NumPy's uint64 scalars, which the kernel computes with
    when the JIT is disabled, wrap to the same numbers but warn "overflow
    encountered", so the pure-Python kernel runs with that warning switched
    off. Compiled, the flag changes nothing.

    ``nogil=True`` releases the GIL while the kernel runs when it is called from Python: a run that
    ``amrls.runner.threads.each_run`` runs beside others on Python threads.
    """
    if fn is None:
        return lambda f: kernel(f, inline=inline, wraparound=wraparound, nogil=nogil)
    if JIT_DISABLED:
        return _ignoring_overflow(fn) if wraparound else fn
    return njit(cache=True, _nrt=False, error_model="numpy", inline=inline, nogil=nogil)(fn)


def _ignoring_overflow(fn):
    """``fn`` run under ``np.errstate(over="ignore")`` (pure Python only: see :func:`kernel`)."""

    @functools.wraps(fn)
    def wrapped(*args):
        with np.errstate(over="ignore"):
            return fn(*args)

    return wrapped


@intrinsic
def _flat_view_compiled(typingctx, array):
    """``array.reshape(array.size)`` for a C-contiguous array, without numba's reshape helper.

    numba lowers ``reshape`` to a call into its C helper library (about 15 ns
    here), which is too much for a kernel that runs once per learner and step;
    a C-contiguous array's 1-D view needs no computation, only a new header on
    the same data.
    """
    if not isinstance(array, types.Array) or array.layout != "C":
        return None
    view_type = array.copy(ndim=1)

    def codegen(context, builder, signature, args):
        source = make_array(signature.args[0])(context, builder, args[0])
        view = make_array(view_type)(context, builder)
        populate_array(view, data=source.data, shape=[source.nitems], strides=[source.itemsize],
                       itemsize=source.itemsize, meminfo=source.meminfo, parent=source.parent)
        return impl_ret_borrowed(context, builder, view_type, view._getvalue())

    return view_type(array), codegen


def _flat_view_python(array):
    """The pure-Python :func:`flat_view`: the 1-D view of the same memory (never a copy).

    The compiled intrinsic accepts only arrays numba types as C-contiguous
    (anything else fails to compile); here the same rule is checked on the
    array itself, since ``reshape`` would silently copy a non-contiguous one
    and the kernel's writes would be lost.
    """
    if not isinstance(array, np.ndarray) or not array.flags.c_contiguous:
        raise TypeError(f"flat_view needs a C-contiguous NumPy array, got {_describe(array)}")
    return array.reshape(array.size)


def _describe(value):
    if isinstance(value, np.ndarray):
        return f"a non-contiguous array of shape {value.shape}"
    return type(value).__name__


#: ``array.reshape(array.size)`` for a C-contiguous array: the compiled intrinsic, or
#: its pure-Python twin when the JIT is disabled.
flat_view = _flat_view_python if JIT_DISABLED else _flat_view_compiled


def clear_cache(package_dir=None, cache_dir=None, own_dirs=None) -> list[Path]:
    """Delete numba's cached machine code of the kernels under ``package_dir``; return the files removed.

    Why it is needed: numba checks a cached function only against the
    timestamp of its *own* source file, so a cached kernel keeps the old
    machine code of a kernel it calls from another module after that one is
    edited. The next run compiles every kernel afresh, once.

    Where the files are (:mod:`amrls.utils.numba_cache`): with
    ``NUMBA_CACHE_DIR`` set, for a source folder ``F`` in
    ``$NUMBA_CACHE_DIR/<name of F>_<sha1 of F's absolute path>``; otherwise in
    amrls's own folders ``own_dirs`` (the per-user cache folder of every
    amrls and numba version, and the temporary fallback), which hold nothing
    but amrls's kernels and are emptied whole. The ``F/__pycache__`` folders
    are cleared too: earlier amrls versions (numba's default) kept the
    kernels there.

    ``package_dir`` defaults to the ``amrls`` package (:data:`PACKAGE_DIR`),
    ``cache_dir`` to numba's ``NUMBA_CACHE_DIR`` (none when unset), ``own_dirs``
    to :func:`amrls.utils.numba_cache.own_cache_folders`. Only ``*.nbi`` /
    ``*.nbc`` files are removed: Python's ``.pyc`` files, and numba's cache of
    any other code, stay.
    """
    from amrls.utils.numba_cache import own_cache_folders

    package_dir = PACKAGE_DIR if package_dir is None else Path(package_dir)
    if not package_dir.is_dir():
        raise ValueError(f"cannot clear the numba cache of {package_dir}: no such folder")
    if cache_dir is None:
        cache_dir = config.CACHE_DIR or None
    locations = []
    for folder, subfolders, _ in os.walk(os.path.abspath(package_dir)):
        subfolders[:] = sorted(d for d in subfolders if d != "__pycache__")
        locations.append(Path(folder, "__pycache__"))
        if cache_dir:
            locations.append(Path(cache_dir, numba_cache_subfolder(folder)))
    for own in own_cache_folders() if own_dirs is None else own_dirs:
        locations.extend(sorted(Path(folder) for folder, _, _ in os.walk(own)))
    removed = []
    for location in locations:
        if location.is_dir():
            for path in sorted(location.iterdir()):
                if path.suffix in CACHE_SUFFIXES and path.is_file():
                    path.unlink()
                    removed.append(path)
    return removed


def numba_cache_subfolder(folder) -> str:
    """The folder under ``NUMBA_CACHE_DIR`` that holds the cache of the sources in ``folder``.

    numba's rule (``_CacheLocator.get_suitable_cache_subpath``): the folder's
    name, ``_``, and the SHA-1 of its absolute path, which keeps the path short
    and still tells folders of the same name apart.
    """
    folder = os.path.abspath(folder)
    return f"{os.path.basename(folder)}_{hashlib.sha1(folder.encode()).hexdigest()}"


def direct_entry(dispatcher, *args):
    """A callable that runs ``dispatcher``'s machine code for exactly the types of ``args``, skipping dispatch.

    A numba dispatcher works out the numba type of every argument on every call
    (for a NamedTuple of arrays, in Python) to pick the compiled version: for the
    step of :class:`~amrls.ensemble.AMRLSAgent`, with its four NamedTuples, that
    cost several times the call itself. The compiled version's own CPython
    entry point only unboxes. It is only safe with arguments of the same
    types as ``args`` (arrays of the same dtype, dimensions and layout); the
    caller guarantees that (it builds them once). ``args`` are only typed,
    never run: the version is compiled, or loaded from the on-disk cache.
    With the JIT disabled, returns ``dispatcher`` (a plain function).
    """
    if JIT_DISABLED:
        return dispatcher
    signature = tuple(dispatcher.typeof_pyval(a) for a in args)
    if signature not in dispatcher.overloads:
        _compile_in_a_fresh_thread(dispatcher, signature)
    return dispatcher.overloads[signature].entry_point


def _compile_in_a_fresh_thread(dispatcher, signature) -> None:
    """``dispatcher.compile(signature)`` (or its load from the cache) on a new thread, at the bottom of its stack.

    Why: CPython 3.11 keeps a thread's Python frames in 16 KB chunks, maps a chunk when a call needs it and
    unmaps it when the stack falls back below it. numba's compiler, started deep in a caller's stack (the
    command line's ``reproduce``), can sit on a chunk's edge and map and unmap one for every call there:
    measured, 1.4 million ``mmap``/``munmap`` pairs and 12 s of system time in the README's first command,
    none when the same compile starts near the bottom of a stack. A fresh thread's stack is always shallow.
    """
    import threading

    failed = []

    def compile_it():
        try:
            dispatcher.compile(signature)
        except BaseException as exc:  # re-raised in the caller's thread
            failed.append(exc)

    worker = threading.Thread(target=compile_it, name="amrls-compile", daemon=True)
    worker.start()
    worker.join()
    if failed:
        raise failed[0]
