"""The one compilation setting every per-step kernel uses.

Kernels are compiled with ``cache=True`` (compile time is part of the user's
wait; the on-disk cache makes it a one-time cost) and with numba's runtime
(NRT) reference counting switched off. Kernels never allocate — every buffer
comes from the caller — and a non-inlined call to a function with array
arguments otherwise pays an atomic incref/decref per array: measured here,
a selection step went from ~130 ns to ~24 ns without it.

:func:`flat_view` gives a kernel the 1-D view of a C-contiguous array that
the sparse trace lists index (``amrls.learners.kernels``).
"""

from numba import njit, types
from numba.core.imputils import impl_ret_borrowed
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array


def kernel(fn=None, *, inline="never"):
    """Compile ``fn`` as a cached, non-allocating, reference-count-free numba kernel.

    ``@kernel(inline="always")`` marks the small kernels of the per-step path
    (action selection, aggregation, the TD update): numba then inlines their
    IR into each caller, which removes the call (arguments are passed as
    exploded array headers, dozens of words per call) and lets LLVM optimise
    across them. It costs compile time, so only the hot path uses it.
    """
    if fn is None:
        return lambda f: kernel(f, inline=inline)
    return njit(cache=True, _nrt=False, error_model="numpy", inline=inline)(fn)


@intrinsic
def flat_view(typingctx, array):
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
