"""Implicit surfaces ``f(x) = 0`` and constructive solid geometry over any shapes.

:class:`Implicit` wraps a user function ``f`` (negative inside); :func:`union`,
:func:`intersection` and :func:`difference` combine any :class:`geom.Shape`
objects (primitives, meshes, implicits, level sets, other combinations).

Everything is batched: the user function is always called on an ``(m, 3)``
array holding every point that still needs an answer, never point by point.
"""

import numbers
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from ._array import as_array, as_positive, frozen
from .results import ClosestPoints, SegmentHits
from .shape import Shape

__all__ = ["Implicit", "union", "intersection", "difference", "Union", "Intersection", "Difference"]

# Direction used where a gradient vanishes (a normal must never be NaN).
FALLBACK_NORMAL = np.array([0.0, 0.0, 1.0])

# Points per call of the user function when sampling many segments at once.
_CHUNK = 1 << 20

# Points per block of a point query: the work arrays (the 7-point difference stencil,
# Newton's iterates, the rays of a search) are a constant times this, whatever the batch.
_POINT_BLOCK = 1 << 14

# Relative disagreement of forward and backward differences that marks a kink.
KINK_TOLERANCE = 1e-3

# The 26 directions to the neighbours of a cube's centre, unit length: the rays along
# which closest_point looks for the zero set where Newton's method cannot be trusted.
RAY_DIRECTIONS = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1)
                           for k in (-1, 0, 1) if (i, j, k) != (0, 0, 0)], dtype=np.float64)
RAY_DIRECTIONS /= np.linalg.norm(RAY_DIRECTIONS, axis=1)[:, None]
RAY_DIRECTIONS.flags.writeable = False


def _fibonacci_directions(count):
    """``count`` nearly evenly spread unit vectors (the Fibonacci lattice on the sphere;
    Gonzalez 2010, "Measurement of areas on a sphere using Fibonacci and latitude-longitude
    lattices", Math. Geosci. 42)."""
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    angle = np.pi * (1.0 + np.sqrt(5.0)) * k
    ring = np.sqrt(1.0 - z * z)
    directions = np.stack([ring * np.cos(angle), ring * np.sin(angle), z], axis=1)
    directions.flags.writeable = False
    return directions


# The second, denser fan of rays, for points whose 26 rays all missed.
DENSE_RAY_DIRECTIONS = _fibonacci_directions(256)

# The smallest positive distance: the magnitude of a signed distance off the zero set
# that would otherwise round to zero (its sign must still say inside or outside).
_TINY = float(np.nextafter(0.0, 1.0))


def _read_only(points):
    view = points.view()
    view.flags.writeable = False
    return view


def _blocked(query, points, block=_POINT_BLOCK):
    """``query(points)`` on blocks of at most ``block`` rows, written into one output.

    ``query`` returns an array with one row per point or a :class:`ClosestPoints`; the
    output is allocated once, so the memory is the output plus one block's work.
    """
    n = points.shape[0]
    if n <= block:
        return query(points)
    first = query(points[:block])
    fields = tuple(first) if isinstance(first, ClosestPoints) else (first,)
    outputs = tuple(np.empty((n,) + f.shape[1:], dtype=f.dtype) for f in fields)
    for out, f in zip(outputs, fields, strict=True):
        out[:block] = f
    for lo in range(block, n, block):
        part = query(points[lo:lo + block])
        parts = tuple(part) if isinstance(first, ClosestPoints) else (part,)
        for out, f in zip(outputs, parts, strict=True):
            out[lo:lo + block] = f
    return ClosestPoints(*outputs) if isinstance(first, ClosestPoints) else outputs[0]


def _norm(vectors):
    """Euclidean norms of the rows of ``vectors (n, 3)`` without overflow or underflow."""
    scale = np.max(np.abs(vectors), axis=1)
    out = np.zeros(vectors.shape[0])
    good = scale > 0
    out[good] = scale[good] * np.linalg.norm(vectors[good] / scale[good, None], axis=1)
    return out


def _unit(vectors):
    """Normalise rows of ``vectors (n, 3)``; zero rows become FALLBACK_NORMAL.

    Rows are scaled by their largest component first, so huge or tiny finite
    gradients neither overflow nor underflow.
    """
    scale = np.max(np.abs(vectors), axis=1)
    good = scale > 0
    out = np.empty_like(vectors)
    scaled = vectors[good] / scale[good, None]
    out[good] = scaled / np.linalg.norm(scaled, axis=1)[:, None]
    out[~good] = FALLBACK_NORMAL
    return out


def _bracketed_roots(g, a, b, ga, gb, max_iterations=200):
    """Roots of ``g`` on brackets ``[a, b]`` with ``ga > 0 >= gb``, all at once.

    Illinois variant of regula falsi (Dowell & Jarratt 1971, BIT 11) with a
    bisection whenever two steps have not halved a bracket, so the width at
    least halves every three steps (the safeguard of Brent-type methods).

    Parameters
    ----------
    g : callable
        ``g(rows (m,) intp, t (m,) float64) -> (m,) float64`` for the brackets ``rows``.
    a, b : (n,) float64
        Bracket ends with ``g(a) > 0`` and ``g(b) <= 0``.
    ga, gb : (n,) float64
        ``g`` at ``a`` and ``b``.

    Returns
    -------
    (n,) float64
        The bracket end with the smaller ``|g|`` once the bracket is a few ulps
        wide (``b`` when ``g(b) == 0``).
    """
    a, b, ga, gb = (np.array(x, dtype=np.float64) for x in (a, b, ga, gb))
    n = a.shape[0]
    last_side = np.zeros(n, dtype=np.int8)  # +1: b replaced last, -1: a replaced last
    width_before = np.full(n, np.inf)  # the width two steps ago
    width_last = np.full(n, np.inf)
    for _ in range(max_iterations):
        width = b - a
        active = (gb != 0) & (width > 4 * np.spacing(np.maximum(np.abs(a), np.abs(b))))
        rows = np.nonzero(active)[0]
        if rows.size == 0:
            break
        ar, br, gar, gbr = a[rows], b[rows], ga[rows], gb[rows]
        c = br - gbr * (br - ar) / (gbr - gar)
        bisect = ~((c > ar) & (c < br)) | (width[rows] > 0.5 * width_before[rows])
        c = np.where(bisect, 0.5 * (ar + br), c)
        # after a bisection the halving test starts afresh
        width_before[rows] = np.where(bisect, np.inf, width_last[rows])
        width_last[rows] = width[rows]
        gc = g(rows, c)
        inner = gc <= 0  # c replaces b
        # Illinois: when the same end survives twice, halve its value
        keep_a = inner & (last_side[rows] == 1)
        keep_b = ~inner & (last_side[rows] == -1)
        ga[rows[keep_a]] *= 0.5
        gb[rows[keep_b]] *= 0.5
        b[rows[inner]] = c[inner]
        gb[rows[inner]] = gc[inner]
        a[rows[~inner]] = c[~inner]
        ga[rows[~inner]] = gc[~inner]
        last_side[rows] = np.where(inner, 1, -1)
    # ga, gb may have been halved: re-evaluating is not worth it, they are near 0
    return np.where((gb == 0) | (np.abs(gb) <= np.abs(ga)), b, a)


def _golden_minimum(g, lo, hi, iterations=60):
    """Minimise ``g`` on each interval ``[lo, hi]`` by golden-section search (batched).

    Kiefer 1953; Press et al., Numerical Recipes, 10.2. Returns ``(t (m,), g(t) (m,))``.
    """
    ratio = (np.sqrt(5.0) - 1.0) / 2.0
    lo = np.array(lo, dtype=np.float64)
    hi = np.array(hi, dtype=np.float64)
    rows = np.arange(lo.shape[0])
    x1 = hi - ratio * (hi - lo)
    x2 = lo + ratio * (hi - lo)
    g1 = g(rows, x1)
    g2 = g(rows, x2)
    for _ in range(iterations):
        left = g1 <= g2  # the minimum lies in [lo, x2]
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        new_x = np.where(left, hi - ratio * (hi - lo), lo + ratio * (hi - lo))
        new_g = g(rows, new_x)
        x2, g2, x1, g1 = (
            np.where(left, x1, new_x),
            np.where(left, g1, new_g),
            np.where(left, new_x, x2),
            np.where(left, new_g, g2),
        )
    best = g1 <= g2
    return np.where(best, x1, x2), np.where(best, g1, g2)


