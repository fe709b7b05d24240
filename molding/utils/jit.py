"""Optional numba compilation of the scalar kernels.

The kernels (the press's :mod:`molding.press.kernel` and the faults', the algorithms'
:mod:`molding.algorithms.kernels` and the supervisor's, the compiled closed-loop cycle that
the batch engine runs in :func:`threads` threads, the experiments' analysis) are written as plain scalar Python functions and
compiled with ``numba.njit`` when numba is importable and the environment
variable ``MOLDING_NUMBA`` is not ``0``. Without numba the very same functions
run as plain Python (the pure-NumPy path), only slower. A compiled function
keeps its Python original as ``.py_func`` (tests compare the two).

numba counts the references of an array atomically at every call that passes
it; the hot kernels pass :func:`pointer` s (the data pointer, indexed like the
array) or :func:`borrowed` views (an array without a count) of arrays that
their caller keeps alive. Without numba both return the array itself.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from molding.utils import paths

__all__ = ["njit", "borrowed", "pointer", "threads", "HAVE_NUMBA"]

HAVE_NUMBA = False
if os.environ.get("MOLDING_NUMBA", "1") != "0":
    try:
        import numba

        HAVE_NUMBA = True
    except ImportError:  # pragma: no cover - numba is in requirements.txt
        pass

#: Modules whose compiled functions call each other. numba's on-disk cache
#: checks only the source file of the function it caches, so a kernel that
#: inlines another module's function (the compiled cycle links the press)
#: would keep a stale copy after that module changes: the cache lives in a
#: folder named by a digest of all of them instead.
KERNEL_SOURCES = (
    "utils/jit.py",
    "press/kernel.py",
    "press/faults.py",
    "algorithms/kernels.py",
    "algorithms/supervision.py",
    "experiments/compiled.py",
    "experiments/kernels.py",
    "testbed/contract.py",
    "testbed/stepper.py",
    "benchmark/controllers.py",
)
_HERE = Path(__file__).resolve().parents[1]  # the package's folder
_DIGEST = hashlib.sha256(b"".join((_HERE / name).read_bytes() for name in KERNEL_SOURCES))


def cache_root():
    """The folder of numba's on-disk cache of the kernels (below it, one per :data:`KERNEL_SOURCES`
    digest).

    In a source checkout, the package's own ``__pycache__`` (as Python's bytecode). An
    installed package never writes into itself: its cache goes to ``NUMBA_CACHE_DIR`` (numba's
    own variable) if set, else to the user cache directory (``platformdirs``, e.g.
    ``~/.cache/molding``).
    """
    if paths.ROOT is not None:
        return _HERE / "__pycache__"
    env = os.environ.get("NUMBA_CACHE_DIR")
    if env:
        return Path(env) / "molding"
    import platformdirs

    return Path(platformdirs.user_cache_dir("molding", appauthor=False))


#: numba's cache of this version of the kernels.
CACHE_DIR = cache_root() / ("numba-" + _DIGEST.hexdigest()[:16])

if HAVE_NUMBA:

    def njit(fn=None, *, inline="never", nogil=False):
        """``numba.njit`` with an on-disk cache in :data:`CACHE_DIR`, IEEE arithmetic
        (no fastmath); ``nogil`` releases the GIL while the compiled function runs, so
        that threads run it in parallel."""
        deco = numba.njit(cache=True, fastmath=False, inline=inline, nogil=nogil)

        def wrap(f):
            previous = numba.config.CACHE_DIR
            numba.config.CACHE_DIR = str(CACHE_DIR)
            try:
                return deco(f)
            finally:
                numba.config.CACHE_DIR = previous

        return wrap if fn is None else wrap(fn)

    from numba import types
    from numba.extending import intrinsic

    @intrinsic
    def _data_pointer(typingctx, arr):
        def codegen(context, builder, sig, args):
            return context.make_array(sig.args[0])(context, builder, args[0]).data

        return types.CPointer(arr.dtype)(arr), codegen

    @numba.njit(inline="always")
    def borrowed(a):
        """A view of the C-contiguous ``a`` without a reference count (the caller
        keeps ``a`` alive): passing it to a compiled function costs no atomic
        increment and decrement."""
        return numba.carray(_data_pointer(a), a.shape)

    @numba.njit(inline="always")
    def pointer(a):
        """The data pointer of the C-contiguous ``a`` (indexing reads and writes its
        elements; no reference count and no bookkeeping at calls)."""
        return _data_pointer(a)

    def threads():
        """How many threads run compiled work in parallel: numba's thread count
        (``NUMBA_NUM_THREADS``, by default one per core)."""
        return numba.get_num_threads()

else:

    def threads():
        """One: without numba the kernels hold the GIL, so threads would not run in parallel."""
        return 1

    def borrowed(a):
        return a

    pointer = borrowed

    def njit(fn=None, *, inline="never", nogil=False):
        """No numba: return the function unchanged (with ``py_func`` pointing to itself)."""

        def wrap(f):
            f.py_func = f
            return f

        return wrap if fn is None else wrap(fn)
