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

Dispatch by code
----------------
A family of kernels chosen by an integer code (the aggregation rules, the
learners, the weight methods) registers each code with its kernels in a
:class:`CodeTable`. Its dispatchers are numba ``overload``s generated, at
compile time, for the codes of a :class:`KernelSet` — a value without data
whose numba type carries the codes and a fingerprint — with one explicit
branch per code and a last branch that raises, so an unknown code can never
run another member, and a loop compiles only the members its ensemble may use.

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
    "amrls.ensemble.core.agent_": ("the agent's step", 20.0),
    "amrls.evolution.evaluate._evaluate": ("the GARL evaluator", 15.0),
}
"""What the first compile of one of the package's loops (module.function, or a prefix of it) goes on to compile,
and the CPU seconds that took with an empty cache on the project's 2-core machine, shared (``python
benchmarks/cold_start.py`` and ``amrls compile``, docs/performance.md: with the base kernel set, the maze loop
17–20 s for the README's first command, the agent's step 19 s for its first snippet, the control loop 17 s for
the cart-pole; before it, pursuit 36 s and GARL 15 s, those two also before the compile moved to a fresh thread,
which saved the maze 20–30 %). A loop compiles the step of its ensemble's kernel set
(``amrls.ensemble.core.kernel_set``: the base rules, learners and weight methods, or all of them), once per
kernel set; the control loop once per task. Other compiles (the random streams, small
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
    edited. (Every loop that takes a ``CompiledEnsemble`` is safe from this
    for the rule, learner, weight and exploration modules: their tables and
    sources are part of the ensemble's numba type, :class:`KernelSet`.) The
    next run compiles every kernel afresh, once.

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


# --------------------------------------------------------------------------
# Dispatch by code, specialised by type: a kernel family's code table
# --------------------------------------------------------------------------


class KernelSet:
    """Which codes of each kernel family (``rule``, ``learner``, ``weights``) an ensemble's kernels compile.

    It travels into compiled code as a field of ``amrls.ensemble.CompiledEnsemble`` and holds no data: its
    numba type, :class:`KernelSetType`, carries the codes and a fingerprint of what they mean (the
    families' tables and the kernels' sources, ``amrls.ensemble.core.kernel_fingerprint``). A
    :class:`CodeTable`'s dispatcher, given a KernelSet, is compiled with one branch per code it carries
    (so a loop compiles only those kernels), and its last branch raises: a code outside the set never
    runs another family member. Since the fingerprint is part of the type, hence of every compiled
    signature, numba's on-disk cache finds no entry after a table or a kernel module changed, and
    compiles afresh instead of loading stale machine code.
    """

    __slots__ = ("families", "fingerprint")

    def __init__(self, families: dict[str, tuple[int, ...]], fingerprint: str):
        self.families = tuple(sorted((family, tuple(sorted(set(codes)))) for family, codes in families.items()))
        self.fingerprint = fingerprint

    def codes(self, family: str) -> tuple[int, ...]:
        return dict(self.families)[family]

    def __eq__(self, other):
        return isinstance(other, KernelSet) and (self.families, self.fingerprint) == (other.families,
                                                                                      other.fingerprint)

    def __hash__(self):
        return hash((self.families, self.fingerprint))

    def __repr__(self):
        return f"KernelSet({dict(self.families)!r}, {self.fingerprint!r})"


class KernelSetType(types.Type):
    """numba type of a :class:`KernelSet`: one type per (codes per family, fingerprint); it pickles as plain data."""

    def __init__(self, families, fingerprint: str) -> None:
        self.families = tuple((str(f), tuple(int(c) for c in codes)) for f, codes in families)
        self.fingerprint = fingerprint
        text = ";".join(f"{family}={','.join(map(str, codes))}" for family, codes in self.families)
        super().__init__(name=f"KernelSet[{text}@{fingerprint}]")

    def codes(self, family: str) -> tuple[int, ...]:
        return dict(self.families)[family]


if not JIT_DISABLED:
    from numba.core.imputils import lower_constant
    from numba.extending import NativeValue, box, models, overload, register_model, typeof_impl, unbox

    @typeof_impl.register(KernelSet)
    def _typeof_kernel_set(value, context):
        return KernelSetType(value.families, value.fingerprint)

    register_model(KernelSetType)(models.OpaqueModel)  # no data: everything is in the type

    @unbox(KernelSetType)
    def _unbox_kernel_set(typ, obj, c):
        return NativeValue(c.context.get_dummy_value())

    @box(KernelSetType)
    def _box_kernel_set(typ, val, c):
        return c.pyapi.unserialize(c.pyapi.serialize_object(KernelSet(dict(typ.families), typ.fingerprint)))

    @lower_constant(KernelSetType)
    def _constant_kernel_set(context, builder, ty, pyval):
        return context.get_dummy_value()


class CodeTable:
    """One kernel family's codes and, per code, the kernel that runs it: the one place a family member registers.

    ``family`` names the :class:`KernelSet` entry (``"rule"``); ``what`` is how messages name a member
    ("aggregation rule"); ``hooks`` the points where the family runs a kernel (one, ``"kernel"``, for a
    rule or a learner; five for a weight method). :meth:`register` adds a code with, per hook, its
    kernel and the arguments it reads (a comma-separated subset of the dispatcher's parameters), or
    ``None`` for "nothing to do at this hook"; :meth:`dispatcher` makes a function ``name(kernels, code,
    *params)`` that runs the hook's kernel of ``code`` — compiled, one explicit branch per code in
    ``kernels`` (a :class:`KernelSet`), the last raising ``ValueError`` — and :meth:`check` refuses a
    code with no kernel in one line, which is how a spec refuses it before anything compiles.
    """

    def __init__(self, family: str, what: str, hooks: tuple[str, ...] = ("kernel",)):
        self.family = family
        self.what = what
        self.tables: dict[str, dict] = {hook: {} for hook in hooks}

    def register(self, code: int, **hooks) -> None:
        """Add ``code`` with ``hook=(kernel, reads)`` or ``hook=None`` for every hook; another entry under a
        registered code is an error (two names may share a code and its kernels)."""
        if set(hooks) != set(self.tables):
            raise ValueError(f"a {self.what} registers {', '.join(self.tables)}; got {', '.join(hooks)}")
        for hook, entry in hooks.items():
            entry = None if entry is None else (entry[0], " ".join(entry[1].split()))
            table = self.tables[hook]
            if code in table and table[code] != entry:
                raise ValueError(f"{self.what} code {code} is registered already, with other kernels")
            table[code] = entry

    def check(self, code: int, name: str) -> int:
        """``code``, refused in one line unless it is registered (the spec's check, before anything compiles)."""
        if not all(code in table for table in self.tables.values()):
            raise ValueError(f"{self.what} {name!r} has code {code}, which has no kernel registered "
                             f"(register it with its {self.what} entry)")
        return code

    def codes(self) -> tuple[int, ...]:
        return tuple(sorted(next(iter(self.tables.values()))))

    def describe(self) -> str:
        """Every code, its kernels and what they read, as text (part of the kernels' fingerprint)."""
        return ";".join(f"{hook}:{code}:" + ("-" if entry is None else
                                            f"{entry[0].__module__}.{entry[0].__name__}({entry[1]})")
                        for hook, table in self.tables.items() for code, entry in sorted(table.items()))

    def dispatcher(self, name: str, params: str, hook: str = "kernel", *, table: dict | None = None):
        """``name(kernels, code, <params>)``: run the ``hook`` kernel of ``code`` with the arguments it reads.

        ``table`` (code -> ``(kernel, reads)`` or ``None``) replaces the registered one (the rules'
        compile-time properties); it is read when a dispatcher is first built for a set of codes (at
        compile time), so registrations made after this call count. Compiled, the dispatcher is an
        ``overload`` built for the codes of the KernelSet's type, a function of its own that LLVM inlines
        (``forceinline``; numba does not, see below); with ``NUMBA_DISABLE_JIT=1`` the same generated function runs as Python.
        """
        params = ", ".join(p.strip() for p in params.split(",") if p.strip())
        built = {}

        def build(codes):
            if codes not in built:
                built[codes] = self._generate(name, params, codes, self.tables[hook] if table is None else table)
            return built[codes]

        namespace = {"build": build, "family": self.family, "KernelSetType": KernelSetType}
        exec(f"def {name}(kernels, code, {params}):\n"  # noqa: S102  (a fixed template)
             f"    return build(kernels.codes(family))(kernels, code, {params})\n"
             f"def typer(kernels, code, {params}):\n"
             f"    if isinstance(kernels, KernelSetType):\n"
             f"        return build(kernels.codes(family))\n", namespace)
        stub = namespace[name]
        stub.__doc__ = f"Run the {self.what}'s {hook} of ``code`` (one of ``kernels``' {self.family} codes)."
        if not JIT_DISABLED:
            # Inlined by LLVM (forceinline: its machine code is the caller's, as an inlined kernel's), not by
            # numba: a numba-inlined overload makes numba run its dead-code elimination over the caller, whose
            # alias analysis misses arrays reached through a NamedTuple built in the caller (the pursuit loop's
            # per-predator state) and drops stores to them (the records changed).
            overload(stub, inline="never", jit_options=dict(_nrt=False, error_model="numpy", forceinline=True))(
                namespace["typer"])
        return stub

    def _generate(self, name, params, codes, table):
        """One dispatcher for ``codes``: a branch per kernel (codes sharing one share it), the last raising."""
        missing = [code for code in codes if code not in table]
        if missing:
            raise ValueError(f"{name}: no entry for {self.what} code(s) {missing}")
        branches: dict = {}
        for code in codes:
            branches.setdefault(table[code], []).append(code)
        lines = [f"def {name}(kernels, code, {params}):"]
        namespace = {}
        for k, (entry, members) in enumerate(branches.items()):
            lines.append(f"    if {' or '.join(f'code == {code}' for code in members)}:")
            if entry is None:
                lines.append("        return")
            else:
                namespace[f"_kernel{k}"] = entry[0]
                lines.append(f"        return _kernel{k}({entry[1]})")
        lines.append(f"    raise ValueError(\"amrls: a {self.what} code the ensemble's kernels were not \"")
        lines.append("                     \"compiled for \"")
        lines.append("                     \"(make the CompiledEnsemble with EnsembleSpec.compile())\")")
        exec("\n".join(lines), namespace)  # noqa: S102  (generated from the registered table)
        return namespace[name]
