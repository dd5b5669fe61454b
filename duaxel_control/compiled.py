"""The decorator of the compiled kernels: numba's nopython JIT with Python's arithmetic.

A few per-step loops (Alg. 2's window fits) run as machine code: in Python their cost is the
interpreter's, one bytecode per float operation. :func:`kernel` compiles a function for the
given signature when its module is imported, and caches the machine code on disk beside the
source (numba's ``cache=True``; a read-only install falls back to the user's cache directory),
so only the first import on a machine compiles. numba's cache of a kernel is invalidated when
its own source file changes, not when another file's code it calls does: a kernel calls only
kernels of its own module, and the Python caller chains kernels of different modules.

The arithmetic is Python's, operation for operation: no fast-math (no reassociation, no fused
multiply-add contraction), the same libm for ``math`` functions, and Python's error model (a
division by zero raises ``ZeroDivisionError`` as it would in Python). A kernel written in the
order of the Python it replaces gives the same floats to the bit. ``NUMBA_DISABLE_JIT=1`` runs
every kernel as the plain Python function it is (for a debugger); the function itself is also
``kernel(...)(f).py_func``.
"""

import numba


def kernel(signature):
    """``numba.njit(signature, cache=True)`` with Python's error model and no fast-math."""
    return numba.njit(signature, cache=True, error_model='python', fastmath=False)
