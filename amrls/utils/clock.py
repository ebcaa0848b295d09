"""The CPU time of the calling thread, callable from compiled code (also inside ``prange``).

``objmode`` blocks or a ctypes binding would do, but numba can cache neither
inside a parallel function (objmode: "missing Environment" on reload; ctypes:
"dynamic globals"), so libc's ``clock_gettime`` is bound by its symbol name,
which the process has already loaded. The pointer to the ``timespec`` is
passed as a pointer-sized integer, which is how the x86-64 and AArch64 calling
conventions pass a pointer anyway.

With the JIT disabled (``NUMBA_DISABLE_JIT=1``) the body would run as Python,
where "calling" the external function only builds a numba type signature:
libc is never called and the clock reads 0 for ever. :func:`thread_cpu_time`
is then a twin over Python's ``time.thread_time``, the same clock
(``CLOCK_THREAD_CPUTIME_ID`` on Linux).
"""

from __future__ import annotations

import statistics
import time
from typing import NamedTuple

import numpy as np
from numba import njit, types

from amrls.utils.jit import JIT_DISABLED

_clock_gettime = types.ExternalFunction("clock_gettime", types.int32(types.int32, types.intp))
_THREAD_CLOCK = getattr(time, "CLOCK_THREAD_CPUTIME_ID", 3)


@njit(cache=True)
def thread_cpu_time() -> float:
    """Seconds of CPU time this thread has used (``clock_gettime(CLOCK_THREAD_CPUTIME_ID)``)."""
    timespec = np.zeros(2, dtype=np.int64)  # struct timespec {time_t tv_sec; long tv_nsec;}
    _clock_gettime(_THREAD_CLOCK, timespec.ctypes.data)
    return timespec[0] + 1e-9 * timespec[1]


if JIT_DISABLED:

    def thread_cpu_time() -> float:  # noqa: F811 (the pure-Python twin, see the module docstring)
        """Seconds of CPU time this thread has used (``time.thread_time``)."""
        return time.thread_time()


class Rates(NamedTuple):
    """Steps per second over several repeats of the same work: the fastest repeat and the median one."""

    best: float
    median: float


def measure_rates(run, repeats: int = 5, timer=time.perf_counter) -> Rates:
    """Steps per second of ``repeats`` calls of ``run()``, which returns the steps it took.

    As with ``timeit``, the fastest repeat is the one least disturbed by the
    rest of the machine (the work itself is deterministic); the median says
    how much the machine moved the others.
    """
    if repeats < 1:
        raise ValueError(f"repeats must be ≥ 1, got {repeats}")
    rates = []
    for _ in range(repeats):
        start = timer()
        steps = run()
        rates.append(steps / (timer() - start))
    return Rates(max(rates), statistics.median(rates))

