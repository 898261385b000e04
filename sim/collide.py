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
Particles that start a step inside a shape are first pushed out of the union
of the colliders (below), and their step's displacement and velocity get the
collision response there.

Particles inside a collider (they started inside, or were put outside one
collider but inside an overlapping one) are pushed out of the union of the
colliders (:func:`push_out_of_union`): out of the collider they penetrate
least, along its normal to the margin; if that lands them inside others, on
along the same direction to the farthest exit of the colliders holding them,
repeated until they are outside every collider. Along a ray a convex collider
is left once and never re-entered, so for convex colliders this takes at most
one exit per collider. (Pushing each time out of the least-penetrated collider
along its own normal can cycle between two overlapping boxes; keeping the
direction cannot.) Where the ray has no exit (it runs into a half-space) the
six axis directions are tried; the number of rounds is bounded
(:data:`MAX_PUSH_ROUNDS` plus two per collider, per direction) and a particle
still inside then (the union has no reachable outside, e.g. two half-spaces
that cover all space) raises ``ValueError`` naming the particles and the
colliders.

Guarantee: after ``sim.step`` no free particle is inside any collider
(``contains`` is False), also where colliders overlap. It rests on the shapes'
contract that a segment entering a solid always hits its surface (exact for
meshes, heightfields and the primitives, whose documented rule is that a
segment whose ends differ in being inside always hits), and
``Collider(verify=True)`` (the default for shapes without exact distances:
implicits, level sets) adds a final ``contains`` pass over every particle.
Pinned particles are never moved, even if they sit inside a shape.

Cost: one batched ``intersect_segments`` per collider over all particles,
then queries over the particles that hit only (their placement check, their
remaining paths, and with two or more colliders a ``contains`` of every
collider for them), plus, when some collider has ``verify``, one ``contains``
per collider over all particles. A state
made by ``step`` remembers it was checked against its colliders, so the
"starts inside" test runs only for states made by hand.

Notes
-----
The margin is a placement distance, not an offset surface: a particle
resting at the margin that then drifts closer without crossing the surface
is left alone.
"""

import numpy as np

from geom import Shape
from geom.validation import as_finite_scalar, as_nonnegative

from .state import particle_list

__all__ = ["Collider", "resolve_collisions", "push_out_of_union", "avoid", "MAX_BOUNCES",
           "MAX_PUSH_ROUNDS"]

MAX_BOUNCES = 4
"""Crossings resolved per particle and step before it is stopped at its last contact."""

MAX_PUSH_ROUNDS = 8
"""Push-out rounds along one direction (plus two per collider) before the next is tried."""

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
        step and push any found inside back out (of every collider, see
        :func:`push_out_of_union`); it costs one ``contains`` call per collider
        over all particles per step. The paths' crossings already guarantee the result for shapes
        whose ``intersect_segments`` honours the contract "a segment that
        enters the solid always hits" (meshes, heightfields, primitives, all
        property-tested here without it), so the default ``None`` means
        ``not shape.distance_is_exact``: on for implicit functions and level
        sets (whose crossing search samples and may step over a thin
        feature), off otherwise.
    motion : callable or None, keyword-only
        ``motion(t)`` for a moving collider (see :mod:`sim.moving`): either
        ``(rotation (3, 3), translation (3,))``, a rigid motion of the shape as
        given (any shape: at ``t`` the collider is ``shape.posed(rotation,
        translation)``), or, for a :class:`geom.TriangleMesh` (a deforming mesh),
        its vertices ``(V, 3)`` at time ``t``. ``None`` (the default): a static
        collider, resolved exactly as without this option.

    Examples
    --------
    >>> import numpy as np, geom, sim
    >>> floor = sim.Collider(geom.Plane([0, 0, 0], [0, 1, 0]))
    >>> falling = sim.SecondOrder([sim.Gravity([0, -10, 0])])
    >>> state = sim.State(np.array([[0.0, 0.05, 0.0]]), v=[[0.0, -1.0, 0.0]])
    >>> after = sim.step(falling, state, 0.1, colliders=[floor])
    >>> bool(geom.Plane([0, 0, 0], [0, 1, 0]).contains(after.x)[0]), after.v[0, 1]
    (False, np.float64(0.0))
    """

    def __init__(self, shape, restitution=0.0, friction=0.0, margin=0.0, *, verify=None,
                 motion=None):
        if not isinstance(shape, Shape):
            raise ValueError(f"shape must be a geom.Shape, got {shape!r}")
        if motion is not None and not callable(motion):
            raise ValueError(f"motion must be callable or None, got {motion!r}")
        self.motion = motion
        if motion is not None:
            import geom

            self._poses = []
            self._faces = None  # a rigid shape (sim.moving.resolve_posed)
            if isinstance(shape, geom.TriangleMesh):
                from .moving import _SweptFaces

                self._base_vertices = np.array(shape.vertices, dtype=np.float64)
                self._faces = np.array(shape.faces, dtype=np.intp)
                self._swept = _SweptFaces(self._faces)  # the CCD tree, refitted every step
                self._one_piece = None  # sim.moving._orientation's shortcut, decided once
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
        moving = "" if self.motion is None else f", motion={self.motion!r}"
        return (f"Collider({self.shape!r}, restitution={self.restitution}, "
                f"friction={self.friction}, margin={self.margin}{moving})")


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


