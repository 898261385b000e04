"""The one place numba is configured.

Every kernel in :mod:`geom._kernels` is a plain Python function decorated with
:func:`njit` (serial) or :func:`pjit` (``parallel=True``, for the batched outer
loops that use ``numba.prange``). Both compile lazily on first call, cache the
machine code on disk (``cache=True``) and never use ``fastmath``: reassociating
floating-point operations would break the error bounds of the orientation
predicates and the signs of determinants. A dispatcher's ``.py_func`` runs the
same algorithm in plain Python for debugging.
"""

import types

import numba
import numpy as np
from numba.core import event as _event

from . import _notice

__all__ = [
    "njit", "pjit", "prange", "serial_and_parallel", "n_chunks", "chunk_bounds",
]

prange = numba.prange

_OPTIONS = {"cache": True, "fastmath": False, "nogil": True, "error_model": "numpy"}


def njit(*args, **kwargs):
    """``numba.njit`` with the project's options (cache on, fastmath off)."""
    options = dict(_OPTIONS)
    options.update(kwargs)
    options["fastmath"] = False
    return numba.njit(*args, **options)


def pjit(*args, **kwargs):
    """Like :func:`njit` with ``parallel=True`` (use ``prange`` for the outer loop)."""
    kwargs.setdefault("parallel", True)
    return njit(*args, **kwargs)


def serial_and_parallel(function):
    """Compile ``function`` twice: serially (``prange`` acts as ``range``) and in parallel.

    Waking numba's thread pool costs from microseconds on an idle machine to tens of
    milliseconds on a busy one, so batched queries call the serial twin for small
    batches. The twin is a copy of the function under another qualified name, so the
    two get separate on-disk cache entries (numba's cache key does not include the flags).

    Returns
    -------
    (serial, parallel) : two numba dispatchers of the same algorithm
    """
    twin = types.FunctionType(
        function.__code__, function.__globals__, function.__name__ + "_serial",
        function.__defaults__, function.__closure__,
    )
    twin.__qualname__ = function.__qualname__ + "_serial"
    twin.__doc__ = function.__doc__
    return njit(twin), pjit(function)


def n_chunks(n):
    """Chunks to split ``n`` batched rows into: a few per thread for load balance, never
    more chunks than rows."""
    return max(1, min(n, 8 * numba.get_num_threads()))


@njit
def chunk_bounds(n, n_chunks):
    """``(n_chunks + 1,)`` intp boundaries splitting ``range(n)`` into near-equal chunks."""
    bounds = np.empty(n_chunks + 1, np.intp)
    for c in range(n_chunks + 1):
        bounds[c] = (n * c) // n_chunks
    return bounds


# ---- the first-use notice ---------------------------------------------------------------
#
# numba fires its "numba:compile" event only on a cache miss (a load from the on-disk cache
# fires none), so listening to it tells a user exactly when a first call is compiling and
# would otherwise look hung. geom._notice says what is running and prints the notice.


class _CompileListener(_event.Listener):
    def on_start(self, event):
        function = getattr(event.data["dispatcher"], "py_func", None)
        _notice.compiling(getattr(function, "__module__", "") or "")

    def on_end(self, event):
        pass


_event.register("numba:compile", _CompileListener())
