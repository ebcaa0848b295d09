"""``amrls.utils.jit``: the kernels' pure-Python twins without the JIT.

The twins are chosen at import, so each mode is tested in the process that
runs in it (CI runs these tests once compiled and once with
``NUMBA_DISABLE_JIT=1``); one test starts a child process without the JIT so
that the plain ``python -m pytest`` checks the switch too.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numba
import numpy as np
import pytest

from amrls.utils import jit
from amrls.utils.jit import JIT_DISABLED, flat_view, kernel

needs_jit = pytest.mark.skipif(JIT_DISABLED, reason="NUMBA_DISABLE_JIT=1: checks numba's compiled objects")
only_without_jit = pytest.mark.skipif(not JIT_DISABLED, reason="checks the pure-Python twins (NUMBA_DISABLE_JIT=1)")


@kernel
def _flat_write(a, index, value):
    flat = flat_view(a)
    flat[index] = value
    return flat.shape[0]


# -- flat_view and kernel, in whichever mode this process runs --------------------------------------------

def test_flat_view_writes_through_to_the_array():
    a = np.zeros((2, 3, 4))
    assert _flat_write(a, 17, 1.5) == 24
    assert a[1, 1, 1] == 1.5 and a.sum() == 1.5  # slot 17 = 1·12 + 1·4 + 1


def test_flat_view_refuses_a_non_contiguous_array():
    a = np.zeros((4, 6))
    # Compiled, the intrinsic does not type a non-C layout; in Python a reshape would copy and lose the write.
    expected = TypeError if JIT_DISABLED else numba.core.errors.TypingError
    with pytest.raises(expected):
        _flat_write(a[:, ::2], 1, 1.0)
    assert not a.any()


@needs_jit
def test_with_the_jit_the_names_are_the_compiled_objects():
    assert flat_view is jit._flat_view_compiled

    def add_one(x):
        return x + 1

    compiled = kernel(add_one)
    assert isinstance(compiled, numba.core.registry.CPUDispatcher) and compiled.py_func is add_one
    assert compiled.targetoptions["_nrt"] is False and compiled.targetoptions["error_model"] == "numpy"
    # wraparound only matters in Python: compiled, it gives the same dispatcher options.
    assert kernel(wraparound=True)(add_one).targetoptions == compiled.targetoptions


@only_without_jit
def test_without_the_jit_kernels_are_plain_python():
    def add_one(x):
        return x + 1

    assert kernel(add_one) is add_one
    assert flat_view is jit._flat_view_python
    with pytest.raises(TypeError, match="flat_view needs a C-contiguous NumPy array, got list"):
        flat_view([1, 2])


@only_without_jit
def test_without_the_jit_wraparound_kernels_wrap_silently(recwarn):
    @kernel(wraparound=True)
    def square(x):
        return x * x

    @kernel
    def square_loudly(x):
        return x * x

    big = np.uint64(2**40 + 3)
    assert square(big) == np.uint64((int(big) ** 2) % 2**64)
    assert not recwarn.list
    with pytest.warns(RuntimeWarning, match="overflow"):
        square_loudly(big)  # numpy's warning, which wraparound=True is there to silence


def test_a_process_without_the_jit_uses_the_twins():
    script = textwrap.dedent("""
        import numpy as np
        from amrls.utils import clock, jit
        assert jit.JIT_DISABLED and jit.flat_view is jit._flat_view_python
        a = np.zeros((2, 2))
        jit.flat_view(a)[3] = 1.0
        start = clock.thread_cpu_time()
        sum(i * i for i in range(300_000))
        print(a[1, 1], clock.thread_cpu_time() > start)
    """)
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["1.0", "True"]
