"""Moving colliders: kinematic (rigid) shapes and deforming triangle meshes.

A :class:`sim.Collider` built with ``motion=`` moves. ``motion(t)`` returns either

- ``(rotation (3, 3), translation (3,))``: a rigid motion of the shape as given
  (``x -> rotation @ x + translation``); the rotation must be proper (orthonormal to
  1e-9, determinant +1); any shape, or
- ``vertices (V, 3)``: for a :class:`geom.TriangleMesh`, its vertex positions at ``t`` (a
  deforming mesh, same faces).

Meshes (rigid or deforming)
---------------------------
Model of a step from ``t`` to ``t + dt`` (the standard assumption of continuous collision
detection): every vertex moves linearly from its position at ``t`` to that at ``t + dt``,
also for rigid motions, whose per-step rotation is then a chord (the vertices cut across
the arc: the mesh shrinks slightly in the middle of a step, by ``1 - cos(angle / 2)``
of its radius), and every particle moves linearly from ``x0`` to ``x1``.

1. Broad phase: only the paths whose box meets the box of the mesh's vertices at ``t``
   and ``t + dt`` (exact comparisons) go on, against a tree of the faces' boxes swept over
   the step (:class:`geom.AABBTree`, refitted each step); each candidate pair goes
   through :func:`geom.point_triangle_ccd` (:func:`first_contacts`: the pairs and the
   answers of :func:`geom.mesh_ccd`, no false negatives), giving each particle's first
   time of impact ``tau`` and face.
2. The surface velocity at the contact is the barycentric interpolation of the face's
   vertex velocities ``(V1 - V0) / dt`` at the contact point on the face at ``tau``.
   The contact enters when the particle's velocity relative to it points into the face
   (against the face's outward normal for closed meshes, against the side the particle
   came from for open ones). Restitution and Coulomb friction (as for static colliders,
   Bridson, Fedkiw & Anderson 2002, section 7.2) act on the relative velocity, so a
   particle resting on a moving platform is carried along and a paddle throws particles.
3. The particle is put at the contact's material point on the surface at ``t + dt``
   (the same barycentric coordinates on the face's vertices at ``t + dt``), outside by the
   margin measured from the surface at ``t + dt``, and moved on by the rest of its
   relative displacement after the response; that rest is checked against the mesh at
   ``t + dt`` (one more crossing, stopped outside it).

Other shapes (rigid motion): posed primitives and the rest
----------------------------------------------------------
At time ``t`` the collider is ``shape.posed(rotation, translation)`` (O(1), sharing the
shape's data). Model of a step: the shape is rigid throughout, and each particle's path
*relative to it* is the segment, in the shape's own frame, from its relative position at
``t`` (``posed_t.to_local(x0)``) to that at ``t + dt`` (``posed_{t+dt}.to_local(x1)``).
For a translating shape this is the linear world path relative to the shape (the mesh's
model); for a rotating one the rotation over the step is followed exactly instead of by
a chord. The first contact is then the shape's own ``intersect_segments`` on that
segment (:func:`resolve_posed`), so the decisions are those of the static query for the
mapped segment: **exact for the primitives** (``Sphere``, ``Box``, ``Plane``,
``Capsule``, ``Cylinder``: closed forms, and for a sphere or plane this is the classic
closed form of a moving sphere or plane against a linear path) and for heightfields and
meshes; implicit functions and level sets keep their documented bounds (and ``verify``).
The response is as for meshes, relative to the velocity of the contact's material point
``(posed_{t+dt}.to_world(p) - posed_t.to_world(p)) / dt``; the particle is put at that
point at ``t + dt``, outside by the margin, and moved on by the rest of its relative
displacement (checked against the shape at ``t + dt``).

Safety net and guarantee
------------------------
After the responses, the particles whose path touched a moving collider (and with
several colliders the ones any response moved) are tested with ``contains`` at
``t + dt``; those inside are pushed out along the normal there, by the margin, with the
relative response, and overlaps between colliders are resolved by
:func:`sim.collide.push_out_of_union`. A path that touches nothing starts outside (the
state is clear of the colliders) and so ends outside: CCD and the static crossings have
no false negatives. ``verify=True`` on any collider tests every free particle instead.

Guarantee: after the step no free particle is inside any closed collider at ``t + dt``.

Cost per step and moving mesh: its vertices (``motion``) and their box; then only when
some path's box meets the mesh's box over the step: the swept face boxes and one tree
refit, the tree query and the CCD over those paths; the mesh at ``t + dt``
(:meth:`geom.TriangleMesh.with_vertices`, trees refitted) when some path touches it; for
a deforming mesh with contacts also its face orientation at ``t + dt`` (a rigid motion
keeps the collider's). For a moving rigid shape: two mappings of all particles into its
frame and its ``intersect_segments`` over the paths that meet its bounds. Static
colliders (``motion=None``) are resolved exactly as before, by
:func:`sim.collide.resolve_collisions`, when no collider moves.
"""

