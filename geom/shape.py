"""The ``Shape`` protocol: the same queries for every kind of object.

Subclasses implement the underscore methods on validated input: ``points`` is
a C-contiguous ``(n, 3)`` float64 array with ``n >= 1`` (the public methods
validate, answer empty batches themselves and drop the batch axis for a single
``(3,)`` point). A subclass implements ``_signed_distance`` or ``_contains``
(or both), ``_closest_point``, ``_normal``, ``_intersect_segments`` and
``bounds``; the defaults below derive the rest.

Shapes hold only plain attributes (NumPy arrays and numbers), so they pickle
cheaply and exactly: built trees travel with them and nothing is rebuilt.
"""

import numpy as np
from numpy.typing import ArrayLike

from ._array import as_points, as_segments, unbatch
from ._notice import compile_notice
from .results import ClosestPoints, SegmentCrossings, SegmentHits

__all__ = ["Shape"]


def _as_rays(origins, directions):
    """Validated ``(n, 3)`` origins and directions (one of them may be a single row), and
    whether both were single rows; a zero direction raises ValueError."""
    o, d, single = as_segments(origins, directions, names=("origins", "directions"))
    zero = ~np.any(d != 0.0, axis=1)
    if zero.any():
        raise ValueError(f"directions must be nonzero, row {int(np.argmax(zero))} is zero")
    return o, d, single


