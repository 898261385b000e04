"""Consistent outward orientation of a triangle mesh's faces, in named steps.

:func:`orient_faces` runs :func:`orient_pieces` (edge uses, the breadth-first walk over
manifold edges, which pieces are closed by themselves, their volumes and areas) and, only
for a closed mesh of several pieces, :func:`piece_cavities`: the exact ray-parity test,
whose predicate stack costs more to compile than all the rest of the mesh's construction,
so a mesh of one piece never compiles it here.
"""

import numpy as np

from geom._jit import njit
from geom._kernels.bvh import stack_size
from geom._kernels.mesh import contains_one

__all__ = ["orient_faces", "orient_pieces", "piece_cavities"]


@njit
def _count_edge_uses(faces, repeated, edge_id, n_edges):
    # per undirected edge: the faces using it, the first two half-edges on it; closed and
    # consistent as documented in orient_faces
    m = faces.shape[0]
    uses = np.zeros(n_edges, np.intp)
    forward = np.zeros(n_edges, np.intp)
    first = np.full(n_edges, -1, np.intp)
    second = np.full(n_edges, -1, np.intp)
    any_usable = False
    for f in range(m):
        if repeated[f]:
            continue
        any_usable = True
        for k in range(3):
            h = 3 * f + k
            e = edge_id[h]
            uses[e] += 1
            if faces[f, (k + 1) % 3] < faces[f, (k + 2) % 3]:
                forward[e] += 1
            if first[e] < 0:
                first[e] = h
            elif second[e] < 0:
                second[e] = h
    closed = any_usable
    consistent = True
    for e in range(n_edges):
        if uses[e] % 2 == 1:
            closed = False
        if uses[e] >= 2 and 2 * forward[e] != uses[e]:
            consistent = False
    return uses, first, second, closed, consistent


@njit
def _walk_pieces(faces, repeated, edge_id, uses, first, second):
    # breadth-first walk over manifold edges; ``members`` lists the faces piece by piece,
    # piece s being members[piece_start[s]:piece_start[s + 1]]
    m = faces.shape[0]
    orientation = np.ones(m, np.int8)
    piece = np.full(m, -1, np.intp)
    members = np.empty(m, np.intp)
    piece_start = np.zeros(m + 1, np.intp)
    orientable = True
    n_pieces = 0
    tail = 0
    for seed in range(m):
        if piece[seed] >= 0 or repeated[seed]:
            continue
        piece[seed] = n_pieces
        head = tail
        members[tail] = seed
        tail += 1
        while head < tail:
            f = members[head]
            head += 1
            for k in range(3):
                h = 3 * f + k
                e = edge_id[h]
                if uses[e] != 2:
                    continue
                other = second[e] if first[e] == h else first[e]
                g = other // 3
                # the same direction in both faces (equal tails) needs opposite orientations
                same = faces[f, (k + 1) % 3] == faces[g, (other % 3 + 1) % 3]
                want = -orientation[f] if same else orientation[f]
                if piece[g] < 0:
                    piece[g] = n_pieces
                    orientation[g] = want
                    members[tail] = g
                    tail += 1
                elif orientation[g] != want:
                    orientable = False
        n_pieces += 1
        piece_start[n_pieces] = tail
    return orientation, piece, members, piece_start[:n_pieces + 1], orientable


@njit
def _pieces_closed(repeated, edge_id, uses, piece, n_pieces):
    # a piece is closed by itself when each edge it shares with other faces (used other
    # than twice) is used an even number of times by its own faces: count those half-edges
    # by (edge, piece), one sort of the keys edge * n_pieces + piece
    m = repeated.shape[0]
    piece_closed = np.ones(n_pieces, np.bool_)
    n_shared = 0
    for f in range(m):
        if not repeated[f]:
            for k in range(3):
                if uses[edge_id[3 * f + k]] != 2:
                    n_shared += 1
    if n_shared == 0:
        return piece_closed
    key = np.empty(n_shared, np.intp)
    j = 0
    for f in range(m):
        if not repeated[f]:
            for k in range(3):
                e = edge_id[3 * f + k]
                if uses[e] != 2:
                    key[j] = e * n_pieces + piece[f]
                    j += 1
    # mergesort: the one sort construction compiles (match_edges uses it too)
    key = key[np.argsort(key, kind="mergesort")]
    run = 1
    for r in range(1, n_shared + 1):
        if r < n_shared and key[r] == key[r - 1]:
            run += 1
            continue
        if run % 2 == 1:
            piece_closed[key[r - 1] % n_pieces] = False
        run = 1
    return piece_closed