import numpy as np

__all__ = ["evaluate_motion", "resolve_moving", "first_contacts", "overlapping"]

_ROTATION_TOLERANCE = 1e-9


def _rigid_pose(value, t, expected):
    """``(rotation (3, 3), translation (3,))`` from ``motion(t)``'s tuple, checked."""
    if len(value) != 2:
        raise ValueError(f"motion({t!r}) returned a tuple of {len(value)} items; expected "
                         f"{expected}")
    rotation = np.asarray(value[0], dtype=np.float64)
    translation = np.asarray(value[1], dtype=np.float64)
    if rotation.shape != (3, 3) or translation.shape != (3,):
        raise ValueError(f"motion({t!r}) returned a rotation of shape {rotation.shape} "
                         f"and a translation of shape {translation.shape}; expected "
                         f"(3, 3) and (3,)")
    if not (np.isfinite(rotation).all() and np.isfinite(translation).all()):
        raise ValueError(f"motion({t!r}) returned a non-finite rotation or translation")
    error = np.max(np.abs(rotation @ rotation.T - np.eye(3)))
    if error > _ROTATION_TOLERANCE or np.linalg.det(rotation) <= 0:
        raise ValueError(f"motion({t!r}) returned a rotation that is not proper "
                         f"(|R R^T - I| = {error:.3g}, det = "
                         f"{np.linalg.det(rotation):.6g}); expected orthonormal to "
                         f"{_ROTATION_TOLERANCE:g} with determinant +1")
    return rotation, translation


def evaluate_motion(motion, base_vertices, t):
    """``(vertices (V, 3), rigid)`` of a moving mesh at time ``t``: ``rigid`` when
    ``motion(t)`` gave a rigid pose; ValueError naming ``motion``."""
    value = motion(t)
    n_vertices = base_vertices.shape[0]
    if isinstance(value, tuple):
        rotation, translation = _rigid_pose(
            value, t, f"(rotation (3, 3), translation (3,)) or vertices ({n_vertices}, 3)")
        return np.ascontiguousarray(base_vertices @ rotation.T + translation), True
    vertices = np.asarray(value, dtype=np.float64)
    if vertices.shape != (n_vertices, 3):
        raise ValueError(f"motion({t!r}) returned an array of shape {vertices.shape}; "
                         f"expected vertices ({n_vertices}, 3) or a tuple (rotation (3, 3), "
                         f"translation (3,))")
    if not np.isfinite(vertices).all():
        raise ValueError(f"motion({t!r}) returned non-finite vertices")
    return np.ascontiguousarray(vertices), False


def posed_at_motion(shape, motion, t):
    """``shape.posed(*motion(t))``, checked; ValueError naming ``motion``."""
    value = motion(t)
    if not isinstance(value, tuple):
        raise ValueError(f"motion({t!r}) returned {type(value).__name__}; a moving "
                         f"{type(shape).__name__} collider needs a tuple (rotation (3, 3), "
                         f"translation (3,))")
    rotation, translation = _rigid_pose(value, t, "(rotation (3, 3), translation (3,))")
    try:
        return shape.posed(rotation, translation)
    except ValueError as error:
        raise ValueError(f"motion({t!r}) returned a pose that shape.posed rejects: "
                         f"{error}") from None


