"""The eight-wide face tree (geom/_kernels/widebvh.py) and its vector slab test
(geom/_kernels/slab.py).

The vector lanes must give the scalar ``slab_entry`` bit for bit on regular segments, and
never miss a box on any segment (checked against an exact Fraction slab test, also for
segments along box faces, through corners, axis-parallel, of zero length, or whose inverse
direction overflows). The collapsed tree must hold every item exactly once, with every lane
box the exact union of the items below it, and its float32 boxes must contain the float64
ones. Packed nodes must hold the same boxes and children, 64-byte aligned.
"""

import numpy as np
import pytest
import trimesh
from test_bvh import exact_entry

from geom import AABBTree
from geom._jit import njit
from geom._kernels.prefetch import prefetch
from geom._kernels.slab import WIDTH, lane_axis, segment_direction, slab_entries, slab_entry
from geom._kernels.widebvh import NODE_ROWS, collapse, pack


@njit
def _lanes(boxes, starts, ends, t_max):
    """out (n, k, WIDTH) and mask (n, k) of slab_entries for every segment and node."""
    n, k = starts.shape[0], boxes.shape[0]
    out = np.empty((n, k, WIDTH))
    mask = np.empty((n, k), np.int64)
    lane_t = np.empty(WIDTH)
    for i in range(n):
        s0, s1, s2 = starts[i, 0], starts[i, 1], starts[i, 2]
        e0, e1, e2 = ends[i, 0], ends[i, 1], ends[i, 2]
        d0, d1, d2, i0, i1, i2, _ = segment_direction(s0, s1, s2, e0, e1, e2)
        axis0 = lane_axis(s0, e0, d0, i0)
        axis1 = lane_axis(s1, e1, d1, i1)
        axis2 = lane_axis(s2, e2, d2, i2)
        for node in range(k):
            mask[i, node] = slab_entries(boxes, node, s0, s1, s2, axis0, axis1, axis2, t_max,
                                         lane_t)
            out[i, node] = lane_t
    return out, mask


@njit
def _scalar(boxes, starts, ends, t_max):
    n, k = starts.shape[0], boxes.shape[0]
    out = np.empty((n, k, WIDTH))
    for i in range(n):
        s0, s1, s2 = starts[i, 0], starts[i, 1], starts[i, 2]
        d0, d1, d2, i0, i1, i2, regular = segment_direction(s0, s1, s2, ends[i, 0], ends[i, 1],
                                                            ends[i, 2])
        for node in range(k):
            for lane in range(WIDTH):
                out[i, node, lane] = slab_entry(
                    s0, s1, s2, d0, d1, d2, i0, i1, i2, regular, boxes[node, 0, lane],
                    boxes[node, 1, lane], boxes[node, 2, lane], boxes[node, 3, lane],
                    boxes[node, 4, lane], boxes[node, 5, lane], t_max)
    return out


def _grid_boxes(rng, k, dtype):
    """Boxes on the integer grid 0..4 (some flat), the last lane of every other node empty."""
    lower = rng.integers(0, 4, (k, 3, WIDTH)).astype(float)
    upper = lower + rng.integers(0, 2, (k, 3, WIDTH))
    boxes = np.concatenate([lower, upper], axis=1)
    boxes[::2, :3, -1] = np.inf
    boxes[::2, 3:, -1] = -np.inf
    return np.ascontiguousarray(boxes.astype(dtype))


