"""The compiler of Swerve's hot-path kernels.

A kernel is a plain function of floats that returns a float or a flat tuple
of floats: the math of one block, with a region's parameters passed as
numbers. ``kernel`` compiles it with numba (``njit``, cached on disk, no
fast-math: the same IEEE operations in the same order, so the compiled
kernel returns the very floats the function as written does) where numba is
installed and ``SWERVE_JIT`` is not ``0``; otherwise it returns the function
as written. Either way ``f.py_func`` is the function as written, the pure-
Python path the tests compare the compiled one with.

Written for numba's subset of Python: math's functions but not
``math.hypot`` (numba's own differs from CPython's in the last bit) nor
``math.remainder`` (not supported), and float exponents (``x ** float(p)``:
numba raises a float to an integer power by repeated multiplication, which
rounds differently from ``pow``).
"""

from __future__ import annotations

import os

try:
    import numba
except ImportError:  # numba is a dependency; without it the kernels run as written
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
