"""Compare any geometric query function with the exact answer of :mod:`geom.testing.oracles`.

:func:`crosscheck` runs a callable (your own code, trimesh, Open3D, geom) on a batch of
inputs, compares every answer with the oracle's, and returns a :class:`CrosscheckReport`:
how many disagree, the worst cases with their inputs, and a minimal failing example found
by hypothesis's shrinking (when hypothesis is installed). In pytest::

    report = crosscheck(my_contains, "contains", mesh, points)
    assert report.ok, report

:func:`peer` builds the functions of the common libraries (trimesh, Open3D, python-fcl)
for a mesh, with their conventions translated (sign, rays as segments, float32).
"""

import math
from typing import NamedTuple

import numpy as np

from . import oracles

__all__ = ["crosscheck", "CrosscheckReport", "Case", "QUERIES", "peer", "PEERS", "draw"]

# query -> (method a geom shape has for it, kind of input)
QUERIES = {
    "contains": ("contains", "points"),
    "signed_distance": ("signed_distance", "points"),
    "distance": ("closest_point", "points"),
    "closest_point": ("closest_point", "points"),
    "first_hit": ("intersect_segments", "segments"),
}


class Case(NamedTuple):
    """One compared input: ``input`` (a point, or a ``(start, end)`` pair), the function's
    answer ``got``, the oracle's ``expected`` and the ``error`` that ranks cases.

    Examples
    --------
    A signed distance off by 0.1 everywhere: the worst case is a :class:`Case`.

    >>> import numpy as np, geom
    >>> from geom.testing import crosscheck
    >>> sphere = geom.Sphere([0, 0, 0], 1.0)
    >>> report = crosscheck(lambda p: sphere.signed_distance(p) + 0.1, "signed_distance",
    ...                     sphere, np.array([[0, 0, 2.0]]), shrink=False)
    >>> print(report.worst[0])
    input [0.0, 0.0, 2.0]: got 1.1, expected 1.0 (error 0.1)
    """

    input: object
    got: object
    expected: object
    error: float

    def __str__(self):
        return (f"input {_format(self.input)}: got {_format(self.got)}, expected "
                f"{_format(self.expected)} (error {self.error:.3g})")


def _format(x):
    if isinstance(x, tuple) and len(x) == 2 and all(np.ndim(v) == 1 for v in x):
        return f"{_format(x[0])} -> {_format(x[1])}"
    if isinstance(x, np.ndarray):
        return "[" + ", ".join(repr(float(v)) for v in x.ravel()) + "]"
    if isinstance(x, (np.floating, float)):
        return repr(float(x))
    if isinstance(x, np.bool_):
        return repr(bool(x))
    return repr(x) if x is not None else "miss"


