"""Optional numba compilation of the scalar kernels.

The press (:mod:`molding._press`) and the batch closed loop
(:mod:`molding.batch`) are written as plain scalar Python functions and
compiled with ``numba.njit`` when numba is importable and the environment
variable ``MOLDING_NUMBA`` is not ``0``. Without numba the very same functions
run as plain Python (the pure-NumPy path), only slower. A compiled function
keeps its Python original as ``.py_func`` (tests compare the two).
"""

from __future__ import annotations

import os

__all__ = ["njit", "prange", "HAVE_NUMBA"]

HAVE_NUMBA = False
if os.environ.get("MOLDING_NUMBA", "1") != "0":
    try:
        import numba

        HAVE_NUMBA = True
    except ImportError:  # pragma: no cover - numba is in requirements.txt
        pass

if HAVE_NUMBA:
    prange = numba.prange

    def njit(fn=None, *, parallel=False):
        """``numba.njit`` with an on-disk cache, IEEE arithmetic (no fastmath)."""
        deco = numba.njit(cache=True, parallel=parallel, fastmath=False)
        return deco if fn is None else deco(fn)

else:
    prange = range

    def njit(fn=None, *, parallel=False):
        """No numba: return the function unchanged (with ``py_func`` pointing to itself)."""

        def wrap(f):
            f.py_func = f
            return f

        return wrap if fn is None else wrap(fn)
