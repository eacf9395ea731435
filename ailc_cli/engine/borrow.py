"""Borrowed array views for the compiled loop: no reference counting.

numba reference-counts every array it passes to a function or aliases into
an inlined one: two atomic operations per array per call. The closed-loop
right-hand side takes about twenty arrays and runs four times per step,
millions of times per trial, and the counting alone cost as much as the
arithmetic (measured: 0.78 s against 0.40 s for 2.4 million evaluations of
the paper case). :func:`borrow` returns a view of the same memory whose
meminfo is null, which numba's ``NRT_incref``/``NRT_decref`` skip.

Safety rule: borrow only arrays that outlive every use of the view. In this
package that means arrays passed in as arguments of the compiled function
that borrows them: the caller holds them for the whole call. Never borrow a
local ``np.empty`` inside a compiled function (numba may free it after its
last use) and never return a borrowed view.
"""

from __future__ import annotations

from numba import config, types
from numba.extending import intrinsic


def _identity(arr):
    """Without the JIT (``NUMBA_DISABLE_JIT=1``) there is no reference counting to skip."""
    return arr


@intrinsic
def _borrow(typingctx, arr):
    """View of ``arr`` without a meminfo (not reference-counted); see module doc."""
    if not isinstance(arr, types.Array):
        return None

    def codegen(context, builder, sig, args):
        view = context.make_array(sig.args[0])(context, builder, args[0])
        view.meminfo = context.get_constant_null(types.MemInfoPointer(types.voidptr))
        view.parent = context.get_constant_null(types.pyobject)
        return view._getvalue()

    return arr(arr), codegen


borrow = _identity if config.DISABLE_JIT else _borrow
