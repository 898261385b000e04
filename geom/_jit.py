"""The one place numba is configured.

Every kernel in :mod:`geom._kernels` is a plain Python function decorated with
:func:`njit` (serial) or :func:`pjit` (``parallel=True``, for the batched outer
loops that use ``numba.prange``). Both compile lazily on first call, cache the
machine code on disk (``cache=True``) and never use ``fastmath``: reassociating
floating-point operations would break the error bounds of the orientation
predicates and the signs of determinants. A dispatcher's ``.py_func`` runs the
same algorithm in plain Python for debugging.
"""

import numba

__all__ = ["njit", "pjit", "prange"]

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
