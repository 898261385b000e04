"""Input validation (geom._array) and the Shape base class defaults."""

import numpy as np
import pytest

from geom._array import (
    as_finite_scalar,
    as_indices,
    as_points,
    as_positive,
    as_segments,
    as_vector,
    unbatch,
)
from geom.results import ClosestPoints, SegmentHits
from geom.shape import Shape


def test_points_shapes():
    p, single = as_points([1, 2, 3])
    assert single and p.shape == (1, 3) and p.dtype == np.float64
    p, single = as_points(np.zeros((5, 3), dtype=np.float32))
    assert not single and p.dtype == np.float64 and p.flags.c_contiguous
    p, single = as_points(np.zeros((0, 3)))
    assert p.shape == (0, 3) and not single
    p, single = as_points([])
    assert p.shape == (0, 3)
    f = np.asfortranarray(np.ones((4, 3)))
    assert as_points(f)[0].flags.c_contiguous


@pytest.mark.parametrize(
    "bad, message",
    [
        (np.zeros((4, 2)), "shape"),
        (np.zeros((2, 3, 3)), "shape"),
        ([[0, np.nan, 0]], "finite"),
        ([[0, 0, np.inf]], "finite"),
        ("abc", "string"),
        ([["a", "b", "c"]], "real"),
        ([1 + 2j, 0, 0], "real"),
        ([[0, 0], [0, 0, 0]], "points"),
    ],
)
def test_points_rejects(bad, message):
    with pytest.raises(ValueError, match="points") as info:
        as_points(bad)
    assert message in str(info.value)


def test_segments_broadcast_and_mismatch():
    s, e, single = as_segments([0, 0, 0], np.ones((4, 3)))
    assert s.shape == e.shape == (4, 3) and not single
    s, e, single = as_segments([0, 0, 0], [1, 1, 1])
    assert single
    with pytest.raises(ValueError, match="same number of rows"):
        as_segments(np.zeros((2, 3)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="ends"):
        as_segments(np.zeros((2, 3)), np.full((2, 3), np.nan))


def test_scalars_and_vectors():
    assert as_positive(2, "radius") == 2.0
    for bad in (0, -1, np.nan, np.inf, "1", [1.0]):
        with pytest.raises(ValueError, match="radius"):
            as_positive(bad, "radius")
    with pytest.raises(ValueError, match="finite"):
        as_finite_scalar(np.inf, "x")
    with pytest.raises(ValueError, match=r"normal must have shape \(3,\)"):
        as_vector([1, 2], "normal")


def test_indices():
    faces = as_indices([[0, 1, 2]], "faces", 3, 3)
    assert faces.dtype == np.intp
    with pytest.raises(ValueError, match="negative"):
        as_indices([[0, -1, 2]], "faces", 3, 3)
    with pytest.raises(ValueError, match="out of range"):
        as_indices([[0, 1, 3]], "faces", 3, 3)
    with pytest.raises(ValueError, match=r"\(m, 3\)"):
        as_indices([[0, 1]], "faces", 3, 3)
    with pytest.raises(ValueError, match="integers"):
        as_indices([[0, 1, 1.5]], "faces", 3, 3)


def test_unbatch():
    hits = SegmentHits.misses(1)
    single = unbatch(hits, True)
    assert single.hit.shape == () and single.point.shape == (3,)
    assert np.isinf(single.t) and single.index == -1 and np.isnan(single.normal).all()
    assert unbatch(np.arange(3), True) == 0


class _Ball(Shape):
    """Unit ball through the derived defaults only (test double)."""

    def _signed_distance(self, points):
        return np.linalg.norm(points, axis=1) - 1.0

    def _closest_point(self, points):
        r = np.linalg.norm(points, axis=1)
        return ClosestPoints(points / r[:, None], np.abs(r - 1), np.full(len(r), -1))

    def bounds(self):
        return np.array([[-1.0] * 3, [1.0] * 3])


def test_shape_defaults_and_empty_batches():
    ball = _Ball()
    assert ball.contains([0.1, 0, 0]) and not ball.contains([2.0, 0, 0])
    assert ball.contains([[0, 0, 0.5], [0, 0, 1.0]]).tolist() == [True, False]
    assert ball.contains(np.zeros((0, 3))).shape == (0,)
    assert ball.signed_distance(np.zeros((0, 3))).shape == (0,)
    cp = ball.closest_point(np.zeros((0, 3)))
    assert cp.point.shape == (0, 3) and cp.index.dtype == np.intp
    assert ball.intersect_segments(np.zeros((0, 3)), np.zeros((0, 3))).t.shape == (0,)
    assert ball.normal(np.zeros((0, 3))).shape == (0, 3)
    assert float(ball.signed_distance([0, 3, 0])) == 2.0
    assert "Ball" in repr(ball)