@njit
def _piece_volumes(vertices, faces, orientation, members, piece_start):
    # six times the signed volume of each piece about one of its vertices (divergence
    # theorem), its area kept and flipped by the walk, and its largest face
    n_pieces = piece_start.size - 1
    volume = np.zeros(n_pieces)
    kept_area = np.zeros(n_pieces)
    flipped_area = np.zeros(n_pieces)
    largest = np.full(n_pieces, -1, np.intp)
    largest_area = np.full(n_pieces, -1.0)
    for s in range(n_pieces):
        o = faces[members[piece_start[s]], 0]
        for j in range(piece_start[s], piece_start[s + 1]):
            f = members[j]
            ax = vertices[faces[f, 0], 0] - vertices[o, 0]
            ay = vertices[faces[f, 0], 1] - vertices[o, 1]
            az = vertices[faces[f, 0], 2] - vertices[o, 2]
            bx = vertices[faces[f, 1], 0] - vertices[o, 0]
            by = vertices[faces[f, 1], 1] - vertices[o, 1]
            bz = vertices[faces[f, 1], 2] - vertices[o, 2]
            cx = vertices[faces[f, 2], 0] - vertices[o, 0]
            cy = vertices[faces[f, 2], 1] - vertices[o, 1]
            cz = vertices[faces[f, 2], 2] - vertices[o, 2]
            volume[s] += orientation[f] * (ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz)
                                           + az * (bx * cy - by * cx))
            nx = (by - ay) * (cz - az) - (bz - az) * (cy - ay)
            ny = (bz - az) * (cx - ax) - (bx - ax) * (cz - az)
            nz = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
            area = np.sqrt(nx * nx + ny * ny + nz * nz)
            if orientation[f] > 0:
                kept_area[s] += area
            else:
                flipped_area[s] += area
            if area > largest_area[s]:
                largest_area[s] = area
                largest[s] = f
    return volume, kept_area, flipped_area, largest


@njit
def orient_pieces(vertices, faces, repeated, edge_id, n_edges):
    """Everything of :func:`orient_faces` but the cavity test.

    Returns
    -------
    orientation : (m,) int8
        The walk's orientation of each face (+1 kept, -1 reversed), before any piece turns.
    piece : (m,) intp
        The piece of each face, -1 for a face with a repeated vertex index.
    members : (m,) intp
        The faces piece by piece: piece ``s`` is ``members[piece_start[s]:piece_start[s+1]]``.
    piece_start : (p + 1,) intp
    solid : (p,) bool
        The piece is closed by itself and has a nonzero signed volume.
    turn : (p,) bool
        Whether the piece turns as a whole, if it bounds no cavity: a negative volume for a
        solid piece, more flipped than kept area for any other.
    largest : (p,) intp
        The piece's face of largest area (the first of equal ones in walk order).
    closed, consistent, orientable : bool
        As returned by :func:`orient_faces`.
    """
    uses, first, second, closed, consistent = _count_edge_uses(faces, repeated, edge_id,
                                                               n_edges)
    orientation, piece, members, piece_start, orientable = _walk_pieces(
        faces, repeated, edge_id, uses, first, second)
    n_pieces = piece_start.size - 1
    piece_closed = _pieces_closed(repeated, edge_id, uses, piece, n_pieces)
    volume, kept_area, flipped_area, largest = _piece_volumes(vertices, faces, orientation,
                                                              members, piece_start)
    solid = np.empty(n_pieces, np.bool_)
    turn = np.empty(n_pieces, np.bool_)
    for s in range(n_pieces):
        solid[s] = piece_closed[s] and volume[s] != 0.0
        turn[s] = volume[s] < 0.0 if solid[s] else flipped_area[s] > kept_area[s]
    return (orientation, piece, members, piece_start, solid, turn, largest, closed,
            consistent, orientable)


