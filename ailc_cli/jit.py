"""Compile options of the step loop: numba without its runtime, blocks inlined.

Every function that the RK4 step loop runs and that takes arrays is compiled
by :data:`loop_kernel`, ``njit(error_model="numpy", _nrt=False)``;
the blocks evaluated at every RK4 stage by :data:`stage_block`, the same plus
``inline="always"``; the long sums of grid rules by :data:`vector_kernel`,
the same plus reassociation.

``_nrt=False`` compiles a function without the Numba Runtime (NRT), the part of numba
that allocates arrays and reference-counts them. Two consequences, both
wanted here:

1. **No reference counting.** With the NRT, numba increments the count of
   every array argument when a function is entered and decrements it on
   every exit, one out-of-line call each. The closed-loop right-hand side
   takes about twenty arrays and runs four times per RK4 step, so the
   counting was about a fifth of the step (measured on the paper case:
   1.20 against 0.98 microseconds per step).
2. **No allocation, enforced.** Inside such a function ``np.empty``, array
   expressions and anything else that would allocate is a compile error
   (``TypingError``), so "nothing is allocated in the step loop" is checked
   by the compiler, not by review. Every buffer is made once, in Python, by
   :func:`ailc_cli.engine.layout.make_scratch`; views and indexing work as usual.

:data:`stage_block` functions are inlined by numba into their caller (at
numba's IR level, before LLVM sees them). Without it every stage called the
right-hand side, the rule layer and the arm's dynamics as out-of-line
functions, and a numba call passes each array as a struct of seven to nine
words and the loop parameters as fifty more, through the stack: inlining them
took the paper case from 0.94 to 0.68 microseconds per step. They stay
callable from Python on their own (tests and notebooks do).

:data:`vector_kernel` adds ``fastmath={"reassoc"}`` and nothing else of
fastmath (no flush of denormals; NaN and infinity keep their rules). A sum
over a long vector is one chain of dependent additions unless the compiler
may regroup it into partial sums on vector registers, which only
reassociation allows: about 3x for the 625 terms of ``W^T xi`` with grid
rules. Only two functions use it, both for M >= 64 rules (in practice grid
rules): ``W^T xi`` and the fused weight stage (``W^T xi``, the weight law and
the weights' RK4 update) in :mod:`ailc_cli.controllers.ailc_ffnn.kernel`. The grouping is fixed
when the loop is compiled for a processor, so a machine reproduces its own numbers bit for bit; a processor with other
vector widths may differ in the last bits. Such functions are not inlined
(an inlined function takes its caller's flags), so only long loops use them.

Scalar helpers (the blocks in :mod:`ailc_cli.controllers.ailc_ffnn`) use
:data:`scalar_block`. They hold no arrays, so the runtime flag does not matter to them;
but numba compiles such a helper once per signature, with the flags of
whichever caller compiled it first (numba issue #7168), so a helper called
from a :data:`vector_kernel` must be a :data:`stage_block` instead (inlined,
it takes each caller's flags): that is why ``adaptive_rate_scaled`` is one.

**Caching.** Only the generated steppers (:mod:`ailc_cli.engine.compose`,
decorated with :data:`stepper_kernel`) are cached on disk. numba's cache
checks only the source file of the function it compiled, not the files of
the functions it calls or inlines; so nothing else is cached (a block called
out of line would otherwise come from its own, possibly stale, cache), and
each stepper lives in a generated file whose *name* carries a hash of every
source file the loop depends on. An edit anywhere in them makes a new file,
hence a fresh compile; a cached stepper holds the machine code of all its
callees, so loading it compiles nothing.

``_nrt`` is an option of numba's CPU target (``numba.core.options``); the
leading underscore marks it as low-level, not deprecated. If a numba release
drops it, decorating raises at import, and ``tests/test_engine.py`` checks
that the loop functions are compiled without the runtime.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from numba import njit

if TYPE_CHECKING:  # numba's stubs: a decorator that keeps the function's signature (a Dispatcher of it)
    from numba.core.decorators import _JITWrapper

#: numba's private CPU-target option that compiles without the runtime (module docstring). numba's own
#: stubs list only the public options of ``njit``, so it is passed through this mapping.
_NO_RUNTIME: dict[str, Any] = {"_nrt": False}

#: Decorator of the step-loop functions (see the module docstring).
loop_kernel: _JITWrapper = njit(error_model="numpy", **_NO_RUNTIME)

#: Decorator of the blocks evaluated at every RK4 stage: a loop kernel inlined into its caller.
stage_block: _JITWrapper = njit(error_model="numpy", inline="always", **_NO_RUNTIME)

#: Decorator of the few long loops with a sum (grid rules' ``W^T xi``): a loop
#: kernel whose additions may be reassociated (see the module docstring).
vector_kernel: _JITWrapper = njit(error_model="numpy", fastmath={"reassoc"}, **_NO_RUNTIME)

#: Decorator of scalar helpers (no arrays: the runtime flag does not matter to them).
scalar_block: _JITWrapper = njit(error_model="numpy")

#: Decorator of the generated steppers' entry points, the only cached functions (module docstring).
stepper_kernel: _JITWrapper = njit(cache=True, error_model="numpy", **_NO_RUNTIME)
