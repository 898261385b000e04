"""Input validation for the public API.

Public functions call these once, at the boundary; kernels never validate.
Every failure is a ``ValueError`` that names the argument and the problem.
"""

import numbers

import numpy as np

__all__ = [
    "as_array",
    "as_points",
    "as_segments",
    "as_vector",
    "as_positive",
    "as_nonnegative",
    "as_finite_scalar",
    "as_indices",
    "check_magnitudes",
    "unbatch",
    "frozen",
    "freeze_attributes",
]


def as_array(value, name, ndim=None, width=None, dtype=np.float64, finite=True) -> np.ndarray:
    """Convert ``value`` to a C-contiguous array, checking its shape and values.

    Parameters
    ----------
    value : array_like
        The user's input.
    name : str
        Argument name used in error messages.
    ndim : int, optional
        Required number of dimensions.
    width : int, optional
        Required size of the last axis.
    dtype : numpy dtype
        float64 (default) or an integer dtype (``np.intp``).
    finite : bool
        For float arrays, reject NaN and inf.

    Returns
    -------
    ndarray
        C-contiguous array of ``dtype`` (a copy only when needed).

    Examples
    --------
    >>> from geom.validation import as_array
    >>> as_array([[1, 2, 3]], "points", ndim=2, width=3)
    array([[1., 2., 3.]])
    >>> as_array([1.0, float("nan")], "heights")
    Traceback (most recent call last):
    ...
    ValueError: heights must be finite, found nan at index 1
    """
    if isinstance(value, (str, bytes)):
        raise ValueError(f"{name} must be numeric, got a string {value!r}")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} could not be read as an array: {error}") from None
    if raw.dtype == object or raw.dtype.kind in "USVMmc":
        raise ValueError(f"{name} must be real numbers, got dtype {raw.dtype}")
    if np.issubdtype(dtype, np.integer):
        if raw.size and raw.dtype.kind not in "iub":
            if raw.dtype.kind == "f" and np.all(np.isfinite(raw)) and np.all(raw == np.round(raw)):
                pass
            else:
                raise ValueError(f"{name} must hold integers, got dtype {raw.dtype}")
        if raw.size and raw.dtype.kind in "uf":
            # values beyond the target type would wrap (uint64 2**63 becomes negative) or
            # overflow in the cast: report them as the values they are
            info = np.iinfo(dtype)
            high, low = raw.max(), raw.min()
            if high > info.max or low < info.min:
                bad = high if high > info.max else low
                raise ValueError(f"{name} holds {int(bad)}, out of range for {np.dtype(dtype)} "
                                 f"(at most {info.max})")
    if ndim is not None and raw.ndim != ndim:
        raise ValueError(f"{name} must have {ndim} dimension(s), got shape {raw.shape}")
    if width is not None and (raw.ndim == 0 or raw.shape[-1] != width):
        raise ValueError(f"{name} must have {width} columns (last axis), got shape {raw.shape}")
    array = np.ascontiguousarray(raw, dtype=dtype)
    if finite and array.dtype.kind == "f" and array.size and not np.all(np.isfinite(array)):
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(array))[0])
        where = bad[0] if len(bad) == 1 else bad
        raise ValueError(f"{name} must be finite, found {array[bad]} at index {where}")
    return array


# Coordinates accepted by TriangleMesh (vertices, query points, segment ends). Its float64
# kernels multiply coordinate differences: up to four in the closest-point and segment
# kernels, up to eight in the winding number's far field (second and third moments times
# powers of the offset). Every nonzero |x| within [2**-100, 2**100] keeps each nonzero
# difference within [2**-152, 2**101] (2**-152 is an ulp of 2**-100) and those products
# normal floats: eighth powers up to 2**808, fourth powers down to 2**-608. Outside about
# 1e-77 .. 1e77 the closest points and crossings were measured wrong (wrong features, inf
# distances, NaN normals), the winding number from about 2**146.
MIN_COORDINATE = 2.0**-100
MAX_COORDINATE = 2.0**100


# Coordinates accepted by the analytic primitives (Sphere, Box, Cylinder, Capsule): their
# kernels rescale products (norm3, ball_interval) but subtract and add coordinates; with
# every |x| <= 2**1022 (about 4.5e307) differences, sums of two and vector lengths stay
# finite (beyond, e.g. a cylinder from -1e308 to 1e308, they overflowed to NaN answers).
MAX_PRIMITIVE_COORDINATE = 2.0**1022


