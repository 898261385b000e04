"""Level sets: signed distances sampled on a regular grid, trilinear in between."""

import numbers

import numpy as np
from numpy.typing import ArrayLike

from ._array import as_array, as_nonnegative, as_vector, frozen
from ._kernels import levelset as kernels
from .results import ClosestPoints, SegmentHits
from .shape import Shape

__all__ = ["LevelSet"]

# Direction used where the interpolant's gradient vanishes.
FALLBACK_NORMAL = np.array(kernels.FALLBACK)

# Nodes per call of a shape's signed_distance in from_shape.
_CHUNK = 1 << 20

# from_shape's memory budget: at most this many nodes (8 bytes each, 2 GiB of values)
MAX_NODES = 1 << 28

# Smaller batches run on one thread: waking the thread pool costs more than they do.
_SERIAL_BELOW = 4096


def _kernel(name, n):
    return getattr(kernels, name if n >= _SERIAL_BELOW else name + "_serial")


def _as_spacing(spacing):
    scalar = np.ndim(spacing) == 0
    array = as_array(spacing, "spacing")
    if scalar:
        array = np.full(3, float(array.reshape(-1)[0]))
    if array.shape != (3,):
        raise ValueError(f"spacing must be a scalar or 3 values, got shape {array.shape}")
    if not np.all(array > 0):
        raise ValueError(f"spacing must be positive, got {array.tolist()}")
    return np.ascontiguousarray(array)