def _barycentric(points, a, b, c):
    """Barycentric coordinates ``(k, 3)`` of the projections of ``points`` onto triangles,
    clamped into the triangle (degenerate triangles: the nearest vertex's weights)."""
    e0, e1, d = b - a, c - a, points - a
    d00 = np.sum(e0 * e0, axis=1)
    d01 = np.sum(e0 * e1, axis=1)
    d11 = np.sum(e1 * e1, axis=1)
    d20 = np.sum(d * e0, axis=1)
    d21 = np.sum(d * e1, axis=1)
    det = d00 * d11 - d01 * d01
    ok = det > 1e-300
    safe = np.where(ok, det, 1.0)
    v = np.where(ok, (d11 * d20 - d01 * d21) / safe, 0.0)
    w = np.where(ok, (d00 * d21 - d01 * d20) / safe, 0.0)
    bary = np.stack([1.0 - v - w, v, w], axis=1)
    bary = np.clip(bary, 0.0, None)
    total = bary.sum(axis=1)
    bary = np.where(total[:, None] > 0, bary / np.where(total > 0, total, 1.0)[:, None],
                    np.array([1.0, 0.0, 0.0]))
    return bary


def _unit(vectors):
    length = np.sqrt(np.sum(vectors * vectors, axis=1))
    return vectors / np.where(length > 0, length, 1.0)[:, None], length > 0


def overlapping(starts, ends, lower, upper):
    """``(k,) intp``: the rows whose path box meets the closed box ``[lower, upper]``.

    The path box of row ``i`` is the box of ``starts[i]`` and ``ends[i]`` (it holds the
    whole linear path); exact comparisons, per axis (no ``(n, 3)`` temporaries of minima
    and maxima): the path box misses the box along an axis exactly when both ends lie
    beyond the same side.
    """
    keep = None
    for k in range(starts.shape[1]):
        a, b = starts[:, k], ends[:, k]
        beyond = (a > upper[k]) & (b > upper[k])
        beyond |= (a < lower[k]) & (b < lower[k])
        keep = ~beyond if keep is None else keep & ~beyond
    return np.flatnonzero(keep)


class _SweptFaces:
    """An :class:`geom.AABBTree` over a moving mesh's faces swept over a step, refitted
    (never rebuilt) each step; the broad phase of :func:`first_contacts`."""

    def __init__(self, faces):
        self.faces = faces
        self.corners = [np.ascontiguousarray(faces[:, k]) for k in range(3)]
        self.tree = None

    def refit(self, vertices0, vertices1):
        """Each face's box over the step: the box of its six corner positions, the one of
        :func:`geom.mesh_ccd` (minima and maxima only: exact, in any order)."""
        from geom import AABBTree

        low, high = np.minimum(vertices0, vertices1), np.maximum(vertices0, vertices1)
        a, b, c = self.corners
        # np.take along axis 0: the same rows as low[a], a few times faster
        lower = np.take(low, a, axis=0)
        np.minimum(lower, np.take(low, b, axis=0), out=lower)
        np.minimum(lower, np.take(low, c, axis=0), out=lower)
        upper = np.take(high, a, axis=0)
        np.maximum(upper, np.take(high, b, axis=0), out=upper)
        np.maximum(upper, np.take(high, c, axis=0), out=upper)
        if self.tree is None:
            self.tree = AABBTree(lower, upper)
        else:
            self.tree.refit(lower, upper)