@njit
def piece_cavities(vertices, faces, repeated, members, piece_start, solid, largest, tree):
    """Which solid pieces bound a cavity: the centroid of the piece's largest face lies
    inside the rest of the closed mesh (exact ray parity, :func:`contains_one`, with the
    piece's own faces and those with a repeated index left out).

    Parameters
    ----------
    vertices : (v, 3) float64
    faces : (m, 3) intp
    repeated : (m,) bool
    members, piece_start, solid, largest
        From :func:`orient_pieces`.
    tree : geom._kernels.tree.FlatTree
        The face tree (as for ``contains_closed``).

    Returns
    -------
    cavity : (p,) bool
        False for every piece that is not solid.
    """
    n_pieces = solid.size
    cavity = np.zeros(n_pieces, np.bool_)
    skip = repeated.copy()
    stack = np.empty(stack_size(tree.max_depth), np.intp)
    far = np.empty(3)
    centroid = np.empty(3)
    for s in range(n_pieces):
        if not solid[s]:
            continue
        f = largest[s]
        for d in range(3):
            centroid[d] = (vertices[faces[f, 0], d] + vertices[faces[f, 1], d]
                           + vertices[faces[f, 2], d]) / 3.0
        for j in range(piece_start[s], piece_start[s + 1]):
            skip[members[j]] = True
        cavity[s] = contains_one(centroid, vertices, faces, skip, tree, stack, far)
        for j in range(piece_start[s], piece_start[s + 1]):
            skip[members[j]] = False
    return cavity


def orient_faces(vertices, faces, repeated, edge_id, n_edges, tree):
    """Closedness, orientation and a consistent outward orientation of a mesh's faces.

    Faces with a repeated vertex index (``repeated``) take no part: they are never crossed
    and keep their orientation. An edge is *manifold* when exactly two faces use it; the
    faces linked through manifold edges form the *pieces*. Each piece is oriented by a
    breadth-first walk that makes every manifold edge run in opposite directions in its two
    faces, then turned as a whole:

    * a piece that is closed by itself (each of its edges used an even number of times by
      its own faces) and has a nonzero signed volume (divergence theorem,
      ``sum (a - o) . ((b - o) x (c - o)) / 6`` about one of its vertices ``o``: for a closed
      piece the sum does not depend on ``o``) gets a positive volume, or a negative one where
      it bounds a cavity: where a point of it is inside the rest of a closed mesh (exact ray
      parity, :func:`piece_cavities`, from the centroid of its largest face), so that its
      normals point out of the solid that the parity test defines (an inner shell of a hollow
      ball faces its centre);
    * any other piece keeps the caller's orientation on the larger part of its area.

    Parameters
    ----------
    vertices : (v, 3) float64
    faces : (m, 3) intp
    repeated : (m,) bool
    edge_id : (3 m,) intp
    n_edges : int
        From ``match_edges``.
    tree : geom._kernels.tree.FlatTree
        The face tree (as for ``contains_closed``); read only by the cavity test.

    Returns
    -------
    face_orientation : (m,) int8
        +1 for a face kept as given, -1 for a face whose normal is reversed.
    closed : bool
        Every edge is used an even number of times (at least one face without a repeated
        index): the exact parity test of ``contains_closed`` is then well defined,
        whatever the orientation (the faces are a cycle mod 2, so every ray from a point off
        the surface crosses them with the same parity).
    consistent : bool
        The faces as given are consistently oriented: every edge used by two or more faces
        is used as often in each direction.
    orientable : bool
        The walk met no contradiction (False for a Moebius strip or Klein bottle: some
        manifold edge then stays inconsistent).
    """
    (orientation, piece, members, piece_start, solid, turn, largest, closed, consistent,
     orientable) = orient_pieces(vertices, faces, repeated, edge_id, n_edges)
    if closed and solid.size > 1 and solid.any():
        turn ^= piece_cavities(vertices, faces, repeated, members, piece_start, solid,
                               largest, tree)
    turned = np.zeros(piece.size, np.bool_)
    in_piece = piece >= 0
    turned[in_piece] = turn[piece[in_piece]]
    return np.where(turned, -orientation, orientation), closed, consistent, orientable
