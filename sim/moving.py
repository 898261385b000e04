"""Moving colliders: kinematic (rigid) and deforming triangle meshes.

A :class:`sim.Collider` built with ``motion=`` moves. ``motion(t)`` returns either

- ``(rotation (3, 3), translation (3,))``: a rigid motion of the mesh's vertices as given
  (``x -> rotation @ x + translation``); the rotation must be proper (orthonormal to
  1e-9, determinant +1), or
- ``vertices (V, 3)``: the mesh's vertex positions at ``t`` (a deforming mesh, same faces).

Only :class:`geom.TriangleMesh` colliders can move; posed analytic primitives come later
(``Collider`` raises ``NotImplementedError`` for them).

Model of a step from ``t`` to ``t + dt`` (the standard assumption of continuous collision
detection): every vertex moves linearly from its position at ``t`` to that at ``t + dt``,
also for rigid motions, whose per-step rotation is then a chord (the vertices cut across
the arc: the mesh shrinks slightly in the middle of a step, by ``1 - cos(angle / 2)``
of its radius), and every particle moves linearly from ``x0`` to ``x1``.

Resolution, per moving collider:

1. :func:`geom.mesh_ccd` finds each particle's first time of impact ``tau`` and face.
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
4. Safety net: every free particle inside a closed moving mesh at ``t + dt``
   (``contains``) is pushed out along the normal there, by the margin, with the same
   relative response; overlaps with other colliders are then resolved by
   :func:`sim.collide.push_out_of_union` over every collider at ``t + dt``.

Guarantee: after the step no free particle is inside any closed collider at ``t + dt``.

Cost per step and moving mesh: the mesh at ``t + dt`` from
:meth:`geom.TriangleMesh.with_vertices` (its trees refitted, not rebuilt), one
:func:`geom.mesh_ccd` over all particles on a tree refitted per step, and one
``contains`` over all particles (the safety net). Static colliders (``motion=None``)
are resolved exactly as before, by :func:`sim.collide.resolve_collisions`, when no
collider moves.
"""

import numpy as np

__all__ = ["evaluate_motion", "resolve_moving"]

_ROTATION_TOLERANCE = 1e-9


def evaluate_motion(motion, base_vertices, t):
    """Vertices ``(V, 3)`` of a moving mesh at time ``t``; ValueError naming ``motion``."""
    value = motion(t)
    n_vertices = base_vertices.shape[0]
    if isinstance(value, tuple):
        if len(value) != 2:
            raise ValueError(f"motion({t!r}) returned a tuple of {len(value)} items; expected "
                             f"(rotation (3, 3), translation (3,)) or vertices "
                             f"({n_vertices}, 3)")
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
        return np.ascontiguousarray(base_vertices @ rotation.T + translation)
    vertices = np.asarray(value, dtype=np.float64)
    if vertices.shape != (n_vertices, 3):
        raise ValueError(f"motion({t!r}) returned an array of shape {vertices.shape}; "
                         f"expected vertices ({n_vertices}, 3) or a tuple (rotation (3, 3), "
                         f"translation (3,))")
    if not np.isfinite(vertices).all():
        raise ValueError(f"motion({t!r}) returned non-finite vertices")
    return np.ascontiguousarray(vertices)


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


def _face_boxes(vertices0, vertices1, faces):
    """``(lower, upper) (F, 3)``: each face's box over the step (its six corners)."""
    corners = np.concatenate([vertices0[faces], vertices1[faces]], axis=1)
    return corners.min(axis=1), corners.max(axis=1)


def _surface_velocity(vertices0, vertices1, faces, face, bary, dt):
    corners = faces[face]
    velocity = (vertices1 - vertices0) / dt
    return np.einsum("kj,kjd->kd", bary, velocity[corners])


