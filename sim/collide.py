"""Colliders: keep particles out of ``geom`` shapes, with restitution and friction.

After the integrator has moved the particles from ``x0`` to ``x1``, each path
``x0 -> x1`` is tested against every collider with one batched
``shape.intersect_segments`` call. A particle whose first crossing enters a
shape (the path points against the outward normal there) is

1. put back at the crossing, outside the surface by the collider's margin
   (with margin 0: nudged off the surface along the normal by a few ulps of its
   coordinates, more if needed, until ``signed_distance > 0``);
2. given the collision response of Bridson, Fedkiw & Anderson 2002 ("Robust
   treatment of collisions, contact and friction for cloth animation",
   section 7.2): the normal velocity ``v_n < 0`` becomes ``-e v_n`` and the
   tangential velocity is reduced by Coulomb friction,
   ``v_t <- max(0, 1 - mu (1 + e) |v_n| / |v_t|) v_t``;
3. moved on for the rest of the step: the remaining displacement
   ``(1 - t) (x1 - x0)`` gets the same response (its normal part reflected
   with restitution, its tangential part reduced by friction), so a particle in
   contact slides as Coulomb's law says instead of sticking where it touched.

The remaining paths are tested again (they may hit another part of the surface
or another collider), a bounded number of times (:data:`MAX_BOUNCES`); a
particle still colliding after that stays at its last contact point (outside).
Particles that start a step inside a shape are first pushed out along the
normal (to the margin), and their step's displacement and velocity get the
collision response there.

Guarantee: after ``sim.step`` no free particle is inside any collider
(``contains`` is False). It rests on the shapes' contract that a segment
entering a solid always hits its surface (exact for meshes, heightfields and
the primitives, whose documented rule is that a segment whose ends differ in
being inside always hits), and ``Collider(verify=True)`` (the default for
shapes without exact distances: implicits, level sets) adds a final
``contains`` pass that projects any particle found inside back out. Limits, stated honestly:
overlapping colliders (pushing a particle out of one can push it into another;
the final pass retries once), and pinned particles, which are never moved even
if they sit inside a shape.

Cost: one batched ``intersect_segments`` per collider over all particles,
then queries over the particles that hit only (their placement check, their
remaining paths), plus one ``contains`` per collider with ``verify``. A state
made by ``step`` remembers it was checked against its colliders, so the
"starts inside" test runs only for states made by hand.

Notes
-----
The margin is a placement distance, not an offset surface: a particle
resting at the margin that then drifts closer without crossing the surface
is left alone.
"""

import numpy as np

from geom._array import as_finite_scalar, as_nonnegative
from geom.shape import Shape

__all__ = ["Collider", "resolve_collisions", "avoid", "MAX_BOUNCES"]

MAX_BOUNCES = 4
"""Crossings resolved per particle and step before it is stopped at its last contact."""

_NUDGE_ULPS = 4.0
_NUDGE_GROWTH = 16.0
_NUDGE_ROUNDS = 8


class Collider:
    """A shape that particles bounce off.

    Parameters
    ----------
    shape : geom.Shape
        Any closed ``geom`` shape (primitives, meshes, heightfields, implicits).
    restitution : float
        e in [0, 1]: the fraction of the normal speed kept (0 = no bounce).
    friction : float
        Coulomb friction coefficient mu >= 0.
    margin : float
        Distance >= 0 outside the surface at which colliding particles are put.
    verify : bool or None, keyword-only
        Also test every particle's final position with ``contains`` after the
        step and project any found inside back out (along the normal from the
        closest point); it costs one ``contains`` call over all particles per
        step. The paths' crossings already guarantee the result for shapes
        whose ``intersect_segments`` honours the contract "a segment that
        enters the solid always hits" (meshes, heightfields, primitives, all
        property-tested here without it), so the default ``None`` means
        ``not shape.distance_is_exact``: on for implicit functions and level
        sets (whose crossing search samples and may step over a thin
        feature), off otherwise.
    """

    def __init__(self, shape, restitution=0.0, friction=0.0, margin=0.0, *, verify=None):
        if not isinstance(shape, Shape):
            raise ValueError(f"shape must be a geom.Shape, got {shape!r}")
        restitution = as_finite_scalar(restitution, "restitution")
        if not 0.0 <= restitution <= 1.0:
            raise ValueError(f"restitution must lie in [0, 1], got {restitution}")
        self.shape = shape
        self.restitution = restitution
        self.friction = as_nonnegative(friction, "friction")
        self.margin = as_nonnegative(margin, "margin")
        if verify is None:
            verify = not getattr(shape, "distance_is_exact", True)
        self.verify = bool(verify)

    def __repr__(self):
        return (f"Collider({self.shape!r}, restitution={self.restitution}, "
                f"friction={self.friction}, margin={self.margin})")


