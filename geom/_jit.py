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
from numba.core import types as _types
from numba.core.registry import CPUDispatcher as _CPUDispatcher

from . import _notice

__all__ = [
    "njit", "pjit", "prange", "serial_and_parallel", "n_chunks", "chunk_bounds",
]

prange = numba.prange

_OPTIONS = {"cache": True, "fastmath": False, "nogil": True, "error_model": "numpy"}


class _Dispatcher(_CPUDispatcher):
    """numba's CPU dispatcher, but a call from compiled code compiles the callee for the
    plain types of its arguments, not for the constants the caller passes.

    numba types a constant argument such as the ``0`` in ``f(buf, 0, n)`` as
    ``Literal[int](0)`` and compiles a separate specialization of ``f`` for every
    combination of constants its callers pass (the expansion arithmetic of
    :mod:`geom._kernels.predicates` was compiled in a dozen variants, the tree build
    twice). None of our kernels needs a literal argument (``numba.literally``), and LLVM
    still propagates the constants where it inlines the callee.
    """

    def get_call_template(self, args, kws):
        return super().get_call_template(
            tuple(_types.unliteral(a) for a in args),
            {name: _types.unliteral(a) for name, a in kws.items()})


def njit(function=None, **kwargs):
    """``numba.njit`` with the project's options (cache on, fastmath off), compiling one
    specialization per argument types (see :class:`_Dispatcher`)."""
    options = dict(_OPTIONS)
    options.update(kwargs)
    options["fastmath"] = False
    if function is None:
        return lambda function: njit(function, **options)
    if numba.config.DISABLE_JIT:
        return function
    cache = options.pop("cache")
    options.update(nopython=True, boundscheck=None)  # what numba.njit sets
    dispatcher = _Dispatcher(py_func=function, locals={}, targetoptions=options)
    if cache:
        dispatcher.enable_caching()
    return dispatcher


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
