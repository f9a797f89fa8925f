"""The compiler of Swerve's hot-path kernels.

A kernel is a plain function of floats (or of float arrays, in n joints)
that returns floats or a flat tuple or array: the math of one block, with a
region's parameters passed as numbers. ``kernel`` compiles it with numba
(``njit``, cached on disk, no fast-math) where numba is installed
(``pip install "swerve[fast]"``) and ``SWERVE_JIT`` is not ``0``; otherwise it
returns the function as written. Either way ``f.py_func`` is the function as
written, the pure-Python path the tests compare the compiled one with (to
1e-12; AutoDiffXd takes that path).

Compiled and as written run the same IEEE operations in the same order, with
three exceptions the kernels are written around: LLVM folds a power by a
constant (x ** 2.0 becomes x * x, rounding differently from pow), so powers
by constants are written as products and defaults that would be constants
are passed; numba raises a float to an int power by repeated
multiplication, so exponents are floats; numba's linear algebra raises on
non-finite values, so the n-joint kernels test for them first. The paper's
2 x 2 kernels then give the very floats the functions as written give (its
golden figures do not move); the n-joint ones, whose products of matrices
BLAS sums in its own order, agree to rounding.

A kernel calls only kernels of its own module: numba renews a kernel's
cached machine code when the kernel's own file changes, not when the file of
a kernel it calls does (tests/test_kernels.py reads the modules for it).

Compiling pays in long runs, not in short ones: numba costs a process about
0.7 s to load (its import and its first call), and the first run after an
install compiles the kernels it calls (seconds) into numba's cache
(docs/performance.md measures both).

Written for numba's subset of Python: math's functions but not
``math.hypot`` (numba's own differs from CPython's in the last bit) nor
``math.remainder`` (not supported).
"""

from __future__ import annotations

import os

try:
    import numba
except ImportError:  # the "fast" extra: without it the kernels run as written
    numba = None

COMPILED = numba is not None and os.environ.get("SWERVE_JIT", "1") != "0"
"""Whether the kernels are compiled (numba installed and SWERVE_JIT != "0")."""


def kernel(function):
    """``function`` compiled by numba (COMPILED), or as written; ``.py_func``
    is the function as written in both cases."""
    if not COMPILED:
        function.py_func = function
        return function
    return numba.njit(cache=True, nogil=True)(function)