def first_contacts(swept, vertices0, vertices1, starts, ends, at_rest=False):
    """First time of impact of each path with the moving mesh; ``geom.mesh_ccd``'s answer.

    Parameters
    ----------
    swept : _SweptFaces
        Refitted to this step's ``vertices0 -> vertices1``.
    vertices0, vertices1 : (V, 3) float64
    starts, ends : (k, 3) float64
    at_rest : bool
        Test against the mesh resting at ``vertices1`` instead (the pairs found through the
        swept boxes are narrowed to the faces' boxes at ``vertices1``).

    Returns
    -------
    rows : (h,) intp
        The paths that touch the mesh, increasing.
    t : (h,) float64, face : (h,) intp
        The earliest time of impact in ``[0, 1]`` and its face (the smallest index among
        faces with that time).

    Notes
    -----
    The candidate pairs are those whose swept face box and path box overlap (closed boxes,
    exact comparisons), each through :func:`geom.point_triangle_ccd`: the pairs and the
    rule of :func:`geom.mesh_ccd`, so the answers are its answers (no false negatives), bit
    for bit. Its swept boxes are made here from one minimum and maximum per vertex and
    three gathers (faster than its per-face reduction), for the refitted tree of ``swept``.
    """
    from geom import point_triangle_ccd

    pairs = swept.tree.query(np.minimum(starts, ends), np.maximum(starts, ends))
    rows, face = pairs[:, 0], pairs[:, 1]
    corners = swept.faces[face]
    if at_rest:
        triangles = vertices1[corners]
        lo, hi = np.minimum(starts[rows], ends[rows]), np.maximum(starts[rows], ends[rows])
        meet = np.all((triangles.min(axis=1) <= hi) & (triangles.max(axis=1) >= lo), axis=1)
        rows, face, triangles = rows[meet], face[meet], triangles[meet]
        hit, t = point_triangle_ccd(starts[rows], ends[rows], triangles, triangles)
    else:
        hit, t = point_triangle_ccd(np.take(starts, rows, axis=0), np.take(ends, rows, axis=0),
                                    np.take(vertices0, corners, axis=0),
                                    np.take(vertices1, corners, axis=0))
    rows, face, t = rows[hit], face[hit], t[hit]
    # per path: the earliest time, then the smallest face (mesh_ccd's order)
    order = np.lexsort((face, t, rows))
    rows, face, t = rows[order], face[order], t[order]
    first = np.ones(rows.shape[0], dtype=bool)
    first[1:] = rows[1:] != rows[:-1]
    return rows[first], t[first], face[first]


def _surface_velocity(vertices0, vertices1, faces, face, bary, dt):
    corners = faces[face]
    velocity = (vertices1 - vertices0) / dt
    return np.einsum("kj,kjd->kd", bary, velocity[corners])


