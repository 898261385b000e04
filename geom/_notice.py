"""The notice printed when a first call compiles kernels.

A first call of a query compiles its numba kernels (seconds to tens of seconds) and
caches them on disk; without a word it looks hung. :mod:`geom._jit` reports every
compile to :func:`compiling`, which prints one line per query kind and process on the
``"geom"`` logger at WARNING level: Python's last-resort handler shows it on stderr
when the application configured no logging. Silence it with
``logging.getLogger("geom").setLevel(logging.ERROR)``.

This module imports nothing heavy, so ``import geom`` stays free of numba.
"""

import contextlib
import logging
import threading

__all__ = ["compile_notice", "compiling", "logger"]

logger = logging.getLogger("geom")
_context = threading.local()
_announced: set[str] = set()
_lock = threading.Lock()


@contextlib.contextmanager
def compile_notice(label):
    """Name what runs in this block (``"TriangleMesh.contains"``) in the compile notice.

    The outermost label wins: a query that calls another query is announced once, under
    its own name.
    """
    outer = getattr(_context, "label", None)
    if outer is None:
        _context.label = label
    try:
        yield
    finally:
        if outer is None:
            _context.label = None


def compiling(module):
    """Called by numba's compile event; ``module`` is the compiled function's module."""
    label = getattr(_context, "label", None)
    if label is None:
        if not module.startswith("geom"):
            return
        label = module
    with _lock:
        if label in _announced:
            return
        _announced.add(label)
    logger.warning("geom: compiling %s kernels (first use; cached afterwards)", label)