_AXES = np.vstack([np.eye(3), -np.eye(3)])


def _march_length(colliders, points):
    """A segment length that reaches past every collider's finite bounds from ``points``."""
    corners = [points.min(axis=0), points.max(axis=0)]
    for c in colliders:
        bounds = c.shape.bounds()
        corners.extend(np.where(np.isfinite(bounds), bounds, 0.0))
    corners = np.array(corners)
    return 4.0 * float(np.max(corners.max(axis=0) - corners.min(axis=0))) + 1.0


def _respond_rows(rows, normals, c, velocities, displacements):
    velocities[rows] = _respond(velocities[rows], normals, c.restitution, c.friction)
    if displacements is not None:
        displacements[rows] = _respond(displacements[rows], normals, c.restitution, c.friction)


def push_out_of_union(colliders, points, velocities, rows, displacements=None):  # noqa: PLR0912
    """Move ``points[rows]`` out of every collider; update the arrays in place.

    A point inside some colliders is first pushed out of the one it penetrates
    least (smallest ``-signed_distance``), along its normal ``d`` to its margin
    (:func:`_push_out`). If that lands it inside others, it goes on along the same
    direction ``d``: to the farthest exit, along the ray, of the colliders that
    contain it (their ``intersect_segments`` from the point), placed outside there
    by the margin; repeated until no collider contains it. Along a ray a convex
    collider is left once and never entered again, so this ends after at most one
    exit per collider (more rounds are allowed for non-convex ones). Where the ray
    has no exit (e.g. a half-space it runs into), the axis directions ``+x, +y, +z,
    -x, -y, -z`` are tried in turn. Each push gives the velocity (and the step's
    rest, ``displacements``) the collision response of the collider left there.

    Parameters
    ----------
    colliders : tuple of Collider
    points, velocities : (n, 3) float64
        Modified in place.
    rows : (k,) intp
        The particles to check (free ones).
    displacements : (n, 3) float64, optional
        The rest of each particle's step, given the same response (modified in place).

    Returns
    -------
    (n,) bool
        The particles that were moved.

    Raises
    ------
    ValueError
        When no direction leads out within ``MAX_PUSH_ROUNDS + 2 * len(colliders)``
        rounds each (the union has no reachable outside, e.g. two half-spaces covering
        all space); the message names the particles and the colliders holding them.
    """
    moved = np.zeros(points.shape[0], dtype=bool)
    rows = np.asarray(rows, dtype=np.intp)
    m = len(colliders)
    rounds = MAX_PUSH_ROUNDS + 2 * m
    length = None
    direction = np.zeros((points.shape[0], 3))
    tried = np.zeros(points.shape[0], dtype=np.intp)  # directions given up so far
    used = np.zeros(points.shape[0], dtype=np.intp)  # rounds along the current direction
    fresh = True
    while True:
        if rows.size == 0:
            return moved
        inside = np.zeros((m, rows.size), dtype=bool)
        for ci, c in enumerate(colliders):
            inside[ci] = c.shape.contains(points[rows])
        stuck = inside.any(axis=0)
        rows, inside = rows[stuck], inside[:, stuck]
        if rows.size == 0:
            return moved
        moved[rows] = True
        if fresh:
            # first: out of the collider penetrated least, along its normal
            depth = np.full((m, rows.size), np.inf)
            for ci, c in enumerate(colliders):
                if inside[ci].any():
                    # >= 0 even where a shape's sign and contains disagree on the boundary
                    depth[ci, inside[ci]] = np.maximum(
                        -c.shape.signed_distance(points[rows[inside[ci]]]), 0.0)
            which = np.argmin(depth, axis=0)
            for ci, c in enumerate(colliders):
                mine = rows[which == ci]
                if mine.size:
                    placed, normals = _push_out(c, points[mine])
                    points[mine] = placed
                    direction[mine] = normals
                    _respond_rows(mine, normals, c, velocities, displacements)
            fresh = False
            continue
        if length is None:
            length = _march_length(colliders, points[rows])
        # on along each row's direction to the farthest exit of the colliders holding it
        exit_t = np.full(rows.size, -np.inf)
        exit_point = np.zeros((rows.size, 3))
        exit_normal = np.zeros((rows.size, 3))
        exit_by = np.full(rows.size, -1)
        blocked = np.zeros(rows.size, dtype=bool)
        ends = points[rows] + length * direction[rows]
        for ci, c in enumerate(colliders):
            mine = np.flatnonzero(inside[ci])
            if mine.size == 0:
                continue
            hits = c.shape.intersect_segments(points[rows[mine]], ends[mine])
            blocked[mine[~hits.hit]] = True
            farther = hits.hit & (hits.t > exit_t[mine])
            take = mine[farther]
            exit_t[take] = hits.t[farther]
            exit_point[take] = hits.point[farther]
            exit_normal[take] = _clean_normals(c.shape, hits.point[farther],
                                               hits.normal[farther])
            exit_by[take] = ci
        used[rows] += 1
        go = ~blocked
        for ci, c in enumerate(colliders):
            mine = np.flatnonzero(go & (exit_by == ci))
            if mine.size:
                placed = _place_outside(c.shape, exit_point[mine], exit_normal[mine], c.margin)
                points[rows[mine]] = placed
                _respond_rows(rows[mine], exit_normal[mine], c, velocities, displacements)
        # rows without a way out along their direction (or too many rounds on it): next axis
        switch = rows[blocked | (used[rows] >= rounds)]
        if switch.size:
            tried[switch] += 1
            used[switch] = 0
            out_of_options = switch[tried[switch] > _AXES.shape[0]]
            if out_of_options.size:
                holding = [ci for ci, c in enumerate(colliders)
                           if c.shape.contains(points[out_of_options]).any()]
                raise ValueError(
                    f"particles {particle_list(out_of_options)} stay inside the union of "
                    f"colliders {holding}: pushed out along the normal of the collider they "
                    f"penetrated least and then along each axis direction, no way led "
                    f"outside all of them within {rounds} rounds (the union has no "
                    f"reachable outside, e.g. overlapping half-spaces that cover all space)")
            direction[switch] = _AXES[tried[switch] - 1]