class CrosscheckReport(str):
    """The result of :func:`crosscheck`: a ``str`` (the readable report) with attributes.

    Being a string, it is printed whole as the message of ``assert report.ok, report``
    (pytest shortens the ``repr`` of other objects).

    Attributes
    ----------
    name : str
        The function's name.
    query : str
    shape : str
        ``repr`` of the shape.
    n : int
        Inputs compared.
    disagreements : int
        Inputs where the answers differ by more than the tolerance.
    ignored : int
        ``contains`` disagreements not counted: within ``tolerance`` of the surface, or
        where the answer is a convention (:func:`geom.testing.oracles.contains_ambiguous`:
        on an open mesh's surface).
    worst : list of Case
        Up to ``worst`` disagreeing cases, largest error first.
    minimal : Case or None
        The smallest failing input hypothesis's shrinking found (None when all agree or
        hypothesis is not installed).
    tolerance : float
    sign : int
    flaky : bool
        The function answered one input differently on two calls, so shrinking stopped;
        ``minimal`` is then the simplest failing input of the batch.
    ok : bool
        No disagreements.

    Examples
    --------
    >>> import numpy as np, geom
    >>> from geom.testing import crosscheck
    >>> sphere = geom.Sphere([0, 0, 0], 1.0)
    >>> report = crosscheck(sphere.contains, "contains", sphere,
    ...                     np.array([[0, 0, 0.5], [0, 0, 2.0]]))
    >>> report.ok, report.n, report.disagreements
    (True, 2, 0)
    """

    def __new__(cls, name, query, shape, n, disagreements, ignored, worst, minimal,  # noqa: PLR0913
                tolerance, sign, flaky=False):
        text = _report_text(name, query, shape, n, disagreements, ignored, worst, minimal,
                            tolerance, sign, flaky)
        self = super().__new__(cls, text)
        self.name, self.query, self.shape, self.n = name, query, shape, n
        self.disagreements, self.ignored, self.worst = disagreements, ignored, worst
        self.minimal, self.tolerance, self.sign = minimal, tolerance, sign
        self.flaky = flaky
        return self

    @property
    def ok(self):
        """True when nothing disagrees (also the report's truth value)."""
        return self.disagreements == 0

    def __bool__(self):
        return self.ok

    def __repr__(self):
        return (f"CrosscheckReport(name={self.name!r}, query={self.query!r}, n={self.n}, "
                f"disagreements={self.disagreements}, ok={self.ok})")

    def __str__(self):
        return str.__str__(self)

    def __eq__(self, other):
        return self is other

    def __ne__(self, other):
        return self is not other

    __hash__ = object.__hash__


def _report_text(name, query, shape, n, disagreements, ignored, worst, minimal, tolerance,  # noqa: PLR0913
                 sign, flaky):
    lines = [f"crosscheck {name} ({query!r}) on {shape}: {disagreements} of {n} disagree with "
             f"the exact answer (tolerance {tolerance:g}"
             + (f", sign {sign:+d}" if sign != 1 else "")
             + (f", {ignored} ignored: within tolerance of the surface or where either answer "
                "is allowed" if ignored else "") + ")"]
    if worst:
        lines.append("worst cases:")
        lines += [f"  {case}" for case in worst]
    if minimal is not None:
        lines.append(f"minimal failing example: {minimal}"
                     + (" (not shrunk: the function is not deterministic)" if flaky else ""))
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------
# inputs


def _as_inputs(kind, inputs):
    if kind == "points":
        points = np.asarray(inputs, dtype=np.float64)
        if points.ndim == 1 and points.shape == (3,):
            points = points[None]
        if points.ndim != 2 or points.shape[1] != 3 or not np.all(np.isfinite(points)):
            raise ValueError(f"inputs must be finite points of shape (n, 3), got shape "
                             f"{points.shape}")
        return (points,)
    try:
        starts, ends = inputs
    except (TypeError, ValueError):
        raise ValueError("inputs must be a pair (starts (n, 3), ends (n, 3)) for segment "
                         "queries") from None
    starts = np.atleast_2d(np.asarray(starts, dtype=np.float64))
    ends = np.atleast_2d(np.asarray(ends, dtype=np.float64))
    if starts.shape != ends.shape or starts.ndim != 2 or starts.shape[1] != 3:
        raise ValueError(f"inputs must be starts and ends of the same shape (n, 3), got "
                         f"{starts.shape} and {ends.shape}")
    if not (np.all(np.isfinite(starts)) and np.all(np.isfinite(ends))):
        raise ValueError("inputs must be finite")
    return starts, ends


def _is_strategy(inputs):
    try:
        from hypothesis.strategies import SearchStrategy
    except ImportError:
        return False
    return isinstance(inputs, SearchStrategy)


def draw(strategy, n, seed=0):
    """``n`` examples of a hypothesis strategy, the same ones on every call with ``seed``.

    Runs hypothesis's generation phase only (no database, no shrinking); a strategy that
    cannot produce ``n`` distinct examples gives fewer.
    """
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import strategies as st

    found = []

    @settings(max_examples=n, database=None, deadline=None, phases=[Phase.generate],
              derandomize=True, suppress_health_check=list(HealthCheck))
    @given(st.just(seed), strategy)
    def collect(_, value):
        found.append(value)

    collect()
    return found[:n]