def _one_closed_piece(mesh):
    """True when ``mesh`` is closed and orientable, has no face with a repeated vertex and
    its faces form one piece (linked through edges used by exactly two faces)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    faces = np.asarray(mesh.faces)
    if not (mesh.is_closed and mesh.is_orientable) or faces.shape[0] == 0:
        return False
    if np.any((faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2])
              | (faces[:, 0] == faces[:, 2])):
        return False
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    key = edges[:, 0] * np.intp(np.asarray(mesh.vertices).shape[0]) + edges[:, 1]
    order = np.argsort(key, kind="stable")
    _, first, uses = np.unique(key[order], return_index=True, return_counts=True)
    twice = first[uses == 2]
    a, b = order[twice] // 3, order[twice + 1] // 3
    m = faces.shape[0]
    graph = coo_matrix((np.ones(a.size), (a, b)), shape=(m, m))
    return connected_components(graph, directed=False)[0] == 1


def _clearly_positive_volume(faces, orientation, vertices):
    """Six times the volume of the oriented mesh is positive by far more than the rounding
    of any evaluation of it (ours about the origin, or ``geom``'s about a vertex)."""
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    cross = np.cross(b, c)
    total = float(np.sum(orientation * np.sum(a * cross, axis=1)))
    reach = 2.0 * float(np.max(np.abs(vertices)))
    return total > 1e-10 * faces.shape[0] * reach**3


def _orientation(collider, pose0, pose1):
    """``face_orientation (F,) int8`` of the mesh at ``t + dt``, as ``geom`` makes it.

    A proper rigid motion turns no face inside out: the collider's own. A closed mesh of
    one piece is oriented by the sign of its volume (:func:`geom.TriangleMesh`'s rule,
    no cavities to look for): while the collider's orientation gives it a clearly positive
    volume, that orientation is the mesh's. Otherwise the mesh's own (which computes its
    normals: about as long as the refit again)."""
    shape = collider.shape
    if pose0.rigid and pose1.rigid:
        return np.asarray(shape.face_orientation)
    if collider._one_piece is None:
        collider._one_piece = _one_closed_piece(shape) and _clearly_positive_volume(
            collider._faces, np.asarray(shape.face_orientation), collider._base_vertices)
    if collider._one_piece and _clearly_positive_volume(
            collider._faces, np.asarray(shape.face_orientation), pose1.vertices):
        return np.asarray(shape.face_orientation)
    return np.asarray(pose1.mesh.face_orientation)


def resolve_moving(collider, pose0, pose1, x0, x, v, free, dt):  # noqa: PLR0913, PLR0915
    """Resolve the paths ``x0 -> x`` against one moving mesh; update ``x, v`` in place.

    Parameters
    ----------
    collider : sim.Collider
        Its restitution, friction and margin are used.
    pose0, pose1 : _Pose
        The mesh at the start and the end of the step.
    x0 : (n, 3) float64
        Positions at the start of the step.
    x, v : (n, 3) float64
        Positions and velocities at the end of the step (modified in place).
    free : (n,) bool
    dt : float

    Returns
    -------
    (n,) bool
        The free particles whose path touches the moving mesh (all that may end inside it:
        a path that does not touch it starts and so ends outside).
    """
    from .collide import _place_outside, _respond

    vertices0, vertices1 = pose0.vertices, pose1.vertices
    faces = collider._faces
    e, mu, margin = collider.restitution, collider.friction, collider.margin
    touched = np.zeros(x.shape[0], dtype=bool)
    # broad prefilter: only paths whose box meets the mesh's box over the step can touch it
    near = overlapping(x0, x, np.minimum(pose0.lower, pose1.lower),
                       np.maximum(pose0.upper, pose1.upper))
    near = near[free[near]]
    if near.size == 0:
        return touched
    swept = collider._swept
    swept.refit(vertices0, vertices1)
    rows, tau, face = first_contacts(swept, vertices0, vertices1, np.take(x0, near, axis=0),
                                     np.take(x, near, axis=0))
    rows = near[rows]
    touched[rows] = True
    if rows.size:
        mesh1 = pose1.mesh
        corners = faces[face]
        s = tau[:, None, None]
        tri = (1.0 - s) * vertices0[corners] + s * vertices1[corners]
        path = x[rows] - x0[rows]
        contact = x0[rows] + tau[:, None] * path
        bary = _barycentric(contact, tri[:, 0], tri[:, 1], tri[:, 2])
        w = _surface_velocity(vertices0, vertices1, faces, face, bary, dt)
        normal, ok = _unit(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]))
        relative = path / dt - w  # the particle's velocity relative to the surface point
        approach = np.sum(relative * normal, axis=1)
        if mesh1.is_closed:
            normal = normal * _orientation(collider, pose0, pose1)[face][:, None]
        else:  # an open sheet: outward is the side the particle comes from
            normal = normal * np.where(approach > 0, -1.0, 1.0)[:, None]
        entering = ok & (np.sum(relative * normal, axis=1) < 0)
        # The reported time is conservative (up to the CCD tolerance early): the contact
        # point may still be a little off the face, by ``gap``. Its projection onto the
        # face drops that gap, so the rebound's normal travel is shortened by e * gap
        # below (exact for a face in translation); the tangential travel is kept.
        closing = -np.sum(relative * normal, axis=1) * dt * (1.0 - tau)
        gap = np.clip(np.sum((contact - tri[:, 0]) * normal, axis=1), 0.0,
                      np.maximum(closing, 0.0))
        rows, tau, face, bary, w, normal, relative, gap = (
            rows[entering], tau[entering], face[entering], bary[entering], w[entering],
            normal[entering], relative[entering], gap[entering])
    if rows.size:
        v[rows] = w + _respond(v[rows] - w, normal, e, mu)
        rest = _respond((1.0 - tau)[:, None] * dt * relative, normal, e, mu)
        rest -= (e * gap)[:, None] * normal
        corners = faces[face]
        anchor = np.einsum("kj,kjd->kd", bary, vertices1[corners])
        tri1 = vertices1[corners]
        normal1, ok1 = _unit(np.cross(tri1[:, 1] - tri1[:, 0], tri1[:, 2] - tri1[:, 0]))
        normal1 = normal1 * np.where(np.sum(normal1 * normal, axis=1) < 0, -1.0, 1.0)[:, None]
        normal1 = np.where(ok1[:, None], normal1, normal)
        if mesh1.is_closed:
            start = _place_outside(mesh1, anchor, normal1, margin)
        else:
            scale = np.maximum(np.max(np.abs(anchor), axis=1), 1.0)
            start = anchor + normal1 * (margin + 4.0 * np.spacing(scale))[:, None]
        end = start + rest
        # the rest of the step, in the frame of the surface at t + dt: one more crossing
        # (the CCD against the resting surface, through the same refitted tree)
        stop, t2, face2 = first_contacts(swept, vertices1, vertices1, start, end, at_rest=True)
        if stop.size:
            tri2 = vertices1[faces[face2]]
            n2, ok2 = _unit(np.cross(tri2[:, 1] - tri2[:, 0], tri2[:, 2] - tri2[:, 0]))
            step2 = end[stop] - start[stop]
            if mesh1.is_closed:
                n2 = n2 * _orientation(collider, pose0, pose1)[face2][:, None]
            else:
                n2 = n2 * np.where(np.sum(step2 * n2, axis=1) > 0, -1.0, 1.0)[:, None]
            into = ok2 & (np.sum(step2 * n2, axis=1) < 0)
            stop, n2, t2 = stop[into], n2[into], t2[into]
            point = start[stop] + t2[:, None] * (end[stop] - start[stop])
            placed = _place_outside(mesh1, point, n2, margin) if mesh1.is_closed \
                else point + n2 * margin
            end[stop] = placed
            v[rows[stop]] = w[stop] + _respond(v[rows[stop]] - w[stop], n2, e, mu)
        x[rows] = end
    return touched