def _respond(vectors, normals, restitution, friction):
    """Collision response of ``vectors (k, 3)`` against unit ``normals (k, 3)``.

    Only vectors pointing into the surface (``v . n < 0``) change: normal part
    reflected with restitution, tangential part reduced by Coulomb friction
    (Bridson, Fedkiw & Anderson 2002, section 7.2).
    """
    normal_part = np.sum(vectors * normals, axis=1)
    tangential = vectors - normal_part[:, None] * normals
    speed = np.sqrt(np.sum(tangential * tangential, axis=1))
    impulse = (1.0 + restitution) * np.maximum(-normal_part, 0.0)
    safe = np.where(speed > 0, speed, 1.0)
    keep = np.where(speed > 0, np.maximum(0.0, 1.0 - friction * impulse / safe), 0.0)
    response = tangential * keep[:, None] - (restitution * normal_part)[:, None] * normals
    return np.where((normal_part < 0)[:, None], response, vectors)


def _place_outside(shape, points, normals, margin):
    """Points ``(k, 3)`` moved along ``normals`` to ``margin`` outside the surface.

    Starts with an offset of ``margin`` plus a few ulps of the coordinates and
    grows the extra offset until ``signed_distance > 0`` (strictly outside, not
    on the surface); as a last resort projects from the closest surface point.
    """
    if points.shape[0] == 0:
        return points.copy()
    scale = np.maximum(np.max(np.abs(points), axis=1), 1.0)
    extra = _NUDGE_ULPS * np.spacing(scale)
    placed = points + normals * (margin + extra)[:, None]
    bad = ~(shape.signed_distance(placed) > 0)
    for _ in range(_NUDGE_ROUNDS):
        if not bad.any():
            return placed
        extra[bad] *= _NUDGE_GROWTH
        placed[bad] = points[bad] + normals[bad] * (margin + extra[bad])[:, None]
        bad[bad] = ~(shape.signed_distance(placed[bad]) > 0)
    if bad.any():  # last resort: from the closest point along the normal there
        surface = shape.closest_point(placed[bad]).point
        direction = shape.normal(surface)
        step = margin + 1e-9 * scale[bad]
        for _ in range(_NUDGE_ROUNDS):
            candidate = surface + direction * step[:, None]
            outside = shape.signed_distance(candidate) > 0
            fixed = np.flatnonzero(bad)
            placed[fixed[outside]] = candidate[outside]
            if outside.all():
                break
            surface, direction, step = surface[~outside], direction[~outside], step[~outside] * 16
            bad[fixed[outside]] = False
    return placed


def _clean_normals(shape, points, normals):
    """Replace non-finite hit normals (should not happen) by the shape's normal."""
    broken = ~np.all(np.isfinite(normals), axis=1)
    if broken.any():
        normals = normals.copy()
        normals[broken] = shape.normal(points[broken])
    return normals


def _push_out(collider, points):
    """``(placed, normals)`` for points inside ``collider``: projected out along the normal."""
    shape = collider.shape
    surface = shape.closest_point(points).point
    normals = shape.normal(points)
    return _place_outside(shape, surface, normals, collider.margin), normals


def _nearest_hits(colliders, begins, ends):
    """The nearest crossing of each path over all colliders.

    Returns
    -------
    rows : (k,) intp
        Paths that hit something.
    t : (k,) float64, point : (k, 3), normal : (k, 3), which : (k,) intp
        The crossing's parameter, point, outward normal and collider index.
    """
    all_hits = [c.shape.intersect_segments(begins, ends) for c in colliders]
    if len(all_hits) == 1:
        hits = all_hits[0]
        rows = np.flatnonzero(hits.hit)
        return (rows, hits.t[rows], hits.point[rows], hits.normal[rows],
                np.zeros(rows.size, dtype=np.intp))
    ts = np.stack([np.where(h.hit, h.t, np.inf) for h in all_hits])
    nearest = np.argmin(ts, axis=0)
    rows = np.flatnonzero(np.isfinite(ts[nearest, np.arange(ts.shape[1])]))
    which = nearest[rows]
    t = ts[which, rows]
    point = np.empty((rows.size, 3))
    normal = np.empty((rows.size, 3))
    for ci, hits in enumerate(all_hits):
        mine = which == ci
        point[mine] = hits.point[rows[mine]]
        normal[mine] = hits.normal[rows[mine]]
    return rows, t, point, normal, which