def check_magnitudes(array, name, high=MAX_COORDINATE, low=MIN_COORDINATE, entrywise=False):
    """Raise ``ValueError`` naming ``name`` unless the float ``array`` is in the supported
    coordinate range: every entry has ``|x| <= high``, and the array's scale (its largest
    ``|x|``) is 0 or at least ``low`` (by default ``MAX_COORDINATE`` and
    ``MIN_COORDINATE``, TriangleMesh's and KDTree's). Single entries far below the scale
    are fine: next to the others they are rounding, not geometry. Query points pass
    ``low=0``: the shape's own scale is what keeps its kernels' products normal floats.
    ``entrywise=True`` applies ``low`` to every nonzero entry instead (KDTree: a squared
    distance between entries below it would underflow and decide neighbours wrongly).

    Returns ``array`` unchanged.
    """
    array = np.asarray(array)
    if array.size == 0:
        return array
    magnitude = np.abs(array)
    bad = magnitude > high
    if entrywise and low > 0.0:
        bad |= (magnitude < low) & (magnitude != 0.0)
    if bad.any():
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        value = float(array[where]) if array.ndim else float(array)
        at = f" at index {where}" if array.ndim else ""
        span = (f"0 or 2**{int(np.log2(low))} <= |x| <= 2**{int(np.log2(high))} (about "
                f"{low:.2g} to {high:.2g})" if entrywise and low > 0.0
                else f"|x| <= 2**{int(np.log2(high))} (about {high:.2g})")
        raise ValueError(f"{name} holds {value!r}{at}, outside the supported coordinate "
                         f"range {span}; rescale the input (a power of two scales exactly)")
    scale = float(magnitude.max())
    if low > 0.0 and 0.0 < scale < low:
        raise ValueError(f"{name} has coordinates of magnitude at most {scale!r}, below the "
                         f"supported scale 2**{int(np.log2(low))} (about {low:.2g}); rescale "
                         f"the input (a power of two scales exactly)")
    return array


def as_points(points, name="points", dim=3) -> tuple[np.ndarray, bool]:
    """Validate a batch of points.

    Parameters
    ----------
    points : array_like, (n, dim) or (dim,)
        Query points; a single point gives ``single=True``.
    name : str
        Argument name for error messages.

    Returns
    -------
    points : (n, dim) float64, C-contiguous
    single : bool
        True when the input was one ``(dim,)`` point (results are unbatched).

    Examples
    --------
    >>> from geom.validation import as_points
    >>> as_points([1, 2, 3])
    (array([[1., 2., 3.]]), True)
    >>> as_points([[1, 2]])
    Traceback (most recent call last):
    ...
    ValueError: points must have shape (n, 3) or (3,), got (1, 2)
    """
    array = as_array(points, name)
    if array.ndim == 1 and array.shape[0] == dim:
        return array.reshape(1, dim), True
    if array.ndim == 2 and array.shape[1] == dim:
        return array, False
    if array.ndim == 2 and array.shape[0] == 0:
        # an empty batch must still have the right width: (0, 2) is a mistake, not (0, 3)
        raise ValueError(f"{name} must have shape (n, {dim}) or ({dim},), got {array.shape}")
    if array.ndim == 1 and array.shape[0] == 0:
        return np.empty((0, dim)), False
    raise ValueError(f"{name} must have shape (n, {dim}) or ({dim},), got {array.shape}")


def as_segments(starts, ends, dim=3, names=("starts", "ends")):
    """Validate segment end points (or any two row-paired point arrays, named ``names``);
    a single ``(dim,)`` row is broadcast against the other.

    Returns
    -------
    starts, ends : (n, dim) float64, C-contiguous
    single : bool
        True when both were single points.

    Examples
    --------
    >>> from geom.validation import as_segments
    >>> starts, ends, single = as_segments([0, 0, 0], [[1, 0, 0], [0, 1, 0]])
    >>> starts, single
    (array([[0., 0., 0.],
           [0., 0., 0.]]), False)
    """
    s, single_s = as_points(starts, names[0], dim)
    e, single_e = as_points(ends, names[1], dim)
    if s.shape[0] != e.shape[0]:
        if single_s:
            s = np.ascontiguousarray(np.broadcast_to(s, e.shape))
        elif single_e:
            e = np.ascontiguousarray(np.broadcast_to(e, s.shape))
        else:
            raise ValueError(
                f"{names[0]} and {names[1]} must have the same number of rows, got "
                f"{s.shape[0]} and {e.shape[0]}"
            )
    return s, e, single_s and single_e


