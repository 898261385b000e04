"""The records the trees reach the kernels in: one ``NamedTuple`` of arrays per tree.

numba types a ``NamedTuple`` of arrays as one argument (and caches kernels taking it, as
pynndescent's ``FlatTree`` does), so a tree is built, stored, pickled and passed as one
object; two records are equal when their arrays are (whole arrays, with their dtypes).
Every array of a record that reaches a kernel is read-only (shapes keep read-only
arrays): a writable copy would be another numba type and compile every kernel again.
"""

from typing import NamedTuple

import numpy as np

__all__ = ["FlatTree", "FlatKDTree", "WideTree", "WindingData", "frozen"]


def _equal(record, other):
    # arrays compare as wholes (bits and dtype), not elementwise as tuples would
    if type(record) is not type(other):
        return NotImplemented
    return all(np.array_equal(a, b) and a.dtype == b.dtype if isinstance(a, np.ndarray)
               else a == b for a, b in zip(record, other, strict=True))


def _not_equal(record, other):
    equal = _equal(record, other)
    return equal if equal is NotImplemented else not equal


class FlatTree(NamedTuple):
    """The binary box tree (:class:`geom.AABBTree`) over ``n`` items, ``m`` nodes.

    The layout and how to traverse it: :mod:`geom._kernels.bvh`.

    Attributes
    ----------
    node_lower, node_upper : (m, 3) float64
        Node boxes (closed); the root is node 0.
    node_left, node_right : (m,) intp
        Children, -1 for a leaf (both).
    node_start, node_count : (m,) intp
        A node's items are ``order[node_start : node_start + node_count]``.
    order : (n,) intp
        Item indices in tree order.
    sorted_lower, sorted_upper : (n, 3) float64
        Item boxes in tree order (``sorted_lower[j]`` is the box of item ``order[j]``).
    max_depth : int
        Edges on the longest root-to-leaf path (a stack of ``max_depth + 2`` entries is
        enough: :func:`geom._kernels.bvh.stack_size`).
    """

    node_lower: np.ndarray
    node_upper: np.ndarray
    node_left: np.ndarray
    node_right: np.ndarray
    node_start: np.ndarray
    node_count: np.ndarray
    order: np.ndarray
    sorted_lower: np.ndarray
    sorted_upper: np.ndarray
    max_depth: int


class FlatKDTree(NamedTuple):
    """The k-d tree (:class:`geom.KDTree`) over ``n`` points of ``dim`` coordinates, ``m``
    nodes; the layout: :mod:`geom._kernels.kdtree`.

    Attributes
    ----------
    node_lower, node_upper : (m, dim) float64
        Tight bounding box of each node's points.
    node_left, node_right : (m,) intp
        Children, -1 for a leaf.
    node_start, node_count : (m,) intp
        A node's points are ``sorted_data[node_start : node_start + node_count]``.
    order : (n,) intp
        Original index of each row of ``sorted_data``.
    sorted_data : (n, dim) float64
        The points in tree order.
    max_depth : int
        Edges on the longest root-to-leaf path.
    """

    node_lower: np.ndarray
    node_upper: np.ndarray
    node_left: np.ndarray
    node_right: np.ndarray
    node_start: np.ndarray
    node_count: np.ndarray
    order: np.ndarray
    sorted_data: np.ndarray
    max_depth: int


class WideTree(NamedTuple):
    """The eight-wide face tree of the first-hit segment search (:mod:`geom._kernels.widebvh`).

    Attributes
    ----------
    corners : (m, 9) float64
        The corners a, b, c of the face of each item, in the wide tree's order.
    order : (m,) intp
        Faces in the wide tree's order.
    nodes : (k, NODE_ROWS, WIDTH) float32
        Packed nodes (:func:`geom._kernels.widebvh.pack`).
    children : (k, NODE_ROWS, WIDTH) int32
        The same memory viewed as int32 (row ``CHILD_ROW`` holds the lanes' children).
    depth : int
        Edges on the longest root-to-leaf path of wide nodes.
    """

    corners: np.ndarray
    order: np.ndarray
    nodes: np.ndarray
    children: np.ndarray
    depth: int


class WindingData(NamedTuple):
    """Per-node data of the hierarchical winding number (:mod:`geom._kernels.winding`).

    Attributes
    ----------
    table : (k, 28) float64
        The packed far-field data (:func:`geom._kernels.winding.winding_precompute`).
    max_depth : int
        Levels of the tree (sizes traversal stacks).
    edge_offsets, edge_pairs, edge_nets, anchors
        The patch boundaries (:func:`geom._kernels.winding.winding_boundaries`).
    """

    table: np.ndarray
    max_depth: int
    edge_offsets: np.ndarray
    edge_pairs: np.ndarray
    edge_nets: np.ndarray
    anchors: np.ndarray


for _record in (FlatTree, FlatKDTree, WideTree, WindingData):
    # one definition for every record: whole arrays compared, not elementwise
    _record.__eq__ = _equal  # type: ignore[method-assign]
    _record.__ne__ = _not_equal  # type: ignore[method-assign]


def frozen(record):
    """``record`` with every array in it made read-only (in place); returns it."""
    for value in record:
        if isinstance(value, np.ndarray):
            value.flags.writeable = False
    return record