def resolve_collisions(colliders, x0, x1, v1, free, known_clear=False):
    """Resolve the paths ``x0 -> x1`` against ``colliders``; return new ``(x, v)``.

    Parameters
    ----------
    colliders : tuple of Collider
    x0 : (n, 3) float64
        Positions at the start of the step (not modified).
    x1, v1 : (n, 3) float64
        Positions and velocities at the end of the step; these arrays are
        updated in place and returned (the stepper passes fresh arrays).
    free : (n,) bool
        False for pinned particles (never moved).
    known_clear : bool
        True when ``x0`` is known to be outside every collider (it came from a
        step with the same colliders), which skips the "starts inside" test.

    Returns
    -------
    x, v : (n, 3) float64
    """
    x, v = x1, v1
    starts = x0
    # Particles that start inside: push them out, their step gets the response there.
    if not known_clear:
        for c in colliders:
            inside = c.shape.contains(starts) & free
            if inside.any():
                index = np.flatnonzero(inside)
                if starts is x0:
                    starts = x0.copy()
                placed, normals = _push_out(c, starts[index])
                displacement = _respond(x[index] - starts[index], normals, c.restitution,
                                        c.friction)
                x[index] = placed + displacement
                starts[index] = placed
                v[index] = _respond(v[index], normals, c.restitution, c.friction)
    # Follow each path through up to MAX_BOUNCES crossings. The first query runs over
    # every particle; later ones only over the particles that hit something.
    active = None  # all particles
    begins, ends = starts, x
    for _ in range(MAX_BOUNCES):
        rows, t, point, normal, which = _nearest_hits(colliders, begins, ends)
        if active is None:
            keep = free[rows]
            rows, t, point, normal, which = rows[keep], t[keep], point[keep], normal[keep], \
                which[keep]
            active = rows
        else:
            x[active] = ends  # paths without a further hit end where they were going
            active = active[rows]
        if active.size == 0:
            return _verify(colliders, x, v, free)
        begins, ends = begins[rows], ends[rows]
        path = ends - begins
        for ci, c in enumerate(colliders):
            mine = np.flatnonzero(which == ci)
            if mine.size == 0:
                continue
            normal[mine] = _clean_normals(c.shape, point[mine], normal[mine])
            entering = np.sum(path[mine] * normal[mine], axis=1) < 0
            placed = _place_outside(c.shape, point[mine], normal[mine], c.margin)
            # Leaving (or grazing) crossings: go on from just outside the crossing.
            rest = ends[mine] - placed
            # Entering crossings: the rest of the path gets the collision response.
            into = mine[entering]
            remaining = (1.0 - t[into])[:, None] * path[into]
            rest[entering] = _respond(remaining, normal[into], c.restitution, c.friction)
            v[active[into]] = _respond(v[active[into]], normal[into], c.restitution, c.friction)
            begins[mine] = placed
            ends[mine] = placed + rest
    # Particles still colliding after MAX_BOUNCES stop at their last contact (outside).
    x[active] = begins
    return _verify(colliders, x, v, free)


def _verify(colliders, x, v, free):
    """Project particles found inside a collider with ``verify`` back out (see Collider)."""
    for _ in range(2):  # a second pass for neighbouring colliders
        moved = False
        for c in colliders:
            if not c.verify:
                continue
            inside = c.shape.contains(x) & free
            if inside.any():
                index = np.flatnonzero(inside)
                placed, normals = _push_out(c, x[index])
                x[index] = placed
                v[index] = _respond(v[index], normals, c.restitution, c.friction)
                moved = True
        if not moved or len(colliders) == 1:
            break
    return x, v


def avoid(velocity, shape, thickness):
    """A velocity field that streams around ``shape`` instead of entering it.

    Parameters
    ----------
    velocity : callable
        ``velocity(x, t) -> (n, 3)`` for ``x (n, 3)``.
    shape : geom.Shape
    thickness : float
        Width h > 0 of the layer outside the surface where the field is bent.

    Returns
    -------
    callable
        ``field(x, t) -> (n, 3)``: ``v - w min(v . n, 0) n`` with n the shape's
        outward normal and the weight ``w = clip(1 - s / h, 0, 1)`` from the
        signed distance s: the inward normal component is removed completely
        on and inside the surface and blended out linearly across the layer,
        so particles slow their approach and slide around the object (the
        tangential part is kept).

    Notes
    -----
    The field acts on each particle independently, so ``sim.FirstOrder(field)``
    may use its finite-difference Jacobian. It is continuous but not smooth at
    ``s = h`` and where ``v . n`` changes sign.
    """
    if not callable(velocity):
        raise ValueError(f"velocity must be callable, got {velocity!r}")
    if not isinstance(shape, Shape):
        raise ValueError(f"shape must be a geom.Shape, got {shape!r}")
    thickness = as_finite_scalar(thickness, "thickness")
    if not thickness > 0:
        raise ValueError(f"thickness must be positive, got {thickness}")

    def field(x, t):
        v = np.asarray(velocity(x, t), dtype=np.float64)
        if v.shape != x.shape:
            raise ValueError(f"velocity returned shape {v.shape}, expected {x.shape}")
        distance = shape.signed_distance(x)
        near = distance < thickness
        if not near.any():
            return v
        result = v.copy()
        normals = shape.normal(x[near])
        inward = np.minimum(np.sum(v[near] * normals, axis=1), 0.0)
        weight = np.clip(1.0 - distance[near] / thickness, 0.0, 1.0)
        result[near] = v[near] - (weight * inward)[:, None] * normals
        return result

    return field