def _stack(kind, examples):
    if kind == "points":
        return (np.array(examples, dtype=np.float64).reshape(-1, 3),)
    starts = np.array([s for s, _ in examples], dtype=np.float64).reshape(-1, 3)
    ends = np.array([e for _, e in examples], dtype=np.float64).reshape(-1, 3)
    return starts, ends


def _row(kind, arrays, i):
    if kind == "points":
        return arrays[0][i]
    return arrays[0][i], arrays[1][i]


# ---------------------------------------------------------------------------------------
# answers


def _answers(function, query, arrays, sign):
    """The function's answers as arrays, checked for shape and dtype."""
    n = arrays[0].shape[0]
    result = function(*arrays)
    if query == "first_hit":
        result = getattr(result, "t", result)
        want, shape = "floating", (n,)
    elif query == "closest_point":
        result = getattr(result, "point", result)
        want, shape = "floating", (n, 3)
    elif query == "contains":
        want, shape = "bool", (n,)
    else:
        result = getattr(result, "distance", result)
        want, shape = "floating", (n,)
    result = np.asarray(result)
    if result.shape != shape:
        raise ValueError(f"function must return shape {shape} for {query!r} on {n} inputs, got "
                         f"{result.shape}")
    good = result.dtype == np.bool_ if want == "bool" else np.issubdtype(result.dtype,
                                                                         np.floating)
    if not good:
        raise ValueError(f"function must return {want} values for {query!r}, got dtype "
                         f"{result.dtype}")
    if query == "signed_distance":
        result = sign * result
    return result


def _expected(query, shape, arrays):
    if query == "contains":
        return oracles.contains(shape, arrays[0])
    if query == "signed_distance":
        return oracles.signed_distance(shape, arrays[0])
    if query in ("distance", "closest_point"):
        return oracles.closest_point(shape, arrays[0])[1]
    t, _ = oracles.first_hit(shape, *arrays)
    return t


def _errors(query, shape, arrays, got, expected, tolerance):
    """(error (n,) float64, disagree (n,) bool, ignored (n,) bool)."""
    n = arrays[0].shape[0]
    ignored = np.zeros(n, dtype=bool)
    if query == "contains":
        wrong = got != expected
        error = np.zeros(n)
        if wrong.any() and "distance" in oracles.supported(shape):
            error[wrong] = oracles.closest_point(shape, arrays[0][wrong])[1]
            # tolerance 0 ignores nothing: a point exactly on the surface is not inside
            ignored = wrong & (error <= tolerance) if tolerance > 0 else ignored
        if wrong.any():
            # an open mesh's surface (winding number 1/2): either answer is allowed
            rows = np.flatnonzero(wrong & ~ignored)
            ignored[rows] = oracles.contains_ambiguous(shape, arrays[0][rows])
        return error, wrong & ~ignored, ignored
    if query == "first_hit":
        length = np.linalg.norm(arrays[1] - arrays[0], axis=1)
        exact_hit = np.array([t is not None for t in expected])
        got_hit = np.isfinite(got) & (got >= 0) & (got <= 1)
        error = np.full(n, np.inf)
        both = exact_hit & got_hit
        exact_t = np.array([float(t) if t is not None else np.inf for t in expected])
        error[both] = np.abs(got[both] - exact_t[both]) * length[both]
        error[~exact_hit & ~got_hit & ~np.isnan(got)] = 0.0
        # a hit the exact answer does not have, or one before the exact first hit: its error
        # is at most the reported point's distance to the surface (an upper bound of the
        # segment's), so a segment passing within tolerance of an edge, or starting within
        # rounding of a sphere, may be called a hit there; a missed hit always disagrees
        early = both & (got < exact_t) & (error > tolerance)
        extra = np.flatnonzero((got_hit & ~exact_hit) | early)
        if extra.size and "distance" in oracles.supported(shape):
            reported = arrays[0][extra] + got[extra, None] * (arrays[1][extra] - arrays[0][extra])
            distance = oracles.closest_point(shape, reported)[1]
            error[extra] = np.where(early[extra], np.minimum(error[extra], distance), distance)
        return error, error > tolerance, ignored
    if query == "closest_point":
        got = np.linalg.norm(got - arrays[0], axis=1)
    error = np.abs(got - expected)
    error = np.where(np.isnan(error), np.inf, error)
    return error, error > tolerance, ignored