def inside_any(colliders, points, free):
    """``(n,) bool``: the free particles at ``points (n, d)`` inside any collider's shape."""
    inside = np.zeros(points.shape[0], dtype=bool)
    for c in colliders:
        inside |= c.shape.contains(points)
    return inside & free


def push_starts_out(colliders, x0, x, v, free):
    """Push the free particles whose step starts inside a collider out of the union.

    Their start is moved out (:func:`push_out_of_union`, which also responds on ``v``) and
    ``x`` is moved with it, in place, so that the step keeps its displacement.

    Returns
    -------
    starts : (n, d) float64
        ``x0`` itself when no particle starts inside, else a moved copy.
    rows : (k,) intp
        The particles that were pushed.
    """
    rows = np.flatnonzero(inside_any(colliders, x0, free))
    if rows.size == 0:
        return x0, rows
    starts = x0.copy()
    displacement = x - starts
    push_out_of_union(colliders, starts, v, rows, displacement)
    x[rows] = starts[rows] + displacement[rows]
    return starts, rows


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

    Raises
    ------
    ValueError
        From :func:`push_out_of_union` when overlapping colliders leave no way out.
    """
    x, v = x1, v1
    starts = x0
    touched = np.zeros(x.shape[0], dtype=bool)  # particles that may end inside a collider
    # Particles that start inside: push them out of the union, their step gets the response.
    if not known_clear:
        starts, index = push_starts_out(colliders, x0, x, v, free)
        touched[index] = True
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
            touched[rows] = True
        else:
            x[active] = ends  # paths without a further hit end where they were going
            active = active[rows]
        if active.size == 0:
            return _settle(colliders, x, v, free, touched)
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
    return _settle(colliders, x, v, free, touched)


def _settle(colliders, x, v, free, touched):
    """The final pass: particles found inside any collider are pushed out of the union.

    With one collider that does not ``verify`` nothing is left to do: every
    particle was placed outside it or its path never met it. With several,
    placement outside one may be inside another, so the ``touched`` particles
    (pushed at the start or hit something) are checked against all of them; with
    a collider that ``verify``-s, every free particle is.
    """
    if any(c.verify for c in colliders):
        rows = np.flatnonzero(free)
    elif len(colliders) > 1:
        rows = np.flatnonzero(touched & free)
    else:
        return x, v
    push_out_of_union(colliders, x, v, rows)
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

    Examples
    --------
    A uniform stream towards a sphere: far away it is unchanged; on the surface facing
    the stream its inward part is gone.

    >>> import numpy as np, geom, sim
    >>> field = sim.avoid(lambda x, t: np.tile([1.0, 0, 0], (len(x), 1)),
    ...                   geom.Sphere([0, 0, 0], 1.0), thickness=0.5)
    >>> field(np.array([[-5.0, 0, 0], [-1, 0, 0]]), 0.0)
    array([[1., 0., 0.],
           [0., 0., 0.]])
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