class Implicit(Shape):
    """A solid ``f(x) < 0`` given by a user function.

    Parameters
    ----------
    function : callable
        ``function(points (n, 3) float64) -> (n,) float64``, negative inside,
        positive outside, zero on the surface. It is always called with a
        batch (read-only array); it must not modify it.
    gradient : callable, optional
        ``gradient(points (n, 3)) -> (n, 3) float64``. Default: central
        differences with step ``h = 1e-6 * max(upper - lower)`` when ``bounds``
        are finite, otherwise ``h = 1e-6 * max(1, max_i |x_i|)`` per point
        (6 function values per point, in one batched call).
    bounds : array_like (2, 3), optional
        Lower and upper corner of a box holding the surface; default infinite.
        Used for ``bounds()`` and for the finite-difference step.
    lipschitz : float, optional
        A bound ``L`` on ``|f(x) - f(y)| / |x - y|``. With it, ``signed_distance``
        is ``f / L`` and segments are sphere traced (no root can be skipped).
    samples : int, keyword only
        Sampling resolution of ``intersect_segments`` without a Lipschitz bound
        (and after sphere tracing stalls near the surface): ``samples``
        intervals per segment. Default 64.
    touch_tolerance : float, keyword only
        Relative tolerance of a tangent touch (see Notes). Default 1e-9.

    Attributes
    ----------
    distance_is_exact : bool
        Always False: see ``signed_distance``.

    Notes
    -----
    ``signed_distance`` with a Lipschitz bound is ``f / L``: its sign is exact
    and ``|f| / L <= the true distance`` (a lower bound). Without one it is the
    first-order estimate ``f / |grad f|`` (exact for a distance function, a
    first-order approximation near the surface, not a bound in general), capped
    by the distance to the farthest corner of ``bounds`` (an upper bound on the
    distance to a surface inside them). Where that estimate means nothing -- the
    gradient vanishes, the central differences straddle a kink (forward and
    backward differences disagree by more than ``KINK_TOLERANCE`` = 1e-3 of the
    slope: a torus's core circle or axis, a cone's apex, the creases of a box's
    distance function or of ``min``/``max``), or it exceeds the cap -- the
    magnitude is at most the distance to ``closest_point`` (a verified point of
    the zero set, so a true upper bound). The sign is always the sign of ``f``,
    and a value off the zero set is never a signed zero (it agrees with
    ``contains``).

    ``normal`` is ``grad f / |grad f|``; where the gradient is zero it is
    ``FALLBACK_NORMAL = (0, 0, 1)``.

    ``closest_point`` projects by Newton's method ``x <- x - f grad f / |grad f|^2``
    (at most 100 steps, each point stops on its own once a step is below
    ``1e-13`` times its scale), then slides along the surface to the foot point
    (see ``_slide``), so the result is a local Euclidean closest point also where
    the gradient lines bend. Where Newton's answer is not trusted (it did not
    converge, the start has a zero gradient or a kink in its stencil, or ``p - q``
    is not along the normal at ``q``) the first roots along 27 rays (26 lattice
    directions and downhill; 256 more directions when all miss) compete with it
    and the nearest slides to its foot point. Last, the first root on the way
    from ``p`` to the result replaces it, so the closest point is never across
    the shape. The result lies on the zero set (``|f| <= 1e-13`` of the scale or a
    bracketed root); it is the global closest point for distance functions with
    the features above, a local one in general. ``index`` is -1. Only where no
    root is found at all (no zero set within reach) is the point Newton's last
    iterate: check ``function(point)`` when that matters.

    Point queries run on blocks of ``_POINT_BLOCK`` = 16384 points, so their
    working memory is a constant (tens of MB) plus the output.

    ``intersect_segments``: with a Lipschitz bound, sphere tracing (Hart 1996,
    "Sphere tracing", The Visual Computer 12) steps by ``|f| / L``, which cannot
    step over a root; once a step falls below ``1 / (2 samples)`` of the segment
    (the surface is near) or after 256 steps, the rest of the segment is
    sampled as below, and intervals where the Lipschitz bound proves there is
    no root (``|f(a)| + |f(b)| > L |b - a|``) are not searched further.
    Without a bound, the segment is sampled at ``samples + 1`` evenly spaced
    points: two roots closer than one sample interval (a feature thinner than
    ``length / samples``) can be missed. The first sign change is refined by
    Illinois regula falsi with bisection safeguard to a few ulps of ``t``.
    Tangent segments (a double root, no sign change): every sample that is a
    local minimum of ``f`` on the start's side (and the first / last interval
    when ``|f|`` grows from the start / falls into the end; with a Lipschitz
    bound every interval it cannot exclude) is refined by golden-section search; if ``f``
    reaches ``<= 0`` there, the root before the minimum is the hit; if the
    first-order distance ``|f| / |grad f|`` at the minimum is at most
    ``touch_tolerance * length``, the minimum is reported as a touch. A segment
    starting inside hits where it first leaves (``f`` reaches 0); one starting
    on the surface (``f == 0``) hits at ``t = 0``. A zero-length segment hits only
    when it lies on the surface.

    Every call of ``function`` (and ``gradient``) is checked: a wrong shape or
    a NaN/inf raises ``ValueError``. The function is probed once at
    construction, at the centre of ``bounds`` (or the origin). An ``Implicit``
    pickles when its functions do (module-level functions, not lambdas).

    Examples
    --------
    >>> import numpy as np, geom
    >>> ball = geom.Implicit(lambda p: np.linalg.norm(p, axis=-1) - 1.0,
    ...                      bounds=([-2] * 3, [2] * 3))
    >>> ball.contains([[0, 0, 0], [0, 0, 1.5]])
    array([ True, False])
    >>> round(float(ball.signed_distance([0, 0, 3])), 9), ball.distance_is_exact
    (2.0, False)
    """

    distance_is_exact = False

    def __init__(self, function: Callable[[np.ndarray], ArrayLike],
                 gradient: Callable[[np.ndarray], ArrayLike] | None = None,
                 bounds: ArrayLike | None = None, lipschitz: float | None = None, *,
                 samples: int = 64, touch_tolerance: float = 1e-9) -> None:
        if not callable(function):
            raise ValueError(f"function must be callable, got {type(function).__name__}")
        if gradient is not None and not callable(gradient):
            raise ValueError(f"gradient must be callable or None, got {type(gradient).__name__}")
        self.function = function
        self.gradient = gradient
        if bounds is None:
            self._bounds = np.array([[-np.inf] * 3, [np.inf] * 3])
        else:
            box = as_array(bounds, "bounds", finite=False)
            if box.shape != (2, 3):
                raise ValueError(f"bounds must be (lower, upper) of shape (2, 3), got {box.shape}")
            if np.isnan(box).any():
                raise ValueError(f"bounds must not hold NaN (infinite corners are allowed), "
                                 f"got {box.tolist()}")
            if np.any(box[0] > box[1]):
                raise ValueError(
                    f"bounds lower corner must not exceed the upper, got {box.tolist()}"
                )
            self._bounds = frozen(box, bounds)
        self.lipschitz = None if lipschitz is None else as_positive(lipschitz, "lipschitz")
        if isinstance(samples, bool) or not isinstance(samples, numbers.Integral) or samples < 2:
            raise ValueError(f"samples must be an integer >= 2, got {samples!r}")
        self.samples = int(samples)
        self.touch_tolerance = as_positive(touch_tolerance, "touch_tolerance")
        extent = self._bounds[1] - self._bounds[0]
        if np.all(np.isfinite(extent)) and extent.max() > 0:
            self.step = 1e-6 * float(extent.max())
            probe = 0.5 * (self._bounds[0] + self._bounds[1])
        else:
            self.step = None
            finite = np.isfinite(self._bounds).all(axis=0)
            probe = np.zeros(3)
            probe[finite] = 0.5 * (self._bounds[0, finite] + self._bounds[1, finite])
        probe = probe.reshape(1, 3)
        self._evaluate(probe)
        self._gradient(probe)

    # ---- checked calls of the user's functions ---------------------------------------

    def _evaluate(self, points):
        """``f`` at ``points (n, 3)``, checked: ``(n,)`` float64, finite."""
        n = points.shape[0]
        if n == 0:
            return np.zeros(0)
        values = self.function(_read_only(points))
        try:
            values = np.asarray(values, dtype=np.float64)
        except (TypeError, ValueError) as error:
            raise ValueError(f"function must return real numbers: {error}") from None
        if values.shape != (n,):
            raise ValueError(
                f"function must return shape ({n},) for {n} points, got shape {values.shape}"
            )
        if not np.all(np.isfinite(values)):
            bad = int(np.argmin(np.isfinite(values)))
            raise ValueError(
                f"function returned {values[bad]} (not finite) at point {points[bad].tolist()}"
            )
        return values

    def _steps(self, points):
        if self.step is not None:
            return np.full(points.shape[0], self.step)
        return 1e-6 * np.maximum(1.0, np.max(np.abs(points), axis=1))

    def _scale(self, points):
        """The length scale of each point: ``max(1, max_i |x_i|)``, at least the bounds' extent."""
        scale = np.maximum(1.0, np.max(np.abs(points), axis=1))
        if self.step is not None:
            scale = np.maximum(scale, self.step * 1e6)
        return scale

    def _user_gradient(self, points):
        n = points.shape[0]
        grad = self.gradient(_read_only(points))
        try:
            grad = np.asarray(grad, dtype=np.float64)
        except (TypeError, ValueError) as error:
            raise ValueError(f"gradient must return real numbers: {error}") from None
        if grad.shape != (n, 3):
            raise ValueError(
                f"gradient must return shape ({n}, 3) for {n} points, got shape {grad.shape}"
            )
        if not np.all(np.isfinite(grad)):
            bad = int(np.argmin(np.isfinite(grad).all(axis=1)))
            raise ValueError(f"gradient returned a non-finite value at {points[bad].tolist()}")
        return grad

    def _stencil(self, points, h=None):
        """``f``, ``grad f`` and a kink flag at ``points (n, 3)``.

        Returns ``(f (n,), grad (n, 3), kinked (n,) bool)``. With the user's gradient
        ``kinked`` is all False. Otherwise ``grad`` is the central difference and
        ``kinked`` marks points where, on some axis, the forward and the backward
        difference disagree by more than ``KINK_TOLERANCE`` times the one-sided slope:
        a kink (a crease of ``max``/``min``, the apex of a cone, the medial axis of a
        distance function) lies within the stencil, where ``f / |grad f|`` means
        nothing. For a smooth ``f`` the two differ by about ``h |f''|``, far below it.
        """
        n = points.shape[0]
        if self.gradient is not None:
            return self._evaluate(points), self._user_gradient(points), np.zeros(n, dtype=bool)
        if h is None:
            h = self._steps(points)
        plus = np.repeat(points[None], 3, axis=0)  # (3, n, 3): axis a moved by +h
        minus = plus.copy()
        for axis in range(3):
            plus[axis, :, axis] += h
            minus[axis, :, axis] -= h
        values = self._evaluate(np.concatenate([points[None], plus, minus]).reshape(-1, 3))
        f = values[:n]
        f_plus, f_minus = values[n:4 * n].reshape(3, n), values[4 * n:].reshape(3, n)
        # divide by the steps actually taken (x + h and x - h are rounded)
        ahead = np.stack([plus[a, :, a] - points[:, a] for a in range(3)])
        behind = np.stack([points[:, a] - minus[a, :, a] for a in range(3)])
        forward = (f_plus - f) / ahead
        backward = (f - f_minus) / behind
        grad = ((f_plus - f_minus) / (ahead + behind)).T.copy()
        slope = np.sqrt(np.sum(np.maximum(np.abs(forward), np.abs(backward)) ** 2, axis=0))
        kinked = np.any(np.abs(forward - backward) > KINK_TOLERANCE * slope, axis=0)
        return f, grad, kinked

    def _gradient(self, points):
        """``grad f`` at ``points (n, 3)``: ``(n, 3)`` float64, checked."""
        n = points.shape[0]
        if n == 0:
            return np.zeros((0, 3))
        if self.gradient is not None:
            return self._user_gradient(points)
        return self._stencil(points)[1]

    def _corner_bound(self, points):
        """Distance to the farthest corner of ``bounds`` (inf when unbounded): an upper
        bound on the distance to any surface inside the bounds."""
        if self.step is None:
            return np.full(points.shape[0], np.inf)
        far = np.maximum(np.abs(points - self._bounds[0]), np.abs(points - self._bounds[1]))
        scale = np.max(far, axis=1)
        good = scale > 0
        out = np.zeros(points.shape[0])
        out[good] = scale[good] * np.linalg.norm(far[good] / scale[good, None], axis=1)
        return out

    # ---- the Shape protocol ------------------------------------------------------------

    def bounds(self):
        return self._bounds.copy()

    def _contains(self, points):
        return _blocked(lambda p: self._evaluate(p) < 0.0, points)

    def _signed_distance(self, points):
        return _blocked(self._signed_distance_block, points)

    def _signed_distance_block(self, points):
        if self.lipschitz is not None:
            return self._evaluate(points) / self.lipschitz
        f, grad, kinked = self._stencil(points)
        norm = _norm(grad)
        magnitude = np.abs(f)  # where the gradient vanishes and nothing better is known
        np.divide(magnitude, norm, out=magnitude, where=norm > 0)
        bound = self._corner_bound(points)
        # the first-order estimate is not trusted at a kink, where the gradient vanishes,
        # or where it exceeds the bounds' corner distance: there the distance to a
        # verified point of the zero set (closest_point) bounds it
        suspicious = (kinked | ~(norm > 0) | (magnitude > bound)) & (f != 0)
        np.minimum(magnitude, bound, out=magnitude)
        if suspicious.any():
            rows = np.nonzero(suspicious)[0]
            q, found = self._closest_block(points[rows], f[rows], grad[rows], kinked[rows])
            distance = _norm(points[rows] - q)
            found &= distance > 0
            magnitude[rows[found]] = np.minimum(magnitude[rows[found]], distance[found])
        # f != 0 is off the zero set: never a signed zero that contradicts contains
        magnitude[(f != 0) & (magnitude == 0)] = _TINY
        magnitude[f == 0] = 0.0
        return np.where(f < 0, -magnitude, magnitude)

    def _normal(self, points):
        return _blocked(lambda p: _unit(self._gradient(p)), points)

    def _closest_point(self, points):
        def block(p):
            f, grad, kinked = self._stencil(p)
            q, _ = self._closest_block(p, f, grad, kinked)
            return ClosestPoints(q, _norm(p - q), np.full(p.shape[0], -1, dtype=np.intp))

        return _blocked(block, points)

    # ---- closest points ----------------------------------------------------------------

    def _project(self, start, max_iterations=100):
        """Newton projection ``x <- x - f grad f / |grad f|^2`` onto ``f = 0``.

        Returns ``(q (n, 3), converged (n,) bool)``: converged where ``f(q) == 0`` or the
        last step was below ``1e-13`` times the point's scale (``q`` lies on the zero set
        to first order). A point with a zero gradient stops there, not converged.
        """
        q = start.copy()
        scale = self._scale(start)
        converged = np.zeros(start.shape[0], dtype=bool)
        rows = np.arange(start.shape[0])
        for _ in range(max_iterations):
            if rows.size == 0:
                break
            x = q[rows]
            f, grad, _ = self._stencil(x)
            g2 = np.einsum("ij,ij->i", grad, grad)
            on = f == 0
            move = ~on & (g2 > 0)
            delta = (f[move] / g2[move])[:, None] * grad[move]
            q[rows[move]] = x[move] - delta
            small = np.zeros(rows.size, dtype=bool)
            small[move] = _norm(delta) <= 1e-13 * scale[rows[move]]
            converged[rows[on | small]] = True
            rows = rows[move & ~small]
        return q, converged

    def _slide(self, points, q, rows, iterations=60):
        """Move converged ``q[rows]`` along the surface towards the foot point of ``points``.

        Each step goes to ``q + c (I - n n^T)(p - q)`` (the tangential part of ``p - q``,
        scaled by ``c``) and projects back by Newton: the foot-point iteration of Hartmann
        (1999, "On the curvature of curves and surfaces defined by normalforms", CAGD 16).
        Unscaled it diverges where ``p`` lies beyond the centre of curvature, so ``c`` is
        fitted by a secant on the tangential part: if a step with ``c`` left ``rho``
        times the old tangential part, the ideal factor is ``c / (1 - rho)`` (clipped to
        ``[1e-6, 100]``); a step that does not end on the zero set nearer to ``p`` is
        undone and ``c`` quartered. Stops when the tangential part is below ``1e-12`` of
        the scale (``p - q`` lies along the normal).
        """
        factor = np.ones(rows.size)
        previous = np.zeros((rows.size, 3))  # the tangential part before the last step
        have = np.zeros(rows.size, dtype=bool)  # the last step was taken
        scale = self._scale(points)
        for _ in range(iterations):
            if rows.size == 0:
                break
            p, x = points[rows], q[rows]
            n = _unit(self._gradient(x))
            v = p - x
            tangential = v - np.einsum("ij,ij->i", v, n)[:, None] * n
            done = _norm(tangential) <= 1e-12 * scale[rows]
            old = np.einsum("ij,ij->i", previous, previous)
            fit = have & (old > 0)
            rho = np.zeros(rows.size)
            rho[fit] = np.einsum("ij,ij->i", tangential[fit], previous[fit]) / old[fit]
            fit &= rho < 1.0
            factor[fit] = np.clip(factor[fit] / (1.0 - rho[fit]), 1e-6, 100.0)
            trial, ok = self._project(x + factor[:, None] * tangential)
            better = ~done & ok & (_norm(p - trial) < _norm(v))
            q[rows[better]] = trial[better]
            previous = np.where(better[:, None], tangential, previous)
            have = better
            factor = np.where(better, factor, 0.25 * factor)
            keep = ~done & (factor > 1e-6)
            rows, factor, previous, have = rows[keep], factor[keep], previous[keep], have[keep]
        return q

    def _closest_block(self, points, f, grad, kinked):
        """Closest points of ``points (n, 3)`` given ``f``, ``grad f`` and kink flags there.

        Returns ``(q (n, 3), found (n,) bool)``; ``found`` where ``q`` is a verified
        point of the zero set (a converged projection or a bracketed root).
        """
        q, found = self._project(points)
        q = self._slide(points, q, np.nonzero(found)[0])
        norm = _norm(grad)
        # Newton's answer is not trusted where it failed, where the start had no usable
        # gradient (a kink inside the stencil, a zero gradient), or where its direction
        # is not the normal at q: search along rays too and keep the nearest root
        v = points - q
        normal_q = _unit(self._gradient(q))
        across = _norm(v - np.einsum("ij,ij->i", v, normal_q)[:, None] * normal_q)
        doubtful = ~found | kinked | ~(norm > 0) | (across > 1e-6 * _norm(v))
        doubtful &= f != 0
        if doubtful.any():
            rows = np.nonzero(doubtful)[0]
            q_rows, found_rows = self._ray_search(points[rows], f[rows], grad[rows],
                                                  q[rows], found[rows])
            q[rows], found[rows] = q_rows, found_rows
        q = self._polish(q, found)
        # never across the shape: the first root on the way from p to q replaces q. The
        # way goes 1e-6 |p - q| past q, so that a q short of the zero set by rounding
        # (Newton near a cone's apex, where the stencil is wider than the distance)
        # becomes a bracketed root too
        go = np.nonzero(found & (f != 0))[0]
        if go.size:
            ends = q[go] + 1e-6 * (q[go] - points[go])
            hits = self._intersect_segments(points[go], ends)
            # a crossing always; a tangent touch only when it is as near the zero set
            hit = np.nonzero(hits.hit)[0]
            take = np.abs(self._evaluate(hits.point[hit])) <= np.maximum(
                np.abs(self._evaluate(q[go[hit]])), 1e-13 * self._scale(q[go[hit]]))
            q[go[hit[take]]] = hits.point[hit[take]]
        q[f == 0] = points[f == 0]
        found |= f == 0
        return q, found

    def _polish(self, q, found, rounds=8):
        """Newton steps with a stencil shrunk to ``1e-3 |f(q)| / |grad f|`` where ``q`` is
        off the zero set by more than ``1e-13`` of its scale: near an isolated zero (a
        cone's apex) the default stencil is wider than the distance. A step is kept
        only when it lowers ``|f|``."""
        q = q.copy()
        rows = np.nonzero(found)[0]
        for _ in range(rounds):
            if rows.size == 0:
                break
            x = q[rows]
            f = self._evaluate(x)
            scale = self._scale(x)
            loose = np.abs(f) > 1e-13 * scale
            rows, x, f, scale = rows[loose], x[loose], f[loose], scale[loose]
            if rows.size == 0:
                break
            h = np.maximum(1e-3 * np.abs(f), 1e-15 * scale)
            _, grad, _ = self._stencil(x, np.minimum(h, self._steps(x)))
            g2 = np.einsum("ij,ij->i", grad, grad)
            move = g2 > 0
            trial = x.copy()
            trial[move] -= (f[move] / g2[move])[:, None] * grad[move]
            better = move & (np.abs(self._evaluate(trial)) < np.abs(f))
            q[rows[better]] = trial[better]
            rows = rows[better]
        return q

    def _ray_search(self, points, f, grad, q, found):
        """The nearest first root along rays from each point, compared with ``q``; the
        winner slides to its foot point.

        The rays go along ``RAY_DIRECTIONS`` and ``-sign(f) grad f``; points where all
        of them miss and ``q`` is not verified try the 256 ``DENSE_RAY_DIRECTIONS`` with
        twice the reach. Reach: ``|p - q|`` where ``q`` is verified (only a nearer root
        is looked for), else the bounds' corner distance, else ``4 max(scale, |f| /
        |grad f|)``. Roots are found as by ``intersect_segments`` (sampled: a part of
        the zero set thinner than ``reach / samples`` across a ray can be missed).
        """
        m = points.shape[0]
        downhill = -np.where(f < 0, -1.0, 1.0)[:, None] * grad
        directions = np.concatenate([np.broadcast_to(RAY_DIRECTIONS, (m, 26, 3)),
                                     _unit(downhill)[:, None]], axis=1)  # (m, 27, 3)
        norm = _norm(grad)
        estimate = np.abs(f)
        np.divide(estimate, norm, out=estimate, where=norm > 0)
        reach = np.where(found, _norm(points - q), self._corner_bound(points))
        fallback = 4.0 * np.maximum(self._scale(points), np.where(norm > 0, estimate, 0.0))
        reach = np.where(np.isfinite(reach) & (reach > 0), reach, fallback)
        q = q.copy()
        better = self._nearest_ray_root(points, directions, reach, q, found)
        lost = np.nonzero(~found & ~better)[0]
        if lost.size:
            dense = np.broadcast_to(DENSE_RAY_DIRECTIONS, (lost.size,) + DENSE_RAY_DIRECTIONS.shape)
            q_lost = q[lost]
            better[lost] = self._nearest_ray_root(points[lost], dense, 2.0 * reach[lost], q_lost,
                                                  found[lost])
            q[lost] = q_lost
        found = found | better
        return self._slide(points, q, np.nonzero(better)[0]), found

    def _nearest_ray_root(self, points, directions, reach, q, found):
        """Replace ``q`` (in place) by the nearest first root on the rays ``points +
        [0, reach] directions (m, r, 3)`` where it is nearer (or ``q`` not ``found``);
        return where it was replaced."""
        m, r = directions.shape[:2]
        better = np.zeros(m, dtype=bool)
        # rays of a few points at a time: (rows, r) segments stay a bounded batch
        per = max(1, _POINT_BLOCK // r)
        for lo in range(0, m, per):
            hi = min(m, lo + per)
            starts = np.repeat(points[lo:hi], r, axis=0)
            ends = (points[lo:hi, None] + reach[lo:hi, None, None] * directions[lo:hi])
            hits = self._intersect_segments(starts, ends.reshape(-1, 3))
            distance = np.where(hits.hit, hits.t, np.inf).reshape(hi - lo, r)
            distance *= reach[lo:hi, None]
            best = np.argmin(distance, axis=1)
            rows = np.arange(hi - lo)
            current = np.where(found[lo:hi], _norm(points[lo:hi] - q[lo:hi]), np.inf)
            wins = distance[rows, best] < current
            q[lo:hi][wins] = hits.point.reshape(hi - lo, r, 3)[rows, best][wins]
            better[lo:hi] = wins
        return better

    # ---- segments ----------------------------------------------------------------------

    def _intersect_segments(self, starts, ends, block=1 << 16):
        n = starts.shape[0]
        if n > block:  # bounded memory: (block, samples + 1) work arrays at a time
            parts = [self._intersect_segments(starts[i:i + block], ends[i:i + block])
                     for i in range(0, n, block)]
            return SegmentHits(*(np.concatenate(field) for field in zip(*parts, strict=True)))
        direction = ends - starts
        length = np.linalg.norm(direction, axis=1)
        f_start = self._evaluate(starts)
        sigma = np.where(f_start < 0, -1.0, 1.0)  # g = sigma * f is positive at the start

        def g(segment_rows, t):
            points = starts[segment_rows] + t[:, None] * direction[segment_rows]
            return sigma[segment_rows] * self._evaluate(points)

        t_hit = np.full(n, np.inf)
        t_hit[f_start == 0] = 0.0
        todo = np.nonzero((f_start != 0) & (length > 0))[0]
        # brackets (segment, a, b, g(a) > 0, g(b) <= 0) collected for one root-finding pass
        brackets = []
        touches = []  # (segment, t) hits without a sign change
        if self.lipschitz is not None:
            todo, t_from = self._sphere_trace(g, length, sigma * f_start, todo, brackets)
        else:
            t_from = np.zeros(todo.size)
        if todo.size:
            self._sampled_first_event(g, starts, direction, length, todo, t_from, brackets,
                                      touches)
        for rows, t in touches:
            t_hit[rows] = t
        if brackets:
            rows, a, b, ga, gb = (np.concatenate(parts) for parts in zip(*brackets, strict=True))
            t_hit[rows] = _bracketed_roots(lambda r, t: g(rows[r], t), a, b, ga, gb)
        hit = np.isfinite(t_hit)
        result = SegmentHits.misses(n)
        result.hit[:] = hit
        result.t[hit] = t_hit[hit]
        points = starts[hit] + t_hit[hit, None] * direction[hit]
        result.point[hit] = points
        if points.shape[0]:
            result.normal[hit] = self._normal(points)
        return result

    def _sphere_trace(self, g, length, g_start, rows, brackets, max_steps=256):
        """March ``t += g / (L length)`` (Hart 1996); return the rows still open and their t.

        Rows proven to miss are dropped; rows whose step landed on or past a root
        (only by rounding) get a bracket. The rest (near the surface, or after
        ``max_steps``) are returned with the parameter reached.
        """
        lipschitz = self.lipschitz
        near = 1.0 / (2 * self.samples)
        t = np.zeros(rows.size)
        value = g_start[rows].copy()
        open_rows, open_t = [], []
        for _ in range(max_steps):
            if rows.size == 0:
                break
            step = value / (lipschitz * length[rows])
            stalled = step < near
            open_rows.append(rows[stalled])
            open_t.append(t[stalled])
            going = ~stalled
            rows, t, value, step = rows[going], t[going], value[going], step[going]
            beyond = t + step >= 1.0  # no root before t = 1: check the end itself
            if beyond.any():
                end_rows = rows[beyond]
                end_value = g(end_rows, np.ones(end_rows.size))
                inside = end_value <= 0
                brackets.append((end_rows[inside], t[beyond][inside], np.ones(inside.sum()),
                                 value[beyond][inside], end_value[inside]))
                rows, t, value, step = rows[~beyond], t[~beyond], value[~beyond], step[~beyond]
            if rows.size == 0:
                break
            t_new = t + step
            value_new = g(rows, t_new)
            crossed = value_new <= 0
            brackets.append((rows[crossed], t[crossed], t_new[crossed], value[crossed],
                             value_new[crossed]))
            rows, t, value = rows[~crossed], t_new[~crossed], value_new[~crossed]
        open_rows.append(rows)
        open_t.append(t)
        return np.concatenate(open_rows), np.concatenate(open_t)

    def _sampled_first_event(self, g, starts, direction, length, rows, t_from, brackets,
                             touches):
        """Sample ``[t_from, 1]`` of each segment; record its first crossing or touch."""
        m, count = rows.size, self.samples
        fractions = np.arange(count + 1) / count
        t = t_from[:, None] + (1.0 - t_from[:, None]) * fractions  # (m, count + 1)
        t[:, -1] = 1.0
        values = np.empty_like(t)
        per_chunk = max(1, _CHUNK // (count + 1))
        for lo in range(0, m, per_chunk):
            hi = min(m, lo + per_chunk)
            segment = np.repeat(rows[lo:hi], count + 1)
            values[lo:hi] = g(segment, t[lo:hi].ravel()).reshape(hi - lo, count + 1)
        nonpositive = values <= 0
        has_crossing = nonpositive.any(axis=1)
        first = np.where(has_crossing, np.argmax(nonpositive, axis=1), count + 1)

        # candidates for a touch without a sign change, each an interval [lo, hi]
        positive = ~nonpositive
        if self.lipschitz is None:
            # sample i is a local minimum of g: g[i-1] > g[i] <= g[i+1] (interval i-1..i+1);
            # also g rising from the start (0..1) or falling into the end (count-1..count)
            local_min = (values[:, :-2] > values[:, 1:-1]) & (values[:, 1:-1] <= values[:, 2:])
            row_mid, i_mid = np.nonzero(local_min)
            row_start = np.nonzero(values[:, 0] < values[:, 1])[0]
            row_end = np.nonzero(values[:, -2] > values[:, -1])[0]
            cand_row = np.concatenate([row_start, row_mid, row_end])
            lo_i = np.concatenate([np.zeros(row_start.size, dtype=np.intp), i_mid,
                                   np.full(row_end.size, count - 1)])
            hi_i = np.concatenate([np.ones(row_start.size, dtype=np.intp), i_mid + 2,
                                   np.full(row_end.size, count)])
            keep = hi_i < first[cand_row]  # every sample of the interval on the start's side
            order = np.lexsort((lo_i[keep], cand_row[keep]))
            cand_row, lo_i, hi_i = cand_row[keep][order], lo_i[keep][order], hi_i[keep][order]
            lo_t, hi_t = t[cand_row, lo_i], t[cand_row, hi_i]
        else:
            width = (t[:, 1:] - t[:, :-1]) * length[rows, None]
            unproven = positive[:, :-1] & positive[:, 1:]
            unproven &= values[:, :-1] + values[:, 1:] <= self.lipschitz * width
            cand_row, cand_i = np.nonzero(unproven)
            keep = cand_i + 1 < first[cand_row]
            cand_row, cand_i = cand_row[keep], cand_i[keep]
            lo_t, hi_t = t[cand_row, cand_i], t[cand_row, cand_i + 1]

        event_row = np.zeros(0, dtype=np.intp)
        if cand_row.size:
            segment = rows[cand_row]
            t_min, g_min = _golden_minimum(lambda r, x: g(segment[r], x), lo_t, hi_t)
            dips = g_min <= 0
            touch = np.zeros(cand_row.size, dtype=bool)
            near = ~dips
            if near.any():
                points = starts[segment[near]] + t_min[near, None] * direction[segment[near]]
                slope = np.linalg.norm(self._gradient(points), axis=1)
                touch[near] = g_min[near] <= self.touch_tolerance * length[segment[near]] * slope
            event = dips | touch
            # the first event of each segment (candidates are ordered by row, then t)
            event_index = np.nonzero(event)[0]
            event_row, first_index = np.unique(cand_row[event_index], return_index=True)
            chosen = event_index[first_index]
            is_dip = dips[chosen]
            dip = chosen[is_dip]
            brackets.append((segment[dip], lo_t[dip], t_min[dip],
                             g(segment[dip], lo_t[dip]), g_min[dip]))
            tangent = chosen[~is_dip]
            touches.append((segment[tangent], t_min[tangent]))
        # the first sign change, for segments with no earlier event
        crossing = has_crossing.copy()
        crossing[event_row] = False
        at_start = crossing & (first == 0)  # only by rounding: g(t_from) <= 0
        touches.append((rows[at_start], t[at_start, 0]))
        crossing &= first > 0
        c = np.nonzero(crossing)[0]
        k = first[c]
        brackets.append((rows[c], t[c, k - 1], t[c, k], values[c, k - 1], values[c, k]))


# ---- constructive solid geometry ---------------------------------------------------------

# A closest point of a combination lies on its surface when |signed_distance| is at most
# this times max(1, max_i |x_i|).
SURFACE_TOLERANCE = 1e-12

def _as_shape(shape, name):
    if not isinstance(shape, Shape):
        raise ValueError(f"{name} must be a geom.Shape, got {type(shape).__name__}")
    return shape


class _Combination(Shape):
    """Common machinery of union, intersection and difference.

    Subclasses define ``_combine(states (k, n) bool) -> (n,) bool`` and
    ``_decider(distances (k, n)) -> (operand (n,) intp, flip (n,) bool)``:
    which operand's distance is used (``flip``: its negative, as for the
    subtracted shape of a difference).

    The boundary rule, the same for every combination: the combined solid is built
    from the operands' open interiors (``contains`` is strict), with the subtracted
    shape's surface removed too, so a point on an operand's surface is on the
    combined surface wherever the combination's boundary passes there (on the
    subtracted sphere's surface inside ``a``: boundary, not inside). Two operands
    that share a face leave a crack of boundary there. ``signed_distance`` is
    built from the operands' distances with the signs of their ``contains``, so
    ``contains`` is exactly ``signed_distance < 0`` and a boundary point has
    ``+0.0``.

    ``closest_point`` returns a point on the combined surface
    (``|signed_distance| <= SURFACE_TOLERANCE * max(1, |x|)``, SURFACE_TOLERANCE =
    1e-12). Where the nearest of the operands' closest points lies on it, that is
    the answer (exact when theirs are). Elsewhere the candidates are the operands'
    closest points that lie on it, points of the pairwise intersection curves
    (Gauss-Newton from several starts), the nearest points of a fixed sample of the
    combined surface (4096 points per primitive operand, taken once; it finds small pieces
    every ray misses) and the first crossings on the way to them, the first
    crossings of the combined surface along the way to each operand's closest point
    and along 26 rays (256 more where all miss); the best is refined by alternating
    the curve walk and a compass search over ray directions, which reaches creases
    and corners (a box edge through another operand), and the first crossing on the
    way to it replaces it (never across the shape). The result is a local closest point,
    measured against a dense sampling of the combined surface in the tests;
    ``distance`` is an upper bound on the true distance. An empty combination (no
    surface: disjoint operands of an intersection) gives the nearest operand
    point. ``index`` is -1.
    """

    distance_is_exact = False
    max_rounds = 64  # crossings of one operand examined per segment
    seed_samples = 4096  # per operand: the sampled combined surface seeding closest_point

    def _states(self, points):
        return np.stack([shape._contains(points) for shape in self.shapes])

    def _contains(self, points):
        return self._combine(self._states(points))

    def _distances(self, points):
        """Operand distances ``(k, n)`` with the signs of the operands' ``contains``.

        The magnitude is each operand's ``|signed_distance|``, the sign its exact
        ``contains`` (inside: negative, at least the smallest subnormal; outside or on
        the surface: ``+0.0`` or more), so the combined sign below is the combined
        ``contains`` wherever the operands' ``contains`` is exact.
        """
        out = np.empty((len(self.shapes), points.shape[0]))
        for i, shape in enumerate(self.shapes):
            magnitude = np.abs(shape._signed_distance(points))
            inside = shape._contains(points)
            out[i] = np.where(inside, -np.maximum(magnitude, _TINY), magnitude)
        return out

    def _signed_distance(self, points):
        distances = self._distances(points)
        operand, flip = self._decider(distances)
        value = distances[operand, np.arange(points.shape[0])]
        value = np.where(flip, -value, value)
        return value + 0.0  # -0.0 (a point on the subtracted surface) becomes +0.0

    def _per_operand(self, points, method):
        """Call ``method(shape, subset)`` for each operand on the points it decides."""
        operand, flip = self._decider(self._distances(points))
        results = []
        for j, shape in enumerate(self.shapes):
            rows = np.nonzero(operand == j)[0]
            if rows.size:
                results.append((rows, method(shape, points[rows])))
        return results, flip

    # ---- closest points on the combined surface ---------------------------------------

    def _on_surface(self, points):
        """``|signed_distance| <= SURFACE_TOLERANCE * max(1, max_i |x_i|)`` for ``(n, 3)``."""
        scale = np.maximum(1.0, np.max(np.abs(points), axis=1))
        return np.abs(self._signed_distance(points)) <= SURFACE_TOLERANCE * scale

    def _closest_point(self, points):
        n = points.shape[0]
        k = len(self.shapes)
        rows = np.arange(n)
        cand = np.empty((k, n, 3))
        cand_distance = np.empty((k, n))
        for i, shape in enumerate(self.shapes):
            closest = shape._closest_point(points)
            cand[i], cand_distance[i] = closest.point, closest.distance
        valid = np.stack([self._on_surface(c) for c in cand])
        masked = np.where(valid, cand_distance, np.inf)
        best = np.argmin(masked, axis=0)
        point = cand[best, rows].copy()
        distance = masked[best, rows].copy()
        # the combined surface lies on the operands' surfaces: where the nearest of all
        # operand closest points is on it, nothing on it is nearer; elsewhere look further
        open_rows = np.nonzero(~(distance <= cand_distance.min(axis=0)))[0]
        if open_rows.size:
            p = points[open_rows]
            q, d = point[open_rows], distance[open_rows]
            for x in self._more_candidates(p, cand[:, open_rows]):
                self._offer(p, q, d, np.arange(len(p)), x)
            for theta in (0.25, 1e-3):
                # the intersection curves again from the best point so far, then the
                # pattern search over ray directions from there
                known = np.nonzero(np.isfinite(d) & (d > 0))[0]
                for i in range(k):
                    for j in range(i + 1, k):
                        self._offer(p, q, d, known, self._curve_point(i, j, p[known], q[known]))
                if known.size:
                    q[known], d[known] = self._pattern_search(p[known], q[known], d[known],
                                                              theta)
            # never across the shape: the first crossing on the way to q replaces it
            known = np.nonzero(np.isfinite(d) & (d > 0))[0]
            hits = self._intersect_segments(p[known], q[known])
            nearer = hits.hit & (hits.t < 1.0)
            nearer[nearer] = self._on_surface(hits.point[nearer])
            q[known[nearer]] = hits.point[nearer]
            d[known[nearer]] = np.linalg.norm(q[known[nearer]] - p[known[nearer]], axis=1)
            # nothing found (an empty combination): the nearest operand point
            lost = ~np.isfinite(d)
            nearest = np.argmin(cand_distance[:, open_rows], axis=0)
            q[lost] = cand[nearest[lost], open_rows[lost]]
            d[lost] = np.linalg.norm(q[lost] - p[lost], axis=1)
            point[open_rows], distance[open_rows] = q, d
        return ClosestPoints(point, distance, np.full(n, -1, dtype=np.intp))

    def _offer(self, p, q, d, rows, x):
        """Keep candidate points ``x`` (``(len(rows), 3)``, NaN for none) of ``p[rows]``
        where they are nearer than ``q[rows]`` (updated in place with ``d``) and on the
        combined surface, after snapping: a candidate off it by rounding (Gauss-Newton
        at a box's edge) becomes the first crossing of the way from ``p`` to ``1e-6``
        past it."""
        if rows.size == 0:
            return
        dx = np.linalg.norm(x - p[rows], axis=1)
        better = np.nonzero(np.isfinite(dx) & (dx < d[rows]))[0]
        if better.size == 0:
            return
        y = x[better]
        off = np.nonzero(~self._on_surface(y))[0]
        if off.size:
            start = p[rows[better[off]]]
            hits = self._intersect_segments(start, y[off] + 1e-6 * (y[off] - start))
            y[off] = np.where(hits.hit[:, None], hits.point, np.nan)
            good = np.isfinite(y[:, 0])
            good[good] = self._on_surface(y[good])
            better, y = better[good], y[good]
        dy = np.linalg.norm(y - p[rows[better]], axis=1)
        keep = dy < d[rows[better]]
        q[rows[better[keep]]] = y[keep]
        d[rows[better[keep]]] = dy[keep]

    def _surface_seeds(self):
        """A sample of the combined surface: ``(s, 3)`` float64 points and ``(s,)`` intp
        operand labels, computed on first use and kept (plain arrays, so it pickles).

        Each operand's closest points of ``seed_samples`` points (a quarter as many for
        a combination or an implicit surface, whose closest points are searched for and
        cost far more) spread uniformly (fixed seed: results are reproducible) over its
        part of ``bounds()`` grown by 5 % of the diagonal (so edges and corners are
        reached from outside too), kept where they lie on the combined surface. This is
        what finds a small piece of the surface that every ray misses and that no
        intersection curve from the operands' closest points reaches, e.g. the sliver
        of a box outside a large subtracted sphere seen from far away (the 282 rays are
        about 0.2 rad apart). Operands whose part of the bounds is not finite are not
        sampled.
        """
        seeds = self.__dict__.get("_seed_points")
        if seeds is not None:
            return seeds, self._seed_labels
        box = self.bounds()
        rng = np.random.default_rng(20261220)
        points, labels = [np.empty((0, 3))], [np.empty(0, dtype=np.intp)]
        for j, shape in enumerate(self.shapes):
            own = shape.bounds()
            lo, hi = np.maximum(box[0], own[0]), np.minimum(box[1], own[1])
            if not (np.isfinite(lo).all() and np.isfinite(hi).all() and (lo <= hi).all()):
                continue
            size = np.linalg.norm(hi - lo)
            margin = 0.05 * size + 1e-9 * max(1.0, np.abs(lo).max(), np.abs(hi).max())
            # a quarter as many for operands whose closest points are searched for (a
            # combination's or implicit's cost some milliseconds per hundred points)
            count = self.seed_samples // (4 if isinstance(shape, (Implicit, _Combination)) else 1)
            x = rng.uniform(lo - margin, hi + margin, (count, 3))
            y = shape._closest_point(x).point
            y = y[np.isfinite(y).all(axis=1)]
            y = y[self._on_surface(y)] if y.size else y
            points.append(y)
            labels.append(np.full(y.shape[0], j, dtype=np.intp))
        self._seed_points = _read_only(np.concatenate(points))
        self._seed_labels = _read_only(np.concatenate(labels))
        return self._seed_points, self._seed_labels

    def _more_candidates(self, p, cand):
        """Further points on or near the combined surface for points ``p (m, 3)`` whose
        nearest operand point is not on it (``cand (k, m, 3)``: the operands' closest
        points). Yields ``(m, 3)`` arrays (NaN where there is none):

        - points of each pair's intersection curve, from each operand's closest point;
        - for each operand, the nearest point of the sampled combined surface on that
          operand (:meth:`_surface_seeds`) and the first crossing on the way to it;
        - the first crossing of the combined surface towards each operand's closest point;
        - the first crossing along the 26 ``RAY_DIRECTIONS``, as far as the farthest
          corner of ``bounds()`` (or 4 times the farthest operand point when unbounded).
        """
        k = len(self.shapes)
        for i in range(k):
            for j in range(k):
                if i != j:
                    yield self._curve_point(i, j, p, cand[i])
        seeds, labels = self._surface_seeds()
        for j in range(k):
            own = seeds[labels == j]
            if own.shape[0] == 0:
                continue
            # the sample is on the combined surface, so the way to just past it crosses
            # that surface there or nearer (at a grazing corner the sample itself counts)
            nearest = own[cKDTree(own).query(p)[1]]
            yield nearest
            hits = self._intersect_segments(p, p + (1.0 + 1e-6) * (nearest - p))
            yield np.where(hits.hit[:, None], hits.point, np.nan)
        for i in range(k):
            # towards the operand's closest point and three times as far (on into it)
            hits = self._intersect_segments(p, p + 3.0 * (cand[i] - p))
            yield np.where(hits.hit[:, None], hits.point, np.nan)
        box = self.bounds()
        far = np.maximum(np.abs(p - box[0]), np.abs(p - box[1]))
        reach = np.linalg.norm(far, axis=1)
        spread = 4.0 * np.max(np.linalg.norm(cand - p, axis=2), axis=0)
        reach = np.where(np.isfinite(reach), reach, spread)
        reach = np.where(reach > 0, reach, 1.0)
        m = p.shape[0]
        rows = np.arange(m)
        for directions in (RAY_DIRECTIONS, DENSE_RAY_DIRECTIONS):
            # the dense fan only for the points whose 26 rays all missed
            r = directions.shape[0]
            starts = np.repeat(p[rows], r, axis=0)
            ends = (p[rows, None] + reach[rows, None, None] * directions[None]).reshape(-1, 3)
            hits = self._intersect_segments(starts, ends)
            points = np.where(hits.hit[:, None], hits.point, np.nan).reshape(rows.size, r, 3)
            full = np.full((m, 3), np.nan)
            # every hit, and the intersection curves from every hit
            for c in range(r):
                full[rows] = points[:, c]
                yield full.copy()
            seeds = points.reshape(-1, 3)
            found = np.nonzero(np.isfinite(seeds[:, 0]))[0]
            for i in range(k):
                for j in range(i + 1, k):
                    curve = np.full((rows.size * r, 3), np.nan)
                    curve[found] = self._curve_point(i, j, starts[found], seeds[found])
                    curve = curve.reshape(rows.size, r, 3)
                    for c in range(r):
                        full[rows] = curve[:, c]
                        yield full.copy()
            rows = rows[~np.isfinite(points[..., 0]).any(axis=1)]
            if rows.size == 0:
                break

    def _pattern_search(self, p, q, d, theta=0.25, iterations=150):
        """Improve the surface points ``q`` of ``p`` by a pattern search over directions.

        ``h(u)`` = the distance to the first crossing of the combined surface along the
        ray from ``p`` in direction ``u``: the closest point is always the first
        crossing towards it, so minimising ``h`` near the direction of ``q`` finds the
        local closest point also at the surface's creases and corners (where two
        operands and a box's edge meet). Compass search (Kolda, Lewis and Torczon 2003,
        "Optimization by direct search", SIAM Review 45): 8 directions 45 degrees apart
        at angle ``theta`` around ``u``; a better one becomes ``u`` and ``theta``
        doubles (at most its start: 0.25 rad, 1e-3 in the second round); after a failure
        the compass turns by 15 degrees, and after three failures in a row ``theta``
        halves, down to 1e-8 rad. The turns let
        the search follow a crease of ``h`` (a curve where two operands meet), along
        which only a narrow cone of directions descends.
        """
        q, d = q.copy(), d.copy()
        u = (q - p) / d[:, None]
        start = theta
        theta = np.full(p.shape[0], start)
        turn = np.zeros(p.shape[0], dtype=np.intp)
        rows = np.arange(p.shape[0])
        angles = np.arange(8) * (np.pi / 4)
        for _ in range(iterations):
            if rows.size == 0:
                break
            ur = u[rows]
            # an orthonormal pair across u
            helper = np.where(np.abs(ur[:, :1]) < 0.6, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
            e1 = _unit(np.cross(ur, helper))
            e2 = np.cross(ur, e1)
            phi = angles[None, :] + (turn[rows] * (np.pi / 12))[:, None]  # (m, 8)
            across = np.cos(phi)[:, :, None] * e1[:, None] + np.sin(phi)[:, :, None] * e2[:, None]
            t = theta[rows][:, None, None]
            directions = np.cos(t) * ur[:, None] + np.sin(t) * across  # (m, 8, 3)
            reach = 2.0 * d[rows]
            starts = np.repeat(p[rows], 8, axis=0)
            ends = (p[rows, None] + reach[:, None, None] * directions).reshape(-1, 3)
            hits = self._intersect_segments(starts, ends)
            dist = np.where(hits.hit, np.linalg.norm(hits.point - starts, axis=1), np.inf)
            dist = dist.reshape(-1, 8)
            best = np.argmin(dist, axis=1)
            m = np.arange(rows.size)
            better = dist[m, best] < d[rows]
            # a crossing decided within 1e-10 of another operand's surface may lie a
            # little off the combined surface: only points on it count
            better[better] = self._on_surface(hits.point.reshape(-1, 8, 3)[m, best][better])
            win, lose = rows[better], rows[~better]
            q[win] = hits.point.reshape(-1, 8, 3)[m, best][better]
            d[win] = dist[m, best][better]
            u[win] = directions[m, best][better]
            theta[win] = np.minimum(start, 2.0 * theta[win])
            turn[lose] += 1
            halve = lose[turn[lose] == 3]
            turn[halve] = 0
            theta[halve] *= 0.5
            rows = rows[theta[rows] >= 1e-8]
        return q, d

    def _curve_point(self, i, j, p, start, iterations=40):
        """A point of ``surface_i`` and ``surface_j`` near the foot point of ``p``.

        Gauss-Newton on the two distances (the least-norm step ``x <- x - J^T (J
        J^T)^{-1} d`` with ``J`` the two unit normals) lands on the intersection curve;
        between landings the point moves along the curve's tangent ``t = n_i x n_j``
        towards the projection of ``p``, by ``c t t^T (p - x)``: ``c`` grows by 1.5 after
        a landing nearer to ``p`` and halves (the move undone) after one farther away,
        so a move cannot jump to another piece of the curve. Only landings on the
        combined surface count as nearer, so the walk ends at a crease point (where the
        curve crosses a box's edge) from the side where it is on the surface. NaN where
        the normals are (nearly) parallel or Gauss-Newton does not settle.
        """
        a, b = self.shapes[i], self.shapes[j]

        def land(x, steps=3):
            # Only finite rows reach the operands: their private queries skip validation,
            # and a mesh kernel given NaN coordinates indexes out of its arrays.
            na = np.full(x.shape, np.nan)
            nb = np.full(x.shape, np.nan)
            for _ in range(steps):
                rows = np.flatnonzero(np.isfinite(x).all(axis=1))
                if rows.size == 0:
                    break
                y = np.ascontiguousarray(x[rows])
                da, db = a._signed_distance(y), b._signed_distance(y)
                ma, mb = a._normal(y), b._normal(y)
                c = np.einsum("ij,ij->i", ma, mb)
                det = 1.0 - c * c
                good = det > 1e-12
                det = np.where(good, det, 1.0)
                alpha = (da - c * db) / det
                beta = (db - c * da) / det
                x = np.full(x.shape, np.nan)
                x[rows] = np.where(good[:, None], y - alpha[:, None] * ma - beta[:, None] * mb,
                                   np.nan)
                na = np.full(x.shape, np.nan)
                nb = np.full(x.shape, np.nan)
                na[rows], nb[rows] = ma, mb
            return x, na, nb

        def landed(x):
            # Only a landing on the combined surface counts. Where the curve runs over a
            # crease (a box's edge) the steps alternate between the faces' normals and do
            # not settle: such a landing lies a little off the surface, often nearer to p,
            # and taken as the best it would end the walk there, short of the crease point,
            # with no way to snap it onto the surface.
            ok = np.isfinite(x).all(axis=1)
            ok[ok] = self._on_surface(np.ascontiguousarray(x[ok]))
            return ok

        x, na, nb = land(start.copy())
        best, best_d = x.copy(), np.where(landed(x), np.linalg.norm(p - x, axis=1), np.inf)
        factor = np.full(p.shape[0], 0.5)
        for _ in range(iterations):
            tangent = _unit(np.cross(na, nb))
            moved = x + (factor * np.einsum("ij,ij->i", tangent, p - x))[:, None] * tangent
            x, na, nb = land(moved)
            d = np.linalg.norm(p - x, axis=1)
            nearer = d < best_d
            nearer[nearer] = landed(x[nearer])
            best[nearer], best_d[nearer] = x[nearer], d[nearer]
            factor = np.where(nearer, np.minimum(1.0, 1.5 * factor), 0.5 * factor)
            # after a worse landing go on from the best point (normals recomputed there)
            x = np.where(nearer[:, None], x, best)
            if not nearer.all():
                x, na, nb = land(x, 1)
        x, _, _ = land(best)
        return x

    def _normal(self, points):
        normal = np.empty((points.shape[0], 3))
        parts, flip = self._per_operand(points, lambda shape, p: shape._normal(p))
        for rows, value in parts:
            normal[rows] = value
        normal[flip] *= -1.0
        return normal

    def _matters(self, j, points, directions):
        """Whether crossing operand ``j``'s surface at ``points`` changes the combined state.

        Decided from the other operands' ``contains`` at the crossing: the state
        switches iff the combination differs with operand ``j`` inside and outside.
        Where another operand is on its own surface there too (``|d_i| <= 1e-10 s``,
        ``s = max(1, |point|)``: both cross at the same point, e.g. a shape shared
        by both sides of a difference), the combined ``contains`` is compared at
        ``point -/+ 1e-8 s`` along the unit segment ``directions`` instead.
        """
        states = self._states(points)
        states[j] = True
        inside = self._combine(states)
        states[j] = False
        matters = inside != self._combine(states)
        scale = np.maximum(1.0, np.max(np.abs(points), axis=1))
        shared = np.zeros(points.shape[0], dtype=bool)
        for i, shape in enumerate(self.shapes):
            if i != j:
                shared |= np.abs(shape._signed_distance(points)) <= 1e-10 * scale
        if shared.any():
            step = (1e-8 * scale[shared])[:, None] * directions[shared]
            before = self._contains(points[shared] - step)
            matters[shared] = before != self._contains(points[shared] + step)
        return matters

    def _flip_normal(self, j):
        return False

    def _intersect_segments(self, starts, ends):
        n = starts.shape[0]
        direction = ends - starts
        length = np.linalg.norm(direction, axis=1)
        unit = np.zeros_like(direction)
        np.divide(direction, length[:, None], out=unit, where=length[:, None] > 0)
        best_t = np.full(n, np.inf)
        best_point = np.full((n, 3), np.nan)
        best_normal = np.full((n, 3), np.nan)
        for j, shape in enumerate(self.shapes):
            rows = np.arange(n)
            t_from = np.zeros(n)
            nudge = np.full(n, 1e-12)
            for _ in range(self.max_rounds):
                rows = rows[t_from[rows] < np.minimum(best_t[rows], 1.0)]
                if rows.size == 0:
                    break
                tr = t_from[rows]
                local_starts = np.where(tr[:, None] > 0,
                                        starts[rows] + tr[:, None] * direction[rows],
                                        starts[rows])
                hits = shape._intersect_segments(local_starts, ends[rows])
                t = tr + hits.t * (1.0 - tr)
                useful = hits.hit & (t < best_t[rows])
                rows, t = rows[useful], t[useful]
                point, normal = hits.point[useful], hits.normal[useful]
                if rows.size == 0:
                    break
                matters = self._matters(j, point, unit[rows])
                won = rows[matters]
                best_t[won] = t[matters]
                best_point[won] = point[matters]
                sign = -1.0 if self._flip_normal(j) else 1.0
                best_normal[won] = sign * normal[matters]
                # step just past a crossing that does not change the combined state
                go_on = ~matters
                rows, t = rows[go_on], t[go_on]
                # the same crossing found again from just past it: step further next time
                repeated = (t_from[rows] > 0) & (t - t_from[rows] <= nudge[rows])
                nudge[rows[repeated]] *= 16.0
                t_from[rows] = t + nudge[rows]
        hit = np.isfinite(best_t)
        result = SegmentHits.misses(n)
        result.hit[:] = hit
        result.t[hit] = best_t[hit]
        result.point[hit] = best_point[hit]
        result.normal[hit] = best_normal[hit]
        return result


class Union(_Combination):
    """Points inside any operand. Build with :func:`union`.

    Notes
    -----
    ``signed_distance`` is ``min_i d_i``: exact outside the union (when the
    operands' distances are), inside it ``|min_i d_i| <=`` the true depth (a
    lower bound). ``normal`` comes from the operand with the smallest distance.
    ``closest_point`` lies on the union's surface (see :class:`_Combination`).

    ``intersect_segments`` collects each operand's crossings in order along the
    segment (calling the operand again from just past a crossing, at most
    ``max_rounds`` = 64 crossings per operand) and reports the first one where
    the combined ``contains`` changes: crossing operand j matters iff no other
    operand contains the crossing point. Exact when the operands' crossings are;
    two crossings of one operand closer than ~1e-12 of the segment are merged.
    Where two operands cross at the same point (within 1e-10, e.g. a shape used
    on both sides of a difference) the combined ``contains`` is compared 1e-8
    before and after the point along the segment instead, so features thinner
    than that there are not resolved.
    """

    def __init__(self, *shapes):
        if not shapes:
            raise ValueError("union needs at least one shape")
        self.shapes = tuple(_as_shape(s, f"shapes[{i}]") for i, s in enumerate(shapes))

    def _combine(self, states):
        return np.any(states, axis=0)

    def _decider(self, distances):
        return np.argmin(distances, axis=0), np.zeros(distances.shape[1], dtype=bool)

    def bounds(self):
        boxes = np.stack([s.bounds() for s in self.shapes])
        return np.stack([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])


class Intersection(_Combination):
    """Points inside every operand. Build with :func:`intersection`.

    Notes
    -----
    ``signed_distance`` is ``max_i d_i``: exact inside the intersection (when
    the operands' are), outside it a lower bound on the true distance.
    ``normal`` comes from the operand with the largest distance;
    ``closest_point`` lies on the intersection's surface (see
    :class:`_Combination`). Crossings as for
    :class:`Union`, with "matters" meaning every other operand contains the point.
    ``bounds()`` is the overlap of the operands' boxes (lower > upper on some
    axis when they do not overlap: the intersection is empty).
    """

    def __init__(self, *shapes):
        if not shapes:
            raise ValueError("intersection needs at least one shape")
        self.shapes = tuple(_as_shape(s, f"shapes[{i}]") for i, s in enumerate(shapes))

    def _combine(self, states):
        return np.all(states, axis=0)

    def _decider(self, distances):
        return np.argmax(distances, axis=0), np.zeros(distances.shape[1], dtype=bool)

    def bounds(self):
        boxes = np.stack([s.bounds() for s in self.shapes])
        return np.stack([boxes[:, 0].max(axis=0), boxes[:, 1].min(axis=0)])


class Difference(_Combination):
    """Points inside ``a`` and not inside ``b``. Build with :func:`difference`.

    Notes
    -----
    ``signed_distance`` is ``max(d_a, -d_b)``: exact inside (when the operands'
    are), a lower bound outside. ``normal`` comes from the operand that decides
    (``b``'s normal reversed); ``closest_point`` lies on the difference's surface
    (see :class:`_Combination`). ``contains``: inside ``a`` and strictly outside
    ``b`` (not on its surface). Crossings as
    for :class:`Union`: a crossing of ``a`` matters outside ``b``, a crossing of
    ``b`` inside ``a``. ``bounds()`` are ``a``'s.
    """

    def __init__(self, a, b):
        self.shapes = (_as_shape(a, "a"), _as_shape(b, "b"))

    def _combine(self, states):
        return states[0] & ~states[1]

    def _contains(self, points):
        # inside a and strictly outside b: a point on b's surface is on the boundary of
        # the difference, as the sign of max(d_a, -d_b) says
        inside = self.shapes[0]._contains(points)
        rows = np.nonzero(inside)[0]
        if rows.size:
            b = self.shapes[1]
            subset = points[rows]
            inside[rows] = ~b._contains(subset) & (b._signed_distance(subset) != 0)
        return inside

    def _decider(self, distances):
        flip = -distances[1] > distances[0]
        return flip.astype(np.intp), flip

    def _flip_normal(self, j):
        return j == 1

    def bounds(self):
        return self.shapes[0].bounds()


def union(*shapes: Shape) -> "Union":
    """The union of any number of shapes (points inside any of them): a :class:`Union`.

    Examples
    --------
    >>> import geom
    >>> pair = geom.union(geom.Sphere([0, 0, 0], 1.0), geom.Sphere([3, 0, 0], 1.0))
    >>> float(pair.signed_distance([1.5, 0, 0]))
    0.5
    """
    return Union(*shapes)


def intersection(*shapes: Shape) -> "Intersection":
    """The intersection of shapes (points inside all of them): an :class:`Intersection`.

    Examples
    --------
    >>> import geom
    >>> lens = geom.intersection(geom.Sphere([0, 0, 0], 1.0), geom.Sphere([1, 0, 0], 1.0))
    >>> lens.contains([[0.5, 0, 0], [-0.5, 0, 0]])
    array([ True, False])
    """
    return Intersection(*shapes)


def difference(a: Shape, b: Shape) -> "Difference":
    """Points inside ``a`` but not inside ``b``: a :class:`Difference`.

    Examples
    --------
    >>> import geom
    >>> cut = geom.difference(geom.Box([0, 0, 0], [1, 1, 1]), geom.Sphere([1, 1, 1], 1.0))
    >>> cut.contains([[-0.5, -0.5, -0.5], [0.9, 0.9, 0.9]])
    array([ True, False])
    """
    return Difference(a, b)