def _push_out_moving(collider, pose0, pose1, x, v, rows, dt):
    """Free particles ``rows`` inside the mesh at ``t + dt``: out along its normal by the
    margin, relative response (``x, v`` in place)."""
    from .collide import _place_outside, _respond

    vertices0, vertices1 = pose0.vertices, pose1.vertices
    mesh1 = pose1.mesh
    inside = rows[mesh1.contains(x[rows])]
    if inside.size == 0:
        return
    faces = collider._faces
    closest = mesh1.closest_point(x[inside])
    normals = mesh1.normal(x[inside])
    corners = faces[closest.index]
    tri = vertices1[corners]
    bary = _barycentric(closest.point, tri[:, 0], tri[:, 1], tri[:, 2])
    w = _surface_velocity(vertices0, vertices1, faces, closest.index, bary, dt)
    x[inside] = _place_outside(mesh1, closest.point, normals, collider.margin)
    v[inside] = w + _respond(v[inside] - w, normals, collider.restitution, collider.friction)


def _box_of_paths(starts, ends, shape):
    """The rows whose path box meets ``shape.bounds()`` widened by rounding (all rows for a
    shape with infinite bounds)."""
    lower, upper = shape.bounds()
    if not (np.isfinite(lower).all() and np.isfinite(upper).all()):
        return np.arange(starts.shape[0])
    # the bounds are rounded (a sphere's centre + radius): widen them by a relative 1e-12
    pad = 1e-12 * (1.0 + np.max(np.abs(np.concatenate([lower, upper]))))
    return overlapping(starts, ends, lower - pad, upper + pad)


def _material_velocity(pose0, pose1, local, dt):
    """``(k, 3)``: the world velocity over the step of the collider's points ``local``."""
    return (pose1.shape.to_world(local) - pose0.shape.to_world(local)) / dt