def _slab_exit(origins, unit, box):
    """``(n,)`` distance along each unit ray at which it leaves the box for good: 0 when it
    never enters it, inf when the box does not bound it."""
    lower, upper = np.asarray(box, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        exit_ = np.where(unit > 0, (upper - origins) / unit,
                         np.where(unit < 0, (lower - origins) / unit, np.inf))
        # the far-side bound is infinite, or the ray is parallel inside the slab: inf above;
        # parallel outside the slab: never inside the box
        outside = (unit == 0) & ((origins < lower) | (origins > upper))
    exit_ = np.where(np.isnan(exit_), np.inf, exit_)
    reach = exit_.min(axis=1)
    return np.where(outside.any(axis=1), 0.0, np.maximum(reach, 0.0))


def _freeze(value):
    """``value`` with every array in it (itself, or the items of a tuple or list) read-only."""
    if isinstance(value, np.ndarray):
        value.flags.writeable = False
    elif isinstance(value, (tuple, list)):
        for item in value:
            _freeze(item)
    return value


class Shape:
    """Base class of every geometric object.

    Attributes
    ----------
    distance_is_exact : bool
        True when ``signed_distance`` is the exact Euclidean distance to the
        surface (to rounding). Where it is False the class documents what the
        value bounds; the sign stays exact wherever it can.
    has_distance_hessian : bool
        True when :meth:`signed_distance_hessian` is available (a closed form or,
        for level sets, differences of the grid).

    Examples
    --------
    Every shape answers the same queries, on batches or on one point:

    >>> import numpy as np, geom
    >>> shapes = [geom.Sphere([0, 0, 0], 1.0), geom.Box([0, 0, 0], [1, 1, 1]),
    ...           geom.Capsule([0, 0, -1], [0, 0, 1], 0.5)]
    >>> [bool(shape.contains([0, 0, 0.9])) for shape in shapes]
    [True, True, True]
    >>> np.round([shape.signed_distance([0, 0, 3.0]) for shape in shapes], 6)
    array([2. , 2. , 1.5])
    """

    distance_is_exact = True
    has_distance_hessian = False

    # ---- public API -----------------------------------------------------------------

    def contains(self, points: ArrayLike) -> np.ndarray:
        """Whether points lie strictly inside the solid.

        Parameters
        ----------
        points : array_like, (n, 3) or (3,) float64

        Returns
        -------
        (n,) bool (a bool scalar for one point)

        Examples
        --------
        >>> import geom
        >>> geom.Sphere([0, 0, 0], 1.0).contains([[0, 0, 0.5], [0, 0, 1], [0, 0, 2]])
        array([ True, False, False])
        """
        p, single = as_points(points)
        if p.shape[0] == 0:
            return np.zeros(0, dtype=bool)
        with compile_notice(f"{type(self).__name__}.contains"):
            return unbatch(np.asarray(self._contains(p), dtype=bool), single)

    def signed_distance(self, points: ArrayLike) -> np.ndarray:
        """Euclidean distance to the surface, negative inside.

        Parameters
        ----------
        points : array_like, (n, 3) or (3,) float64

        Returns
        -------
        (n,) float64 (a float for one point)

        Examples
        --------
        >>> import geom
        >>> geom.Sphere([0, 0, 0], 1.0).signed_distance([[0, 0, 0.25], [0, 0, 3]])
        array([-0.75,  2.  ])
        """
        p, single = as_points(points)
        if p.shape[0] == 0:
            return np.zeros(0)
        with compile_notice(f"{type(self).__name__}.signed_distance"):
            return unbatch(np.asarray(self._signed_distance(p), dtype=np.float64), single)

    def closest_point(self, points: ArrayLike) -> ClosestPoints:
        """Closest point on the surface.

        Parameters
        ----------
        points : array_like, (n, 3) or (3,) float64

        Returns
        -------
        ClosestPoints
            ``point (n, 3) float64``, unsigned ``distance (n,) float64``,
            ``index (n,) intp`` (triangle or cell, -1 where it means nothing).

        Examples
        --------
        >>> import geom
        >>> result = geom.Box([0, 0, 0], [1, 1, 1]).closest_point([[0.5, 0.5, 3.0]])
        >>> result.point, result.distance
        (array([[0.5, 0.5, 1. ]]), array([2.]))
        """
        p, single = as_points(points)
        if p.shape[0] == 0:
            return ClosestPoints(np.zeros((0, 3)), np.zeros(0), np.zeros(0, dtype=np.intp))
        with compile_notice(f"{type(self).__name__}.closest_point"):
            return unbatch(self._closest_point(p), single)

    def normal(self, points: ArrayLike) -> np.ndarray:
        """Unit outward normal: the gradient of the signed distance.

        On the surface it is the surface normal (the pseudonormal at mesh edges
        and vertices). Never NaN: where the gradient is undefined (a sphere's
        centre, a box's centre) the class documents a deterministic choice.

        Parameters
        ----------
        points : array_like, (n, 3) or (3,) float64

        Returns
        -------
        (n, 3) float64

        Examples
        --------
        >>> import geom
        >>> geom.Sphere([0, 0, 0], 2.0).normal([[0, 0, 1], [3, 0, 0]])
        array([[0., 0., 1.],
               [1., 0., 0.]])
        """
        p, single = as_points(points)
        if p.shape[0] == 0:
            return np.zeros((0, 3))
        with compile_notice(f"{type(self).__name__}.normal"):
            return unbatch(np.asarray(self._normal(p), dtype=np.float64), single)

    def intersect_segments(self, starts: ArrayLike, ends: ArrayLike) -> SegmentHits:
        """First crossing of the surface going from each start to its end.

        The surface is closed (faces include their edges and vertices): a segment
        through an edge or vertex, one that touches a corner, and one that starts
        on the surface (t = 0) all hit; a segment lying in a flat face's plane
        does not hit that face.

        Parameters
        ----------
        starts, ends : array_like, (n, 3) or (3,) float64
            One of them may be a single point, broadcast against the other.

        Returns
        -------
        SegmentHits
            ``hit (n,) bool``, ``t (n,) float64`` in [0, 1] or inf,
            ``point (n, 3)``, ``normal (n, 3)`` (NaN on a miss),
            ``index (n,) intp`` (-1 on a miss or where it means nothing).

        Examples
        --------
        >>> import geom
        >>> hits = geom.Sphere([0, 0, 0], 1.0).intersect_segments(
        ...     [[-3, 0, 0], [-3, 2, 0]], [[3, 0, 0], [3, 2, 0]])
        >>> hits.hit, hits.t, hits.point[0]
        (array([ True, False]), array([0.33333333,        inf]), array([-1.,  0.,  0.]))
        """
        s, e, single = as_segments(starts, ends)
        if s.shape[0] == 0:
            return SegmentHits.misses(0)
        with compile_notice(f"{type(self).__name__}.intersect_segments"):
            return unbatch(self._intersect_segments(s, e), single)

    def signed_distance_hessian(self, points: ArrayLike) -> np.ndarray:
        """Hessian of the signed distance: the derivative of :meth:`normal`.

        Only for shapes with ``has_distance_hessian`` (the primitives, triangle
        meshes, level sets); the others raise ``NotImplementedError``.

        Parameters
        ----------
        points : array_like, (n, 3) or (3,) float64

        Returns
        -------
        (n, 3, 3) float64 (a (3, 3) array for one point)
            Symmetric; ``H u = 0`` along the normal ``u`` where the distance is
            exact. Where the Hessian does not exist (on a feature the distance
            is measured to, such as a sphere's centre or a mesh edge, and on the
            kinks between feature regions) the class's documented value, never NaN.

        Examples
        --------
        A sphere's distance curves by ``1/r`` across the normal:

        >>> import geom
        >>> geom.Sphere([0, 0, 0], 1.0).signed_distance_hessian([0, 0, 2.0])
        array([[0.5, 0. , 0. ],
               [0. , 0.5, 0. ],
               [0. , 0. , 0. ]])
        """
        if not self.has_distance_hessian:
            raise NotImplementedError(
                f"{type(self).__name__} has no Hessian of its signed distance")
        p, single = as_points(points)
        if p.shape[0] == 0:
            return np.zeros((0, 3, 3))
        return unbatch(np.asarray(self._signed_distance_hessian(p), dtype=np.float64), single)

    def intersect_rays(self, origins: ArrayLike, directions: ArrayLike,
                       max_distance: ArrayLike = np.inf) -> SegmentHits:
        """First crossing of the surface along each ray, ``t`` a distance along the ray.

        The ray from ``origin`` along ``unit(direction)`` up to ``max_distance`` is the
        segment ``origin -> origin + unit(direction) * L`` with ``L = max_distance``, or for
        an infinite ``max_distance`` a length past which the ray cannot meet the surface
        (it has left :meth:`bounds` for good; rounded up to a power of two). The answer is
        :meth:`intersect_segments` on that segment with ``t`` scaled to a distance
        (``t * L``), so every rule of ``intersect_segments`` holds: edges and vertices hit,
        a ray in a face's plane does not hit that face, an origin on the surface hits at 0.
        The convention of Open3D's ``RaycastingScene.cast_rays`` (``t_hit`` a distance for
        unit directions) and trimesh's ``intersects_location``.

        Parameters
        ----------
        origins : array_like, (n, 3) or (3,) float64
        directions : array_like, (n, 3) or (3,) float64
            Nonzero; only their direction matters. One of ``origins`` and ``directions`` may
            be a single row, broadcast against the other.
        max_distance : float or array_like (n,) float64
            Non-negative, ``inf`` allowed (the default): hits farther away are misses.

        Returns
        -------
        SegmentHits
            ``hit (n,) bool``, ``t (n,) float64`` the distance from the origin (``inf`` on a
            miss), ``point (n, 3)``, ``normal (n, 3)`` (NaN on a miss), ``index (n,) intp``.

        Raises
        ------
        ValueError
            A zero or non-finite direction, a NaN or negative ``max_distance``, or arrays of
            wrong shapes.

        Examples
        --------
        >>> import geom
        >>> hits = geom.Sphere([0, 0, 0], 1.0).intersect_rays([[-5, 0, 0]], [[2, 0, 0]])
        >>> round(float(hits.t[0]), 12), hits.point[0].tolist()
        (4.0, [-1.0, 0.0, 0.0])
        """
        o, d, single = _as_rays(origins, directions)
        n = o.shape[0]
        limit = np.asarray(max_distance, dtype=np.float64)
        if limit.ndim > 1 or (limit.ndim == 1 and limit.shape[0] != n):
            raise ValueError(f"max_distance must be a scalar or have shape ({n},), got shape "
                             f"{limit.shape}")
        if np.any(np.isnan(limit)) or np.any(limit < 0):
            raise ValueError("max_distance must be non-negative (inf allowed), got NaN or < 0")
        if n == 0:
            return SegmentHits.misses(0)
        norm = np.sqrt(np.einsum("ij,ij->i", d, d))
        unit = d / norm[:, None]
        # a finite max_distance is the segment's length itself, so that the answer is that of
        # intersect_segments on exactly that segment; else a length past every hit
        limit = np.broadcast_to(limit, (n,))
        length = limit.copy()
        unbounded = np.isinf(limit)
        if unbounded.any():
            length[unbounded] = self._ray_reach(o[unbounded], unit[unbounded])
        ends = o + unit * length[:, None]
        with compile_notice(f"{type(self).__name__}.intersect_rays"):
            hits = self._intersect_segments(o, ends)
        t = np.where(hits.hit, hits.t * length, np.inf)
        return unbatch(SegmentHits(hits.hit, t, hits.point, hits.normal, hits.index), single)

    def segment_crossings(self, starts: ArrayLike, ends: ArrayLike) -> SegmentCrossings:
        """Every crossing of every segment with the surface, in order along the segment.

        A crossing is a passage of the segment between the outside and the inside of the
        solid. Exact for triangle meshes and heightfields in the sense of
        :meth:`intersect_segments` (the decisions are exact; ``t`` is rounded): a passage
        through an edge or a vertex counts once, and on a closed surface entries and exits
        alternate. Ties (a segment through a shared edge or vertex, lying in a face's plane,
        starting or ending on the surface) are broken by the symbolic perturbation of
        ``contains`` (Simulation of Simplicity): a segment that only touches the surface
        crosses it twice at the same ``t`` (in, then out) or not at all, and a segment that
        starts on the surface either enters there (a crossing at ``t = 0``) or starts inside;
        ``inside_length`` is the same either way. A zero-length segment crosses nothing.

        Parameters
        ----------
        starts, ends : array_like, (n, 3) or (3,) float64
            One of them may be a single point, broadcast against the other. A single
            segment gives ``n = 1`` (the result keeps its batch axis).

        Returns
        -------
        SegmentCrossings
            ``offsets (n + 1,) intp``: the crossings of segment ``i`` are rows
            ``offsets[i]:offsets[i + 1]`` of ``t (m,) float64`` (non-decreasing in [0, 1]),
            ``point (m, 3)``, ``normal (m, 3)`` (unit, outward), ``index (m,) intp`` (face
            or cell, -1 where it means nothing) and ``entering (m,) bool``; and
            ``inside_length (n,) float64``, the length of each segment inside the solid.

        Notes
        -----
        Triangle meshes: every face a segment's box search cannot rule out is tested with
        the symbolic crossing of ``contains``; ``entering`` is exact. On an open mesh
        entries and exits need not alternate, and ``inside_length`` measures where
        ``contains`` (winding number >= 1/2) holds, which also changes across holes, away
        from every face: approximate, from 8 samples on each piece between crossings and
        bisection between samples that disagree. Primitives (all convex): the
        entry and exit of the interior come from :meth:`intersect_segments` from both ends
        (exact up to its rounding; a segment that only touches or slides along the surface
        does not cross it). Heightfields: the crossings of the closed triangle mesh of the
        surface, its vertical walls and a bottom below every segment (``index`` -1 on the
        walls; that mesh and its tree are built on each call). Other shapes (implicit
        functions, level sets, their combinations): repeated first crossings, each search
        starting ``2**-30`` of the segment past the previous crossing, so two crossings
        closer than that can be missed and a tangent touch may count as a crossing:
        approximate, like their :meth:`intersect_segments`.

        Examples
        --------
        >>> import geom
        >>> c = geom.Sphere([0, 0, 0], 1.0).segment_crossings([[-2, 0, 0]], [[2, 0, 0]])
        >>> c.offsets.tolist(), c.t.tolist(), c.entering.tolist(), c.inside_length.tolist()
        ([0, 2], [0.25, 0.75], [True, False], [2.0])
        """
        s, e, _ = as_segments(starts, ends)
        if s.shape[0] == 0:
            return SegmentCrossings.empty(0)
        with compile_notice(f"{type(self).__name__}.segment_crossings"):
            return self._segment_crossings(s, e)

    def _segment_crossings(self, starts, ends, step=2.0**-30, max_rounds=10_000):
        # Approximate default (see segment_crossings' Notes): first crossings, repeated from
        # just past the previous one; entering where the segment runs against the normal.
        from ._crossings import assemble

        n = starts.shape[0]
        d = ends - starts
        found = []
        active = np.flatnonzero(np.any(d != 0.0, axis=1))
        t_from = np.zeros(n)
        for _ in range(max_rounds):
            if active.size == 0:
                break
            begin = starts[active] + t_from[active, None] * d[active]
            hits = self._intersect_segments(np.ascontiguousarray(begin), ends[active])
            rows = active[hits.hit]
            t = t_from[rows] + hits.t[hits.hit] * (1.0 - t_from[rows])
            normal = hits.normal[hits.hit]
            entering = np.einsum("ij,ij->i", normal, d[rows]) < 0.0
            found.append((rows, t, normal, hits.index[hits.hit], entering))
            t_from[rows] = t + step
            active = rows[t_from[rows] < 1.0]
        if found:
            segment, t, normal, index, entering = (np.concatenate(a) for a in zip(*found,
                                                                                 strict=True))
        else:
            segment, t, normal, index, entering = (np.zeros(0, np.intp), np.zeros(0),
                                                   np.zeros((0, 3)), np.zeros(0, np.intp),
                                                   np.zeros(0, bool))
        return assemble(starts, ends, segment, np.minimum(t, 1.0), normal, index, entering,
                        shape=self)

    def _reach_bounds(self):
        """A box, ``(2, 3)``, holding the whole surface (may be infinite); default
        :meth:`bounds`."""
        return self.bounds()

    def _ray_reach(self, origins, unit):
        """``(n,)`` float64: a distance along each unit ray past which it meets no surface.

        The ray leaves the box of :meth:`_reach_bounds` for good at the smallest exit
        distance of the three slabs (Kay & Kajiya 1986); where that box does not bound the
        ray (infinite sides), :meth:`bounds`; where neither does, a distance beyond every
        finite bound and origin (subclasses with unbounded surfaces override this).
        Lengthened by ``2**-20`` relative (and the same fraction of the scale; every hit
        lies inside the box, so the segment's end lies past it despite rounding), then
        rounded up to a power of two.
        """
        reach = _slab_exit(origins, unit, self._reach_bounds())
        open_ = ~np.isfinite(reach)
        if open_.any():
            reach[open_] = _slab_exit(origins[open_], unit[open_], self.bounds())
        box = np.asarray(self.bounds(), dtype=np.float64)
        finite = box[np.isfinite(box)]
        scale = max(float(np.abs(finite).max()) if finite.size else 0.0,
                    float(np.abs(origins).max()))
        open_ = ~np.isfinite(reach)
        if open_.any():
            reach[open_] = 4.0 * scale + 1.0
        reach = reach * (1.0 + 2.0**-20) + 2.0**-20 * (scale + 1.0)
        # rounded up to a power of two: the segment's direction is then the unit vector
        # scaled exactly, and t * length is exact
        return np.exp2(np.ceil(np.log2(reach)))

    def bounds(self) -> np.ndarray:
        """Axis-aligned bounds, ``(2, 3)`` float64: lower and upper corner (may be inf).

        Examples
        --------
        >>> import geom
        >>> geom.Sphere([1, 0, 0], 0.5).bounds()
        array([[ 0.5, -0.5, -0.5],
               [ 1.5,  0.5,  0.5]])
        """
        raise NotImplementedError

    def posed(self, rotation=None, translation=None):
        """This shape moved by a rigid motion: ``world = rotation @ local + translation``.

        O(1): the result (a :class:`geom.Posed`) shares every array and tree with this
        shape. Its queries map points and segments into this shape's frame and the results
        back; decisions are exact for the query as mapped into this frame in float64.

        Parameters
        ----------
        rotation : (3, 3) or (4, 4) array_like of float, optional
            A proper rotation (orthonormal to 1e-9, determinant +1; default identity), or
            one 4x4 rigid matrix ``[[R, T], [0, 0, 0, 1]]`` in place of both arguments.
        translation : (3,) array_like of float, optional
            Finite; default zero.

        Returns
        -------
        geom.Posed

        Examples
        --------
        >>> import geom
        >>> moved = geom.Box([0, 0, 0], [1, 1, 1]).posed(translation=[5, 0, 0])
        >>> moved.contains([[5.5, 0, 0], [0, 0, 0]])
        array([ True, False])
        """
        from .posed import Posed

        return Posed(self, rotation, translation)

    # ---- defaults derived from the protocol ---------------------------------------

    def _contains(self, points):
        # Exact wherever the signed distance's sign is exact.
        return self._signed_distance(points) < 0.0

    def _signed_distance(self, points):
        distance = self._closest_point(points).distance
        return np.where(self._contains(points), -distance, distance)

    def _closest_point(self, points):
        raise NotImplementedError

    def _normal(self, points):
        raise NotImplementedError

    def _intersect_segments(self, starts, ends):
        raise NotImplementedError

    def _signed_distance_hessian(self, points):
        raise NotImplementedError

    def __setattr__(self, name, value):
        # Shapes are immutable (docs/contracts.md): every array a shape keeps is read-only, so that
        # writing into one raises NumPy's error instead of leaving stale trees. Constructors
        # pass arrays that may share memory with the caller's through ``_array.frozen`` (a
        # copy); what the shape made itself (trees, normals, lazily built data) is frozen
        # here, in place.
        object.__setattr__(self, name, _freeze(value))

    def __setstate__(self, state):
        # unpickled arrays come back writable: freeze them again
        for name, value in state.items():
            setattr(self, name, value)

    def __repr__(self):
        return f"{type(self).__name__}(bounds={self.bounds().tolist()})"