def _case(kind, arrays, i, got, expected, error):
    value = expected[i]
    if isinstance(value, (np.bool_, bool)):
        value = bool(value)
    return Case(_row(kind, arrays, i), got[i], value, float(error[i]))


def _simplicity(x):
    # fewer significant digits and smaller magnitudes first: a readable example
    values = np.ravel(np.asarray(x, dtype=np.float64))
    return sum(len(repr(float(v))) for v in values)


def _hard_inputs(shape, kind):
    from hypothesis import strategies as st

    import geom

    from . import strategies as gst

    if kind == "points":
        return gst.points_near(shape)
    if isinstance(shape, geom.TriangleMesh):
        return gst.segments_through_features(shape)
    near = gst.points_near(shape)
    return st.tuples(near, near)


def _simpler_values(x):
    # candidate values for one coordinate, simplest first (hypothesis shrinks a sampled_from
    # towards its first element): 0, the nearest integer, quarter, 1/1024, then x itself
    x = float(x)
    values = [0.0, float(np.round(x)), float(np.round(4 * x) / 4), float(np.round(1024 * x) / 1024),
              x]
    return list(dict.fromkeys(values))


def _near_failing(kind, failing):
    """A strategy of inputs derived from the failing ones, each coordinate free to shrink to
    a simpler value independently (so hypothesis can drop digits the failure does not need)."""
    from hypothesis import strategies as st

    def coordinates(row):
        return st.tuples(*[st.sampled_from(_simpler_values(x)) for x in row]).map(
            lambda v: np.array(v, dtype=np.float64))

    def one(value):
        if kind == "points":
            return coordinates(value)
        # simplifying both ends must not make a segment of length zero out of a longer one
        pair = st.tuples(coordinates(value[0]), coordinates(value[1]))
        if np.array_equal(value[0], value[1]):
            return pair
        return pair.filter(lambda v: not np.array_equal(v[0], v[1]))

    return st.sampled_from(failing).flatmap(one)


def _shrink(check, candidates):
    """The minimal failing input of hypothesis's ``find`` over ``candidates``, or None."""
    from hypothesis import HealthCheck, find, settings
    from hypothesis.errors import Flaky, NoSuchExample

    try:
        return find(candidates, check, settings=settings(
            database=None, deadline=None, max_examples=200, derandomize=True,
            suppress_health_check=list(HealthCheck))), False
    except NoSuchExample:
        return None, False
    except Flaky:
        # the function answered the same input differently on two calls (trimesh's contains
        # retries ambiguous rays in random directions): no shrinking is possible
        return None, True


def _check_arguments(function, query, shape, tolerance, sign):
    if not callable(function):
        raise ValueError(f"function must be callable, got {type(function).__name__}")
    if query not in QUERIES:
        raise ValueError(f"query must be one of {sorted(QUERIES)}, got {query!r}")
    method = QUERIES[query][0]
    if not hasattr(shape, method):
        raise ValueError(f"query {query!r} needs shape.{method}(), which "
                         f"{type(shape).__name__} lacks")
    if query not in oracles.supported(shape):
        raise ValueError(f"query {query!r} has no exact oracle for {type(shape).__name__} "
                         f"(supported: {', '.join(oracles.supported(shape)) or 'none'})")
    try:
        tolerance = float(tolerance)
    except (TypeError, ValueError):
        raise ValueError(f"tolerance must be a number, got {tolerance!r}") from None
    if not tolerance >= 0 or math.isinf(tolerance):
        raise ValueError(f"tolerance must be finite and >= 0, got {tolerance}")
    if sign not in (1, -1):
        raise ValueError(f"sign must be +1 or -1 (-1 for functions positive inside), got "
                         f"{sign!r}")
    return tolerance