class LevelSet(Shape):
    """A solid given by signed distances on grid nodes (negative inside).

    Parameters
    ----------
    values : array_like (nx, ny, nz) float64
        ``values[i, j, k]`` at ``origin + spacing * (i, j, k)``; at least 2 nodes
        per axis, finite.
    origin : array_like (3,) float64
        Position of node ``(0, 0, 0)``.
    spacing : float or array_like (3,) float64
        Node spacing, positive (one value for every axis or one per axis).

    Attributes
    ----------
    values : (nx, ny, nz) float64, origin : (3,) float64, spacing : (3,) float64
    distance_is_exact : bool
        False: the value is the trilinear interpolant of the node values.

    Notes
    -----
    Inside the grid box every query uses the trilinear interpolant ``phi``:
    ``signed_distance`` is ``phi`` (a distance only as far as the node values
    are; second-order accurate for a smooth distance function), ``contains`` is
    ``phi < 0``, ``normal`` is ``grad phi / |grad phi|`` in world units (on a
    cell face the gradient of the cell above it along that axis;
    ``FALLBACK_NORMAL = (0, 0, 1)`` where the gradient vanishes).

    Outside the box the value is ``phi(c) + |x - c|`` with ``c`` the nearest
    point of the box: continuous, and when ``phi(c) >= 0`` an upper bound on the
    distance to the zero set when ``phi`` is one (triangle inequality). Give the
    grid a margin of positive values around the shape (``from_shape`` with
    bounds larger than the shape) so that everything outside is outside.

    ``closest_point`` projects by Newton's method on ``phi`` (at most 50 steps):
    the point lies on the interpolated zero set; it is the closest point to
    first order (``x - phi grad phi / |grad phi|^2``, exact for a planar
    interface). ``index`` is the flat cell index ``(i (ny-1) + j) (nz-1) + k`` of
    the cell holding it, -1 when Newton ended outside the grid box or off the
    zero set (e.g. a grid with no sign change: then the point is meaningless).

    ``intersect_segments`` walks the cells along each segment (Amanatides & Woo
    1987) and solves the interpolant's restriction to the segment, a cubic, in
    each cell (monotone pieces between the derivative's roots, bisection), so
    no crossing of the interpolated surface inside the box is skipped; a double
    root (tangent touch) counts only when the cubic reaches 0 in floating
    point. ``index`` is the cell crossed. Outside the box the extension is
    positive when every boundary node is; otherwise the parts of segments
    outside the box are sphere traced (Hart 1996) with a Lipschitz bound of the
    extension, so crossings of the extension's zero set there are found too
    (``index`` -1), consistent with ``contains``.

    ``signed_distance_hessian`` interpolates node Hessians (second differences of
    the values, :func:`geom._hessian.node_hessians`, evaluated at the 8 nodes
    around each point) trilinearly; outside the box it adds the box distance's
    Hessian (:func:`geom._hessian.grid_hessian`). It is a difference
    approximation (second order for a smooth distance), not the derivative of
    ``normal`` (the interpolant's own second derivatives are not continuous
    across cells).

    Examples
    --------
    >>> import geom
    >>> grid = geom.LevelSet.from_shape(geom.Sphere([0, 0, 0], 1.0), ([-1.5] * 3, [1.5] * 3),
    ...                                 0.1)
    >>> grid.values.shape
    (31, 31, 31)
    >>> grid.contains([[0, 0, 0], [0, 0, 1.2]])
    array([ True, False])
    >>> round(float(grid.signed_distance([0, 0, 0.5])), 3)
    -0.5
    """

    distance_is_exact = False
    has_distance_hessian = True

    def __init__(self, values: ArrayLike, origin: ArrayLike, spacing: ArrayLike) -> None:
        source, values = values, as_array(values, "values", ndim=3)
        if min(values.shape) < 2:
            raise ValueError(f"values needs at least 2 nodes per axis, got shape {values.shape}")
        self.values = frozen(values, source)
        self.origin = frozen(as_vector(origin, "origin"), origin)
        self.spacing = frozen(_as_spacing(spacing), spacing)
        self._lipschitz = None  # see _outside_lipschitz

    @classmethod
    def from_shape(cls, shape, bounds, spacing):
        """Sample ``shape.signed_distance`` on the nodes of a grid covering ``bounds``.

        Parameters
        ----------
        shape : geom.Shape
        bounds : array_like (2, 3)
            Lower and upper corner; the grid starts at the lower corner and has
            ``ceil((upper - lower) / spacing) + 1`` nodes per axis (at least 2), so
            it covers the box.
        spacing : float or array_like (3,)

        Returns
        -------
        LevelSet

        Raises
        ------
        ValueError
            When the grid would have more than ``MAX_NODES`` = 2**28 nodes (the
            memory budget: 2 GiB of float64 values); the message gives the size.

        Examples
        --------
        >>> import geom
        >>> ball = geom.LevelSet.from_shape(geom.Sphere([0, 0, 0], 1.0),
        ...                                 [[-1.5, -1.5, -1.5], [1.5, 1.5, 1.5]], 0.1)
        >>> ball.values.shape, round(float(ball.signed_distance([0, 0, 0.5])), 6)
        ((31, 31, 31), -0.5)
        """
        if not isinstance(shape, Shape):
            raise ValueError(f"shape must be a geom.Shape, got {type(shape).__name__}")
        box = as_array(bounds, "bounds")
        if box.shape != (2, 3):
            raise ValueError(f"bounds must be (lower, upper) of shape (2, 3), got {box.shape}")
        if np.any(box[1] < box[0]):
            raise ValueError(f"bounds lower corner must not exceed the upper, got {box.tolist()}")
        step = _as_spacing(spacing)
        # counts in floating point first: a huge ratio must not wrap around in an integer
        with np.errstate(over="ignore"):
            ratio = (box[1] - box[0]) / step
            exact_counts = np.maximum(2.0, np.ceil(ratio * (1 - 1e-12)) + 1.0)
            total = float(np.prod(exact_counts))
        if not total <= MAX_NODES:
            raise ValueError(
                f"spacing {step.tolist()} over bounds {box.tolist()} gives a grid of "
                f"{' x '.join(f'{c:.6g}' for c in exact_counts)} = {total:.6g} nodes "
                f"({8 * total:.6g} bytes), over the budget of {MAX_NODES} nodes "
                f"({8 * MAX_NODES} bytes): use a larger spacing or smaller bounds"
            )
        counts = exact_counts.astype(np.intp)
        axes = [box[0, a] + step[a] * np.arange(counts[a]) for a in range(3)]
        values = np.empty(tuple(counts))
        flat = values.reshape(-1)
        plane = counts[1] * counts[2]
        yz = np.stack(np.meshgrid(axes[1], axes[2], indexing="ij"), axis=-1).reshape(-1, 2)
        per_chunk = max(1, _CHUNK // plane)
        for i0 in range(0, counts[0], per_chunk):
            i1 = min(counts[0], i0 + per_chunk)
            nodes = np.empty((i1 - i0, plane, 3))
            nodes[..., 0] = axes[0][i0:i1, None]
            nodes[..., 1:] = yz[None]
            flat[i0 * plane:i1 * plane] = shape.signed_distance(nodes.reshape(-1, 3))
        return cls(values, box[0], step)

    @property
    def shape(self):
        """Node counts ``(nx, ny, nz)``."""
        return self.values.shape

    def bounds(self):
        return np.stack([self.origin, self.origin + self.spacing * (np.array(self.shape) - 1)])

    def _signed_distance(self, points):
        out = np.empty(points.shape[0])
        kernel = _kernel("evaluate", points.shape[0])
        kernel(self.values, self.origin, self.spacing, points, out)
        return out

    def _contains(self, points):
        out = np.empty(points.shape[0], dtype=bool)
        kernel = _kernel("evaluate_contains", points.shape[0])
        kernel(self.values, self.origin, self.spacing, points, out)
        return out

    def _normal(self, points):
        out = np.empty((points.shape[0], 3))
        kernel = _kernel("evaluate_normal", points.shape[0])
        kernel(self.values, self.origin, self.spacing, points, out)
        return out

    def _closest_point(self, points):
        q = np.empty_like(points)
        cells = np.empty(points.shape[0], dtype=np.intp)
        closest = _kernel("closest_points", points.shape[0])
        closest(self.values, self.origin, self.spacing, points, 50, q, cells)
        return ClosestPoints(q, np.linalg.norm(points - q, axis=1), cells)

    def _intersect_segments(self, starts, ends):
        n = starts.shape[0]
        t = np.empty(n)
        cells = np.empty(n, dtype=np.intp)
        normals = np.empty((n, 3))
        crossings = _kernel("first_crossings", n)
        crossings(self.values, self.origin, self.spacing, self._outside_lipschitz(), starts, ends,
                  t, cells, normals)
        result = SegmentHits.misses(n)
        hit = np.isfinite(t)
        result.hit[:] = hit
        result.t[hit] = t[hit]
        result.point[hit] = starts[hit] + t[hit, None] * (ends[hit] - starts[hit])
        result.normal[hit] = normals[hit]
        result.index[hit] = cells[hit]
        return result

    def _signed_distance_hessian(self, points):
        from ._hessian import grid_hessian

        return grid_hessian(points, self.values, self.origin, self.spacing)

    def _outside_lipschitz(self):
        """0 when every boundary node is positive (the extension outside the box is
        then positive: nothing to search there); otherwise a Lipschitz bound of the
        extended value: ``1 + sqrt(sum_a (max |node difference along a| / h_a)^2)``
        (each component of the trilinear gradient is a convex combination of edge
        differences; the distance to the box adds 1). Computed once, kept as a float.
        """
        if getattr(self, "_lipschitz", None) is None:
            v = self.values
            faces = (v[0], v[-1], v[:, 0], v[:, -1], v[:, :, 0], v[:, :, -1])
            if min(face.min() for face in faces) > 0:
                self._lipschitz = 0.0
            else:
                slopes = [np.abs(np.diff(v, axis=a)).max() / self.spacing[a] for a in range(3)]
                self._lipschitz = 1.0 + float(np.sqrt(np.sum(np.square(slopes))))
        return self._lipschitz

    def reinitialize(self, max_rounds=20, tolerance=None):
        """A new level set with ``|grad phi| = 1`` and (nearly) the same zero set.

        Fast sweeping (Zhao 2005, "A fast sweeping method for Eikonal
        equations", Math. Comp. 74): nodes with a neighbour of the other sign
        get the distance to the interface located linearly along the grid
        edges (and are kept fixed); the rest are swept in 8 orders until the
        largest change in a round is below ``tolerance`` (default
        ``1e-9 * min(spacing)``) or after ``max_rounds`` rounds. First-order
        accurate away from the interface.

        Parameters
        ----------
        max_rounds : int
            Rounds of the 8 sweeps at most, ``>= 1``.
        tolerance : float, optional
            Finite, ``>= 0``.

        Returns
        -------
        LevelSet
            A new level set (``self`` is unchanged); a copy when the values have
            no sign change (nothing to measure the distance to).

        Notes
        -----
        The zero set moves only through the interface nodes' new values: exact
        for a planar interface, a small fraction of a cell for a curved one
        resolved by the grid (measured < 0.1 cell in the tests).

        Examples
        --------
        Twice a sphere's distance has the right zero set but gradient 2; reinitialised, it is
        a distance again (to first order away from the interface):

        >>> import numpy as np, geom
        >>> doubled = geom.LevelSet.from_shape(geom.Sphere([0, 0, 0], 1.0),
        ...                                    [[-1.5, -1.5, -1.5], [1.5, 1.5, 1.5]], 0.1)
        >>> doubled = geom.LevelSet(2 * doubled.values, doubled.origin, doubled.spacing)
        >>> fixed = doubled.reinitialize()
        >>> np.round([doubled.signed_distance([0, 0, 1.4]), fixed.signed_distance([0, 0, 1.4])], 2)
        array([0.8, 0.4])
        """
        if (isinstance(max_rounds, bool) or not isinstance(max_rounds, numbers.Integral)
                or max_rounds < 1):
            raise ValueError(f"max_rounds must be an integer >= 1, got {max_rounds!r}")
        if tolerance is None:
            tolerance = 1e-9 * float(self.spacing.min())
        tolerance = as_nonnegative(tolerance, "tolerance")
        distance, _ = kernels.reinitialize(self.values, *map(float, self.spacing),
                                           int(max_rounds), float(tolerance))
        if not np.all(np.isfinite(distance)):
            return LevelSet(self.values.copy(), self.origin.copy(), self.spacing.copy())
        return LevelSet(np.where(self.values < 0, -distance, distance), self.origin.copy(),
                        self.spacing.copy())