def resolve_posed(collider, pose0, pose1, x0, x, v, free, dt):  # noqa: PLR0913
    """Resolve the paths ``x0 -> x`` against one moving rigid shape; ``x, v`` in place.

    The particle's path relative to the shape is the segment, in the shape's own frame,
    from its position relative to the shape at ``t`` to that at ``t + dt``; its first
    crossing is the shape's own ``intersect_segments`` there (exact in its decisions for
    primitives). The response (as :func:`resolve_moving`) acts on the velocity relative
    to the contact's material point, which moves from its place at ``t`` to its place at
    ``t + dt`` over the step; the particle is put at that point at ``t + dt``, outside by
    the margin, and moved on by the rest of its relative displacement after the response
    (checked against the shape at ``t + dt``).

    Returns
    -------
    (n,) bool
        The free particles whose relative path touches the shape.
    """
    from .collide import _clean_normals, _place_outside, _respond

    posed0, posed1 = pose0.shape, pose1.shape
    base = posed1.base
    e, mu, margin = collider.restitution, collider.friction, collider.margin
    touched = np.zeros(x.shape[0], dtype=bool)
    y0, y1 = posed0.to_local(x0), posed1.to_local(x)
    near = _box_of_paths(y0, y1, base)
    near = near[free[near]]
    if near.size == 0:
        return touched
    hits = base.intersect_segments(y0[near], y1[near])
    rows = near[hits.hit]
    touched[rows] = True
    local_path = y1[rows] - y0[rows]
    normal_local = _clean_normals(base, hits.point[hits.hit], hits.normal[hits.hit])
    entering = np.sum(local_path * normal_local, axis=1) < 0
    rows, tau = rows[entering], hits.t[hits.hit][entering]
    if rows.size == 0:
        return touched
    contact = hits.point[hits.hit][entering]  # in the shape's frame
    rotation1 = posed1.rotation
    normal = normal_local[entering] @ rotation1.T  # outward at t + dt, world axes
    relative = local_path[entering] @ rotation1.T  # the relative displacement, world axes
    w = _material_velocity(pose0, pose1, contact, dt)
    v[rows] = w + _respond(v[rows] - w, normal, e, mu)
    rest = _respond((1.0 - tau)[:, None] * relative, normal, e, mu)
    start = _place_outside(posed1, posed1.to_world(contact), normal, margin)
    end = start + rest
    # the rest of the step, against the shape at t + dt: one more crossing
    again = posed1.intersect_segments(start, end)
    stop = np.flatnonzero(again.hit)
    if stop.size:
        n2 = _clean_normals(posed1, again.point[stop], again.normal[stop])
        into = np.sum((end[stop] - start[stop]) * n2, axis=1) < 0
        stop, n2 = stop[into], n2[into]
        end[stop] = _place_outside(posed1, again.point[stop], n2, margin)
        v[rows[stop]] = w[stop] + _respond(v[rows[stop]] - w[stop], n2, e, mu)
    x[rows] = end
    return touched


def _push_out_posed(collider, pose0, pose1, x, v, rows, dt):
    """Free particles ``rows`` inside the shape at ``t + dt``: out along its normal by the
    margin, response relative to the material point there (``x, v`` in place)."""
    from .collide import _place_outside, _respond

    posed1 = pose1.shape
    inside = rows[posed1.contains(x[rows])]
    if inside.size == 0:
        return
    closest = posed1.closest_point(x[inside]).point
    normals = posed1.normal(x[inside])
    w = _material_velocity(pose0, pose1, posed1.to_local(closest), dt)
    x[inside] = _place_outside(posed1, closest, normals, collider.margin)
    v[inside] = w + _respond(v[inside] - w, normals, collider.restitution, collider.friction)


class _Pose:
    """A moving mesh at one time: its vertices ``(V, 3)``, their box, the mesh on demand."""

    def __init__(self, collider, vertices, rigid):
        self.collider = collider
        self.vertices = vertices
        self.rigid = rigid
        self.lower = vertices.min(axis=0)
        self.upper = vertices.max(axis=0)
        self._mesh = None

    @property
    def shape(self):
        # the collider's mesh with the new vertices, its trees refitted (not rebuilt): it
        # answers every query bit for bit like TriangleMesh(vertices, faces); made only when
        # a step needs it (a contact, a particle to check), so a collider far from every
        # particle costs its motion and a box per step
        if self._mesh is None:
            self._mesh = self.collider.shape.with_vertices(self.vertices)
        return self._mesh

    mesh = shape


class _RigidPose:
    """A moving shape (not a mesh) at one time: ``shape.posed(rotation, translation)``."""

    def __init__(self, collider, t):
        self.shape = posed_at_motion(collider.shape, collider.motion, t)