def _grid_segments(rng, n):
    """Segments between grid points and half-grid points: along faces and edges, through
    corners, axis-parallel, of zero length; and a few whose inverse direction overflows."""
    starts = rng.integers(-1, 6, (n, 3)) / rng.choice([1.0, 2.0], (n, 1))
    ends = rng.integers(-1, 6, (n, 3)) / rng.choice([1.0, 2.0], (n, 1))
    ends[: n // 8] = starts[: n // 8]
    ends[n // 8: n // 4, 1:] = starts[n // 8: n // 4, 1:]
    ends[n // 4: n // 4 + 20] = starts[n // 4: n // 4 + 20] + 1e-310
    return starts, ends


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("t_max", [1.0, 0.4])
def test_lanes_equal_scalar_slab_entry_on_regular_segments(rng, dtype, t_max):
    k = 12
    random = rng.uniform(-2, 2, (k, 3, WIDTH))
    uniform = np.concatenate([random, random + rng.uniform(0, 1.5, (k, 3, WIDTH))], axis=1)
    uniform[3, :3], uniform[3, 3:] = np.inf, -np.inf  # a node of empty lanes only
    for boxes in (np.ascontiguousarray(uniform.astype(dtype)), _grid_boxes(rng, k, dtype)):
        starts, ends = rng.uniform(-3, 5, (400, 3)), rng.uniform(-3, 5, (400, 3))
        starts[:100] = np.round(starts[:100])  # start on box planes
        out, mask = _lanes(boxes, starts, ends, t_max)
        bits = (mask[:, :, None] >> np.arange(WIDTH)) & 1
        assert np.array_equal(bits == 1, out < np.inf)
        # the empty box is never entered (slab_entry itself is not meant for it)
        empty = np.isinf(boxes[:, 0, :]) & (boxes[:, 0, :] > 0)
        assert not bits[:, empty].any() and empty.sum() >= 6
        expected = _scalar(boxes, starts, ends, t_max)
        assert np.array_equal(out[:, ~empty], expected[:, ~empty])
        assert (out[:, ~empty] < np.inf).sum() > 100  # not vacuous


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("t_max", [1.0, 0.5])
def test_lanes_never_miss_a_touched_box(rng, dtype, t_max):
    boxes = _grid_boxes(rng, 6, dtype)
    starts, ends = _grid_segments(rng, 1000)
    out, mask = _lanes(boxes, starts, ends, t_max)
    checked = 0
    for i in range(len(starts)):
        for node in range(boxes.shape[0]):
            for lane in range(WIDTH):
                lo, hi = boxes[node, :3, lane], boxes[node, 3:, lane]
                if lo[0] > hi[0]:
                    assert not (mask[i, node] >> lane) & 1
                    continue
                exact = exact_entry(starts[i], ends[i], lo, hi)
                if exact is not None and exact <= t_max:
                    checked += 1
                    assert (mask[i, node] >> lane) & 1, (starts[i], ends[i], lo, hi)
                    assert out[i, node, lane] <= exact
    assert checked > 500


def _outward32(lower, upper):
    """float32 rounding of a float64 box, lower down and upper up (NumPy's nextafter)."""
    with np.errstate(over="ignore"):
        lo, hi = lower.astype(np.float32), upper.astype(np.float32)
    lo = np.where(lo > lower, np.nextafter(lo, np.float32(-np.inf)), lo)
    hi = np.where(hi < upper, np.nextafter(hi, np.float32(np.inf)), hi)
    return np.concatenate([lo, hi])


def _check_collapse(tree):
    boxes, child, count, depth = collapse(tree.flat)
    assert boxes.dtype == np.float32
    k = boxes.shape[0]
    seen_items = np.zeros(len(tree.order), int)
    seen_nodes = np.zeros(k, int)
    node_depth = np.zeros(k, int)
    for node in range(k):
        assert 1 <= count[node] <= WIDTH
        empty = boxes[node, :, count[node]:]
        assert np.all(empty[:3] == np.inf) and np.all(empty[3:] == -np.inf)
        for lane in range(count[node]):
            c = child[node, lane]
            if c < 0:
                seen_items[-1 - c] += 1
                items = [-1 - c]
            else:
                assert c > node
                seen_nodes[c] += 1
                node_depth[c] = node_depth[node] + 1
                items = _items_below(child, count, c)
            # the exact union of the items below, rounded outward to float32
            expected = _outward32(tree.sorted_lower[items].min(axis=0),
                                  tree.sorted_upper[items].max(axis=0))
            assert np.array_equal(boxes[node, :, lane], expected)
    assert np.all(seen_items == 1)
    assert seen_nodes[0] == 0 and np.all(seen_nodes[1:] == 1)
    assert depth == node_depth.max()
    return count


def _items_below(child, count, node):
    items, stack = [], [node]
    while stack:
        n = stack.pop()
        for lane in range(count[n]):
            c = child[n, lane]
            if c < 0:
                items.append(-1 - c)
            else:
                stack.append(c)
    return items


def test_collapse_of_a_mesh_tree():
    sphere = trimesh.creation.icosphere(3)
    from geom import TriangleMesh

    count = _check_collapse(TriangleMesh(sphere.vertices, sphere.faces).tree)
    assert count.mean() > 3.5  # the lanes are mostly filled


def test_collapse_of_big_leaves_and_tiny_trees(rng):
    # 200 identical boxes (one leaf: their centroids coincide) and others, some beyond the
    # float32 range or not representable in it
    lower = np.vstack([np.full((200, 3), 0.1), rng.uniform(0, 1, (5, 3)), [[1e39, 0, 0]],
                       [[-1e39, 1e-50, 0]]])
    upper = lower + np.vstack([np.ones((205, 3)), [[1e39, 1, 1]], [[1.0, 1e-50, 1]]])
    _check_collapse(AABBTree(lower, upper))
    _check_collapse(AABBTree(np.zeros((1, 3)), np.ones((1, 3))))
    _check_collapse(AABBTree(lower[:7], upper[:7], leaf_size=8))


def test_pack_puts_boxes_and_children_side_by_side(rng):
    sphere = trimesh.creation.icosphere(3)
    tree = AABBTree(*_face_boxes(sphere), leaf_size=WIDTH)
    boxes, child, count, _ = collapse(tree.flat)
    nodes, children = pack(boxes, child)
    assert nodes.shape == (len(boxes), NODE_ROWS, WIDTH) and nodes.dtype == np.float32
    assert nodes.flags.c_contiguous and nodes.ctypes.data % 64 == 0
    assert np.shares_memory(nodes, children) and children.dtype == np.int32
    assert np.array_equal(nodes[:, :6], boxes)
    assert np.array_equal(children[:, 6], child) and (child < 0).any() and (child > 0).any()
    assert not children[:, 7].any()
    # the vector slab test reads a packed node as it reads the boxes alone
    starts, ends = rng.uniform(-1.5, 1.5, (300, 3)), rng.uniform(-1.5, 1.5, (300, 3))
    out_packed, mask_packed = _lanes(nodes, starts, ends, 1.0)
    out, mask = _lanes(np.ascontiguousarray(boxes), starts, ends, 1.0)
    assert np.array_equal(out_packed, out) and np.array_equal(mask_packed, mask)
    assert (out < np.inf).sum() > 300
    with pytest.raises(ValueError, match="wide_child"):
        pack(boxes[:1], np.full((1, WIDTH), 2**31))


def _face_boxes(mesh):
    corners = np.asarray(mesh.vertices)[np.asarray(mesh.faces)]
    return corners.min(axis=1), corners.max(axis=1)


@njit
def _prefetched_sum(values, nodes, rows):
    total = 0.0
    for i in range(rows.shape[0]):
        prefetch(values, rows[i], 0)
        prefetch(nodes, rows[i], 255)
        total += values[rows[i]]
    return total


def test_prefetch_is_only_a_hint(rng):
    values = rng.normal(size=1000)
    nodes = np.zeros((1000, NODE_ROWS, WIDTH), np.float32)
    for dtype in (np.int32, np.int64):
        rows = rng.integers(0, 1000, 500).astype(dtype)
        assert _prefetched_sum(values, nodes, rows) == pytest.approx(values[rows].sum())