def as_vector(value, name, size=3) -> np.ndarray:
    """A finite float64 vector of shape ``(size,)``.

    Examples
    --------
    >>> from geom.validation import as_vector
    >>> as_vector([0, 1], "normal", size=2)
    array([0., 1.])
    """
    array = as_array(value, name)
    if array.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {array.shape}")
    return array


def as_finite_scalar(value, name) -> float:
    """A finite Python float.

    Examples
    --------
    >>> from geom.validation import as_finite_scalar
    >>> as_finite_scalar(2, "dt")
    2.0
    >>> as_finite_scalar(float("inf"), "dt")
    Traceback (most recent call last):
    ...
    ValueError: dt must be finite, got inf
    """
    if isinstance(value, (str, bytes)) or not isinstance(value, (numbers.Real, np.ndarray)):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    if isinstance(value, np.ndarray) and value.dtype.kind not in "biuf":
        # complex would lose its imaginary part with only a warning, strings be parsed
        raise ValueError(f"{name} must be a real number, got dtype {value.dtype}")
    array = np.asarray(value, dtype=np.float64)
    if array.ndim != 0:
        raise ValueError(f"{name} must be a scalar, got shape {array.shape}")
    if not np.isfinite(array):
        raise ValueError(f"{name} must be finite, got {float(array)}")
    return float(array)


def as_positive(value, name) -> float:
    """A finite float > 0.

    Examples
    --------
    >>> from geom.validation import as_positive
    >>> as_positive(0.5, "radius")
    0.5
    """
    x = as_finite_scalar(value, name)
    if not x > 0:
        raise ValueError(f"{name} must be positive, got {x}")
    return x


def as_nonnegative(value, name) -> float:
    """A finite float >= 0.

    Examples
    --------
    >>> from geom.validation import as_nonnegative
    >>> as_nonnegative(-0.1, "friction")
    Traceback (most recent call last):
    ...
    ValueError: friction must be non-negative, got -0.1
    """
    x = as_finite_scalar(value, name)
    if not x >= 0:
        raise ValueError(f"{name} must be non-negative, got {x}")
    return x


def as_indices(value, name, width, upper) -> np.ndarray:
    """Integer index rows, e.g. faces ``(m, 3)`` into ``upper`` vertices.

    Raises ``ValueError`` for non-integers, a wrong width, and indices that are
    negative or ``>= upper``.

    Examples
    --------
    >>> from geom.validation import as_indices
    >>> as_indices([[0, 1, 2]], "faces", 3, upper=3)
    array([[0, 1, 2]])
    >>> as_indices([[0, 1, 3]], "faces", 3, upper=3)
    Traceback (most recent call last):
    ...
    ValueError: faces holds index 3, out of range for 3 entries
    """
    array = as_array(value, name, dtype=np.intp)
    if array.ndim == 1 and array.size == 0:
        array = array.reshape(0, width)
    if array.ndim != 2 or array.shape[1] != width:
        raise ValueError(f"{name} must have shape (m, {width}), got {array.shape}")
    if array.size:
        low, high = array.min(), array.max()
        if low < 0:
            raise ValueError(f"{name} holds a negative index ({low})")
        if high >= upper:
            raise ValueError(f"{name} holds index {high}, out of range for {upper} entries")
    return array


def unbatch(result, single):
    """Drop the batch axis of ``result`` (array or NamedTuple) when ``single``."""
    if not single:
        return result
    if isinstance(result, tuple):
        return type(result)(*(field[0] for field in result))
    return result[0]


def frozen(array, source=None):
    """``array`` made read-only, copied first when it may share memory with ``source``.

    Shapes keep their arrays through this (shapes are immutable: docs/contracts.md): pass the
    caller's input as ``source`` so that a later change of the caller's array cannot reach
    the shape; arrays the shape made itself are frozen in place.

    Parameters
    ----------
    array : ndarray
    source : array_like, optional
        The caller's input ``array`` was validated from.

    Returns
    -------
    ndarray
        ``array`` (or its copy) with ``flags.writeable`` False.
    """
    if isinstance(source, np.ndarray):
        shared = np.may_share_memory(array, source)
    else:  # lists and numbers are converted into new arrays; other array-likes may share
        shared = source is not None and not isinstance(source, (list, tuple, numbers.Number))
    if shared:
        array = array.copy()
    array.flags.writeable = False
    return array


def freeze_attributes(obj):
    """Make every array attribute of ``obj`` read-only (in place); returns ``obj``."""
    for value in vars(obj).values():
        if isinstance(value, np.ndarray):
            value.flags.writeable = False
    return obj