def crosscheck(function, query, shape, inputs, tolerance=0.0, sign=1, worst=5, shrink=True,  # noqa: PLR0913
               name=None, max_examples=100):
    """Compare ``function`` with the exact answer of ``query`` on ``shape``.

    Parameters
    ----------
    function : callable
        Batched: ``function(points (n, 3)) -> (n,)`` bool for ``"contains"``, ``(n,)`` float
        for ``"signed_distance"`` and ``"distance"``, ``(n, 3)`` float (or an object with
        ``.point``) for ``"closest_point"``; ``function(starts (n, 3), ends (n, 3)) -> (n,)``
        float ``t`` of the first crossing (``inf`` or anything outside [0, 1] for a miss; or
        an object with ``.t``, like :class:`geom.SegmentHits`) for ``"first_hit"``.
    query : {"contains", "signed_distance", "distance", "closest_point", "first_hit"}
    shape : geom.Shape
        The exact object (a :class:`geom.TriangleMesh` for most peers); the oracle answers for
        it (:func:`geom.testing.oracles.supported` lists what it can).
    inputs : array_like or hypothesis strategy
        ``(n, 3)`` points, or ``(starts, ends)`` for ``"first_hit"``; or a strategy of single
        inputs (a ``(3,)`` point, a ``(start, end)`` pair), of which ``max_examples`` are drawn
        (the same ones every run).
    tolerance : float, >= 0
        Allowed absolute error: of distances; of the crossing point along the segment
        (``|t - t_exact| * |end - start|``) for ``"first_hit"``, where a reported hit on a
        segment that misses, or before the exact first hit, is allowed when the reported point
        is within ``tolerance`` of the surface, and a reported miss on one that hits always
        disagrees; for ``"contains"``,
        disagreements at points within ``tolerance`` of the surface are ignored (counted in
        ``report.ignored``), and so are those on an open mesh's surface, where either answer
        is allowed.
    sign : {1, -1}
        -1 for a ``signed_distance`` that is positive inside (trimesh's convention).
    worst : int
        How many of the worst disagreements the report keeps.
    shrink : bool
        When there are disagreements and hypothesis is installed, search for a minimal
        failing input by shrinking: the inputs hard for the shape
        (:func:`geom.testing.strategies.points_near`,
        :func:`~geom.testing.strategies.segments_through_features`) before the failing ones.
    name : str, optional
        The function's name in the report (default: its ``__qualname__``).
    max_examples : int
        Examples drawn when ``inputs`` is a strategy.

    Returns
    -------
    CrosscheckReport
        ``report.ok`` is True when nothing disagrees: ``assert report.ok, report``.

    Raises
    ------
    ValueError
        An unknown query, one the shape lacks or has no oracle for, a tolerance below zero,
        a sign other than +-1, malformed inputs, or a function returning the wrong shape or
        dtype.

    Notes
    -----
    The oracle is slow (brute force and rational arithmetic, a Python loop over the inputs):
    keep meshes to a few thousand faces and inputs to a few hundred.

    Examples
    --------
    Our mesh's first hits on segments drawn through its own edges and vertices (the hard
    cases) agree with the exact oracle:

    >>> import trimesh, geom
    >>> from geom.testing import crosscheck, strategies
    >>> cube = trimesh.creation.box()
    >>> mesh = geom.TriangleMesh(cube.vertices, cube.faces)
    >>> report = crosscheck(mesh.intersect_segments, "first_hit", mesh,
    ...                     strategies.segments_through_features(mesh), max_examples=20)
    >>> report.ok, report.n
    (True, 20)
    """
    tolerance = _check_arguments(function, query, shape, tolerance, sign)
    kind = QUERIES[query][1]
    strategy = inputs if _is_strategy(inputs) else None
    if strategy is not None:
        arrays = _stack(kind, draw(strategy, max_examples))
    else:
        arrays = _as_inputs(kind, inputs)
    name = name or getattr(function, "__qualname__", None) or repr(function)
    n = arrays[0].shape[0]
    if n == 0:
        return CrosscheckReport(name, query, repr(shape), 0, 0, 0, [], None, tolerance, sign,
                                False)
    got = _answers(function, query, arrays, sign)
    expected = _expected(query, shape, arrays)
    error, wrong, ignored = _errors(query, shape, arrays, got, expected, tolerance)
    order = np.flatnonzero(wrong)
    order = order[np.argsort(-error[order], kind="stable")][:worst]
    worst_cases = [_case(kind, arrays, i, got, expected, error) for i in order]
    minimal, flaky = None, False
    if shrink and wrong.any():
        minimal, flaky = _minimal(function, query, shape, kind, arrays, wrong, strategy,
                                  tolerance, sign)
    return CrosscheckReport(name, query, repr(shape), n, int(wrong.sum()), int(ignored.sum()),
                            worst_cases, minimal, tolerance, sign, flaky)


