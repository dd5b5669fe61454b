"""The decorators of the compiled kernels: numba's nopython JIT with Python's arithmetic.

A few per-step loops (Alg. 1's Newton solve, Alg. 2's window fits, the terrain model's step,
the odometry's least squares) run as machine code: in Python their cost is the interpreter's,
one bytecode per float operation. :func:`kernel` compiles a function for the given signature
when its module is imported, and caches the machine code on disk beside the source (numba's
``cache=True``; a read-only install falls back to the user's cache directory), so only the
first import on a machine compiles. :func:`formula` marks a function a kernel may call that
stays a plain Python function too (e.g. a formula written once for floats and numpy arrays):
it is compiled into each kernel calling it, for the types that kernel gives it.

numba's cache of a kernel is invalidated when the kernel's own source file changes, not when
another file's code it calls does (nor when the options here change: then delete the caches,
``find . -name '*.nbi' -delete``). So a formula lives in the module of the kernels that use it,
a kernel calls only kernels of its own module, and Python chains kernels of different modules.

The arithmetic is Python's, operation for operation: no fast-math (no reassociation, no fused
multiply-add contraction), the same libm for ``math`` functions, and Python's error model (a
division by zero raises ``ZeroDivisionError`` as it would in Python). A kernel written in the
order of the Python it replaces gives the same floats to the bit. ``NUMBA_DISABLE_JIT=1`` runs
every kernel as the plain Python function it is (for a debugger); the function itself is also
``kernel(...)(f).py_func``.
"""

import numba
from numba.extending import register_jitable

#: The compiler's options: Python's error model, no fast-math.
_OPTIONS = dict(error_model='python', fastmath=False)


def kernel(signature):
    """``numba.njit(signature, cache=True)`` with Python's error model and no fast-math."""
    return numba.njit(signature, cache=True, **_OPTIONS)


def formula(function):
    """``function`` itself, also callable from kernels (numba's ``register_jitable``)."""
    return register_jitable(**_OPTIONS)(function)
