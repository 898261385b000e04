"""Implicit surfaces ``f(x) = 0`` and constructive solid geometry over any shapes.

:class:`Implicit` wraps a user function ``f`` (negative inside); :func:`union`,
:func:`intersection` and :func:`difference` combine any :class:`geom.Shape`
objects (primitives, meshes, implicits, level sets, other combinations).

Everything is batched: the user function is always called on an ``(m, 3)``
array holding every point that still needs an answer, never point by point.
"""

import numbers

import numpy as np

from ._array import as_array, as_positive, frozen
from .results import ClosestPoints, SegmentHits
from .shape import Shape

__all__ = ["Implicit", "union", "intersection", "difference", "Union", "Intersection", "Difference"]

# Direction used where a gradient vanishes (a normal must never be NaN).
FALLBACK_NORMAL = np.array([0.0, 0.0, 1.0])

# Points per call of the user function when sampling many segments at once.
_CHUNK = 1 << 20


def _read_only(points):
    view = points.view()
    view.flags.writeable = False
    return view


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
    first-order approximation near the surface, not a bound in general); where
    the gradient vanishes it is ``f`` itself. The sign is always the sign of ``f``.

    ``normal`` is ``grad f / |grad f|``; where the gradient is zero it is
    ``FALLBACK_NORMAL = (0, 0, 1)``.

    ``closest_point`` projects by Newton's method ``x <- x - f grad f / |grad f|^2``
    (at most 100 steps, each point stops on its own once a step is below
    ``1e-13`` times its scale). The result lies on ``f = 0`` but is the
    Euclidean closest point only where the gradient lines are straight (distance
    functions, radial functions such as ``|x|^2 - r^2``); in general it is an
    approximation. A point with zero gradient is first moved by ``h`` along
    ``FALLBACK_NORMAL``. ``index`` is -1. Where Newton does not converge (no zero
    set nearby, a wildly varying ``f``) the point after 100 steps is returned:
    check ``function(point)`` when that matters.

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
    """

    distance_is_exact = False

    def __init__(self, function, gradient=None, bounds=None, lipschitz=None, *, samples=64,
                 touch_tolerance=1e-9):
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
            if box.shape != (2, 3) or np.isnan(box).any():
                raise ValueError(f"bounds must be (lower, upper) of shape (2, 3), got {box.shape}")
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

    def _gradient(self, points):
        """``grad f`` at ``points (n, 3)``: ``(n, 3)`` float64, checked."""
        n = points.shape[0]
        if n == 0:
            return np.zeros((0, 3))
        if self.gradient is not None:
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
        h = self._steps(points)
        plus = np.repeat(points[None], 3, axis=0)  # (3, n, 3): axis a moved by +h
        minus = plus.copy()
        for axis in range(3):
            plus[axis, :, axis] += h
            minus[axis, :, axis] -= h
        values = self._evaluate(np.concatenate([plus, minus]).reshape(-1, 3)).reshape(2, 3, n)
        # divide by the step actually taken (x + h and x - h are rounded)
        taken = np.stack([plus[a, :, a] - minus[a, :, a] for a in range(3)])
        return ((values[0] - values[1]) / taken).T.copy()

    # ---- the Shape protocol ------------------------------------------------------------

    def bounds(self):
        return self._bounds.copy()

    def _contains(self, points):
        return self._evaluate(points) < 0.0

    def _signed_distance(self, points):
        values = self._evaluate(points)
        if self.lipschitz is not None:
            return values / self.lipschitz
        norm = np.linalg.norm(self._gradient(points), axis=1)
        out = values.copy()
        np.divide(values, norm, out=out, where=norm > 0)
        return out

    def _normal(self, points):
        return _unit(self._gradient(points))

    def _closest_point(self, points, max_iterations=100):
        q = points.copy()
        scale = np.maximum(1.0, np.max(np.abs(points), axis=1))
        if self.step is not None:
            scale = np.maximum(scale, self.step * 1e6)
        rows = np.arange(points.shape[0])
        for _ in range(max_iterations):
            if rows.size == 0:
                break
            x = q[rows]
            f = self._evaluate(x)
            grad = self._gradient(x)
            g2 = np.einsum("ij,ij->i", grad, grad)
            on = f == 0
            flat = ~on & (g2 == 0)
            q[rows[flat]] += self._steps(x[flat])[:, None] * FALLBACK_NORMAL
            move = ~on & ~flat
            delta = (f[move] / g2[move])[:, None] * grad[move]
            q[rows[move]] = x[move] - delta
            small = np.zeros(rows.size, dtype=bool)
            small[move] = np.linalg.norm(delta, axis=1) <= 1e-13 * scale[rows[move]]
            rows = rows[~(on | small)]
        distance = np.linalg.norm(points - q, axis=1)
        return ClosestPoints(q, distance, np.full(points.shape[0], -1, dtype=np.intp))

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
    """

    distance_is_exact = False
    max_rounds = 64  # crossings of one operand examined per segment

    def _states(self, points):
        return np.stack([shape._contains(points) for shape in self.shapes])

    def _contains(self, points):
        return self._combine(self._states(points))

    def _distances(self, points):
        return np.stack([shape._signed_distance(points) for shape in self.shapes])

    def _signed_distance(self, points):
        distances = self._distances(points)
        operand, flip = self._decider(distances)
        value = distances[operand, np.arange(points.shape[0])]
        return np.where(flip, -value, value)

    def _per_operand(self, points, method):
        """Call ``method(shape, subset)`` for each operand on the points it decides."""
        operand, flip = self._decider(self._distances(points))
        results = []
        for j, shape in enumerate(self.shapes):
            rows = np.nonzero(operand == j)[0]
            if rows.size:
                results.append((rows, method(shape, points[rows])))
        return results, flip

    def _closest_point(self, points):
        n = points.shape[0]
        point = np.empty((n, 3))
        distance = np.empty(n)
        parts, _ = self._per_operand(points, lambda shape, p: shape._closest_point(p))
        for rows, closest in parts:
            point[rows] = closest.point
            distance[rows] = closest.distance
        return ClosestPoints(point, distance, np.full(n, -1, dtype=np.intp))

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
    lower bound). ``closest_point`` and ``normal`` come from the operand with the
    smallest distance (exact outside the union; inside, the point may lie inside
    another operand: approximate). ``index`` is -1.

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
    ``closest_point`` and ``normal`` come from the operand with the largest
    distance (approximate outside). ``index`` is -1. Crossings as for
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
    are), a lower bound outside. ``closest_point`` and ``normal`` come from the
    operand that decides (``b``'s normal reversed). ``index`` is -1. Crossings as
    for :class:`Union`: a crossing of ``a`` matters outside ``b``, a crossing of
    ``b`` inside ``a``. ``bounds()`` are ``a``'s.
    """

    def __init__(self, a, b):
        self.shapes = (_as_shape(a, "a"), _as_shape(b, "b"))

    def _combine(self, states):
        return states[0] & ~states[1]

    def _decider(self, distances):
        flip = -distances[1] > distances[0]
        return flip.astype(np.intp), flip

    def _flip_normal(self, j):
        return j == 1

    def bounds(self):
        return self.shapes[0].bounds()


def union(*shapes):
    """The union of any number of shapes (points inside any of them): a :class:`Union`."""
    return Union(*shapes)


def intersection(*shapes):
    """The intersection of shapes (points inside all of them): an :class:`Intersection`."""
    return Intersection(*shapes)


def difference(a, b):
    """Points inside ``a`` but not inside ``b``: a :class:`Difference`."""
    return Difference(a, b)