def _compare_one(function, query, shape, kind, value, tolerance, sign):
    arrays = _stack(kind, [value])
    got = _answers(function, query, arrays, sign)
    expected = _expected(query, shape, arrays)
    error, wrong, _ = _errors(query, shape, arrays, got, expected, tolerance)
    return arrays, got, expected, error, bool(wrong[0])


def _minimal(function, query, shape, kind, arrays, wrong, strategy, tolerance, sign):  # noqa: PLR0913
    failing = [_row(kind, arrays, i) for i in np.flatnonzero(wrong)]
    failing.sort(key=_simplicity)
    flaky = False
    try:
        from hypothesis import strategies as st
    except ImportError:
        value = failing[0]
    else:
        if strategy is None:
            try:
                strategy = _hard_inputs(shape, kind)
            except ValueError:
                strategy = None
        # hypothesis shrinks towards the shortest choice sequence, so the failing inputs with
        # their coordinates simplified come first and the strategy of hard inputs second
        candidates = _near_failing(kind, failing)
        if strategy is not None:
            candidates = st.one_of(candidates, strategy)

        def fails(value):
            # shrink towards disagreements only: an input the function raises on is not one
            try:
                return _compare_one(function, query, shape, kind, value, tolerance, sign)[-1]
            except Exception:
                return False

        value, flaky = _shrink(fails, candidates)
        if value is None:
            value = failing[0]
    arrays, got, expected, error, _ = _compare_one(function, query, shape, kind, value,
                                                   tolerance, sign)
    return _case(kind, arrays, 0, got, expected, error), flaky


# ---------------------------------------------------------------------------------------
# peers


def _trimesh(mesh):
    import trimesh

    return trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)


def _trimesh_signed_distance(mesh):
    import trimesh

    peer = _trimesh(mesh)
    return lambda points: trimesh.proximity.signed_distance(peer, points)


def _trimesh_ray(mesh):
    peer = _trimesh(mesh)

    def first_hit(starts, ends):
        d = ends - starts
        length = np.linalg.norm(d, axis=1)
        t = np.full(len(starts), np.inf)
        moving = np.flatnonzero(length > 0)
        if moving.size:
            locations, rays, _ = peer.ray.intersects_location(
                starts[moving], d[moving] / length[moving, None], multiple_hits=True)
            locations = np.asarray(locations, dtype=np.float64).reshape(-1, 3)  # (0,) on no hit
            rays = np.asarray(rays, dtype=np.intp)
            along = np.linalg.norm(locations - starts[moving][rays], axis=1) / length[moving][rays]
            first = np.full(moving.size, np.inf)
            np.minimum.at(first, rays, along)
            t[moving] = np.where(first <= 1, first, np.inf)
        return t

    return first_hit


def _open3d_scene(mesh):
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(mesh.vertices.astype(np.float32)),
                        o3d.core.Tensor(mesh.faces.astype(np.uint32)))
    return o3d, scene