def pose_at(collider, t):
    """The pose of a moving collider at time ``t`` (the last two are cached): a
    :class:`_Pose` for a mesh, a :class:`_RigidPose` for other shapes; ValueError naming
    ``motion`` for a bad ``motion(t)``."""
    cache = collider._poses
    key = float(t)
    for k, value in cache:
        if k == key:
            return value
    if collider._faces is None:
        value = _RigidPose(collider, key)
    else:
        value = _Pose(collider, *evaluate_motion(collider.motion, collider._base_vertices, key))
    cache.append((key, value))
    del cache[:-2]
    return value


def _static_copy(collider, mesh):
    """A static collider of ``mesh`` with ``collider``'s response parameters."""
    from .collide import Collider

    return Collider(mesh, collider.restitution, collider.friction, collider.margin,
                    verify=False)


def resolve_all(colliders, t0, dt, x0, x1, v1, free, known_clear):
    """``resolve_collisions`` for a mix of static and moving colliders; returns ``(x, v)``.

    Moving colliders are resolved first (:func:`resolve_moving`), then the static ones
    by :func:`sim.collide.resolve_collisions` on the paths from ``x0`` to the moved
    positions, then a final pass pushes the free particles found inside a collider at
    ``t + dt`` out of it (moving ones first, with the relative response, then the union
    of all of them, :func:`sim.collide.push_out_of_union`).

    Which particles the final pass tests: a path that touches no moving mesh (no CCD
    contact, which has no false negatives) starts outside it and so ends outside it; a
    particle whose final position is the integrator's also ended a path that entered no
    static collider (their crossings' contract). So only the particles with a CCD contact,
    and with several colliders those that some response moved, can end inside; every free
    particle is tested when a collider asks to ``verify``.
    """
    from .collide import push_out_of_union, push_starts_out, resolve_collisions

    t1 = t0 + dt
    moving = [c for c in colliders if c.motion is not None]
    static = tuple(c for c in colliders if c.motion is None)
    at0 = [pose_at(c, t0) for c in moving]
    at1 = [pose_at(c, t1) for c in moving]
    several = len(colliders) > 1
    x, v = x1, v1
    integrated = x1.copy() if several else None
    starts = x0
    if not known_clear:  # particles that start inside any collider (at t): out of the union
        now = static + tuple(_static_copy(c, p.shape) for c, p in zip(moving, at0, strict=True))
        starts, _ = push_starts_out(now, x0, x, v, free)
    touched = [(resolve_posed if isinstance(p0, _RigidPose) else resolve_moving)(
        c, p0, p1, starts, x, v, free, dt) for c, p0, p1 in zip(moving, at0, at1, strict=True)]
    if static:
        x, v = resolve_collisions(static, starts, x, v, free, known_clear=True)
    verify = any(c.verify for c in colliders)
    if several:
        changed = free & np.any(x != integrated, axis=1)
    # the safety net at t + dt: out of each closed moving mesh with the relative response,
    # then (with several colliders, where one push may land inside another) of the union
    for c, p0, p1, mine in zip(moving, at0, at1, touched, strict=True):
        rigid = isinstance(p0, _RigidPose)
        # an open mesh (moving or posed) has no inside to push out of
        if not getattr(p1.shape.base if rigid else c.shape, "is_closed", True):
            continue
        rows = np.flatnonzero(free if verify else mine | changed if several else mine)
        if verify and not rigid:  # outside the box of the vertices, outside the mesh
            rows = rows[np.all((x[rows] >= p1.lower) & (x[rows] <= p1.upper), axis=1)]
        if rows.size:
            (_push_out_posed if rigid else _push_out_moving)(c, p0, p1, x, v, rows, dt)
    if not several:
        return x, v
    # the particles some response moved (the nets included) or that touched a moving mesh
    rows = np.flatnonzero(free if verify else
                          free & (np.any(x != integrated, axis=1) | np.any(touched, axis=0)))
    if rows.size:
        later = static + tuple(_static_copy(c, p.shape) for c, p in zip(moving, at1, strict=True))
        inside = np.zeros(rows.size, dtype=bool)
        for c in later:
            inside |= c.shape.contains(x[rows])
        if inside.any():
            push_out_of_union(later, x, v, rows[inside])
    return x, v