def resolve_moving(collider, vertices0, vertices1, mesh1, x0, x, v, free, dt):  # noqa: PLR0913
    """Resolve the paths ``x0 -> x`` against one moving mesh; update ``x, v`` in place.

    Parameters
    ----------
    collider : sim.Collider
        Its restitution, friction and margin are used.
    vertices0, vertices1 : (V, 3) float64
        The mesh's vertices at the start and the end of the step.
    mesh1 : geom.TriangleMesh
        The mesh at the end of the step (``vertices1``).
    x0 : (n, 3) float64
        Positions at the start of the step.
    x, v : (n, 3) float64
        Positions and velocities at the end of the step (modified in place).
    free : (n,) bool
    dt : float

    Returns
    -------
    (n,) bool
        The particles that were moved.
    """
    from geom import AABBTree, mesh_ccd

    from .collide import _place_outside, _respond

    faces = np.asarray(mesh1.faces)
    e, mu, margin = collider.restitution, collider.friction, collider.margin
    moved = np.zeros(x.shape[0], dtype=bool)
    if collider._ccd_tree is None:
        # one tree over the swept faces, refitted by mesh_ccd in later steps (no rebuild)
        collider._ccd_tree = AABBTree(*_face_boxes(vertices0, vertices1, faces))
    hit, tau, face = mesh_ccd(vertices0, vertices1, faces, x0, x, tree=collider._ccd_tree)
    rows = np.flatnonzero(hit & free)
    if rows.size:
        tau, face = tau[rows], face[rows]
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
            normal = normal * np.asarray(mesh1.face_orientation)[face][:, None]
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
        moved[rows] = True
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
        # (mesh_ccd against the resting surface: its tree is refitted, never rebuilt)
        if collider._rest_tree is None:
            collider._rest_tree = AABBTree(*_face_boxes(vertices1, vertices1, faces))
        again, t2, face2 = mesh_ccd(vertices1, vertices1, faces, start, end,
                                    tree=collider._rest_tree)
        stop = np.flatnonzero(again)
        if stop.size:
            tri2 = vertices1[faces[face2[stop]]]
            n2, ok2 = _unit(np.cross(tri2[:, 1] - tri2[:, 0], tri2[:, 2] - tri2[:, 0]))
            step2 = end[stop] - start[stop]
            if mesh1.is_closed:
                n2 = n2 * np.asarray(mesh1.face_orientation)[face2[stop]][:, None]
            else:
                n2 = n2 * np.where(np.sum(step2 * n2, axis=1) > 0, -1.0, 1.0)[:, None]
            into = ok2 & (np.sum(step2 * n2, axis=1) < 0)
            stop, n2 = stop[into], n2[into]
            point = start[stop] + t2[stop][:, None] * (end[stop] - start[stop])
            placed = _place_outside(mesh1, point, n2, margin) if mesh1.is_closed \
                else point + n2 * margin
            end[stop] = placed
            v[rows[stop]] = w[stop] + _respond(v[rows[stop]] - w[stop], n2, e, mu)
        x[rows] = end
    return moved


def _push_out_moving(collider, vertices0, vertices1, mesh1, x, v, free, dt):
    """Free particles inside ``mesh1``: out along its normal by the margin, relative response."""
    from .collide import _place_outside, _respond

    moved = np.zeros(x.shape[0], dtype=bool)
    inside = np.flatnonzero(free & mesh1.contains(x))
    if inside.size == 0:
        return moved
    moved[inside] = True
    faces = np.asarray(mesh1.faces)
    closest = mesh1.closest_point(x[inside])
    normals = mesh1.normal(x[inside])
    corners = faces[closest.index]
    tri = vertices1[corners]
    bary = _barycentric(closest.point, tri[:, 0], tri[:, 1], tri[:, 2])
    w = _surface_velocity(vertices0, vertices1, faces, closest.index, bary, dt)
    x[inside] = _place_outside(mesh1, closest.point, normals, collider.margin)
    v[inside] = w + _respond(v[inside] - w, normals, collider.restitution, collider.friction)
    return moved


def mesh_at(collider, t):
    """``(vertices, mesh)`` of a moving collider at time ``t`` (the last two are cached)."""
    cache = collider._poses
    key = float(t)
    for k, value in cache:
        if k == key:
            return value
    vertices = evaluate_motion(collider.motion, collider._base_vertices, key)
    # the collider's mesh with the new vertices, its trees refitted (not rebuilt): it
    # answers every query bit for bit like TriangleMesh(vertices, faces)
    value = (vertices, collider.shape.with_vertices(vertices))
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
    positions, then a final pass pushes every free particle found inside any collider at
    ``t + dt`` out of it (moving ones first, with the relative response, then the union
    of all of them, :func:`sim.collide.push_out_of_union`).
    """
    from .collide import inside_any, push_out_of_union, push_starts_out, resolve_collisions

    t1 = t0 + dt
    moving = [c for c in colliders if c.motion is not None]
    static = tuple(c for c in colliders if c.motion is None)
    at0 = [mesh_at(c, t0) for c in moving]
    at1 = [mesh_at(c, t1) for c in moving]
    x, v = x1, v1
    starts = x0
    if not known_clear:  # particles that start inside any collider (at t): out of the union
        now = static + tuple(_static_copy(c, m) for c, (_, m) in zip(moving, at0, strict=True))
        starts, _ = push_starts_out(now, x0, x, v, free)
    for c, (vertices0, _), (vertices1, mesh1) in zip(moving, at0, at1, strict=True):
        resolve_moving(c, vertices0, vertices1, mesh1, starts, x, v, free, dt)
    if static:
        x, v = resolve_collisions(static, starts, x, v, free, known_clear=True)
    # the safety net at t + dt: out of each closed moving mesh with the relative response,
    # then (with several colliders, where one push may land inside another) of the union
    for c, (vertices0, _), (vertices1, mesh1) in zip(moving, at0, at1, strict=True):
        if mesh1.is_closed:
            _push_out_moving(c, vertices0, vertices1, mesh1, x, v, free, dt)
    if len(colliders) == 1:
        return x, v
    later = static + tuple(_static_copy(c, m) for c, (_, m) in zip(moving, at1, strict=True))
    inside = inside_any(later, x, free)
    if inside.any():
        push_out_of_union(later, x, v, np.flatnonzero(inside))
    return x, v
