"""Input validation shared by ``geom``, ``sim`` and user code that builds on them.

The checks every public constructor and query of ``geom`` makes at its boundary, public so
that ``sim`` and a user's own :class:`geom.Shape` subclass validate their arguments with the
same rules and the same messages. Every failure is a ``ValueError`` naming the argument and
the problem; kernels never validate.

Examples
--------
>>> from geom.validation import as_positive, as_vector
>>> as_vector([1, 2, 3], "center")
array([1., 2., 3.])
>>> as_positive(-1.0, "radius")
Traceback (most recent call last):
...
ValueError: radius must be positive, got -1.0
"""

from ._array import (
    as_array,
    as_finite_scalar,
    as_indices,
    as_nonnegative,
    as_points,
    as_positive,
    as_segments,
    as_vector,
)

__all__ = [
    "as_array",
    "as_points",
    "as_segments",
    "as_vector",
    "as_positive",
    "as_nonnegative",
    "as_finite_scalar",
    "as_indices",
]