def _open3d(mesh, what):
    o3d, scene = _open3d_scene(mesh)

    def points(p):
        return o3d.core.Tensor(np.asarray(p, dtype=np.float32))

    if what == "occupancy":
        return lambda p: scene.compute_occupancy(points(p)).numpy() > 0.5
    if what == "signed_distance":
        return lambda p: scene.compute_signed_distance(points(p)).numpy().astype(np.float64)

    def cast_rays(starts, ends):
        # the direction is the segment itself, so t_hit is the segment parameter
        rays = np.hstack([starts, ends - starts]).astype(np.float32)
        t = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy().astype(np.float64)
        return np.where(t <= 1, t, np.inf)

    return cast_rays


def _fcl_distance(mesh):
    import fcl

    model = fcl.BVHModel()
    model.beginModel(mesh.vertices.shape[0], mesh.faces.shape[0])
    model.addSubModel(mesh.vertices, mesh.faces)
    model.endModel()
    body = fcl.CollisionObject(model, fcl.Transform())

    def distance(points):
        out = np.empty(len(points))
        for i, p in enumerate(points):
            probe = fcl.CollisionObject(fcl.Sphere(0.0), fcl.Transform(p))
            out[i] = fcl.distance(body, probe, fcl.DistanceRequest(), fcl.DistanceResult())
        return np.maximum(out, 0.0)

    return distance


# peer name -> (module it needs, query, sign, builder(mesh) -> function)
PEERS = {
    "trimesh.contains": ("trimesh", "contains", 1, lambda m: _trimesh(m).contains),
    "trimesh.signed_distance": ("trimesh", "signed_distance", -1, _trimesh_signed_distance),
    "trimesh.ray": ("trimesh", "first_hit", 1, _trimesh_ray),
    "open3d.occupancy": ("open3d", "contains", 1, lambda m: _open3d(m, "occupancy")),
    "open3d.signed_distance": ("open3d", "signed_distance", 1,
                               lambda m: _open3d(m, "signed_distance")),
    "open3d.cast_rays": ("open3d", "first_hit", 1, lambda m: _open3d(m, "cast_rays")),
    "fcl.distance": ("fcl", "distance", 1, _fcl_distance),
    "geom.contains": ("geom", "contains", 1, lambda m: m.contains),
    "geom.signed_distance": ("geom", "signed_distance", 1, lambda m: m.signed_distance),
    "geom.closest_point": ("geom", "closest_point", 1, lambda m: m.closest_point),
    "geom.intersect_segments": ("geom", "first_hit", 1, lambda m: m.intersect_segments),
}


def peer(name, mesh):
    """``(function, query, sign)`` of a peer library's query on ``mesh``.

    Parameters
    ----------
    name : str
        One of :data:`PEERS`: ``trimesh.contains``, ``trimesh.signed_distance``,
        ``trimesh.ray``, ``open3d.occupancy``, ``open3d.signed_distance``,
        ``open3d.cast_rays``, ``fcl.distance``, or ``geom.<query>``.
    mesh : geom.TriangleMesh

    Raises
    ------
    ValueError
        An unknown name.
    ImportError
        The peer's library is not installed.

    Examples
    --------
    trimesh's containment test on a cube, checked against the exact answer:

    >>> import numpy as np, trimesh, geom
    >>> from geom.testing import crosscheck, peer
    >>> cube = trimesh.creation.box()
    >>> mesh = geom.TriangleMesh(cube.vertices, cube.faces)
    >>> function, query, sign = peer("trimesh.contains", mesh)
    >>> points = np.array([[0.1, 0.2, 0.3], [0.9, 0, 0]])
    >>> crosscheck(function, query, mesh, points, sign=sign).ok
    True
    """
    if name not in PEERS:
        raise ValueError(f"name must be one of {sorted(PEERS)}, got {name!r}")
    module, query, sign, build = PEERS[name]
    __import__(module)
    return build(mesh), query, sign
