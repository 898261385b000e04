"""Issue 16: LevelSet grids that do not fit, and validation of reinitialize's arguments."""

import numpy as np
import pytest

import geom
from geom import levelset


def sphere_level_set():
    return geom.LevelSet.from_shape(geom.Sphere([0.0, 0.0, 0.0], 0.5), [[-1.0] * 3, [1.0] * 3],
                                    0.25)


@pytest.mark.parametrize("spacing", [1e-300, 1e-100, 1e-3])
def test_from_shape_rejects_grids_over_the_budget_with_their_size(spacing):
    # 1e-300 used to wrap around in an integer and build a 2 x 2 x 2 grid in one corner
    with pytest.raises(ValueError, match=r"spacing .* nodes .* budget"):
        geom.LevelSet.from_shape(geom.Sphere([0.0, 0.0, 0.0], 1.0), [[-1.0] * 3, [1.0] * 3],
                                 spacing)


def test_from_shape_rejects_a_grid_whose_extent_overflows():
    with pytest.raises(ValueError, match="nodes"):
        geom.LevelSet.from_shape(geom.Sphere([0.0, 0.0, 0.0], 1.0),
                                 [[-1e308] * 3, [1e308] * 3], 1.0)


def test_from_shape_accepts_a_grid_at_the_budget(monkeypatch):
    # the budget is the only limit: 5 x 5 x 5 = 125 nodes pass a budget of 125, fail at 124
    shape, box = geom.Sphere([0.0, 0.0, 0.0], 0.5), [[-1.0] * 3, [1.0] * 3]
    monkeypatch.setattr(levelset, "MAX_NODES", 125)
    assert geom.LevelSet.from_shape(shape, box, 0.5).shape == (5, 5, 5)
    monkeypatch.setattr(levelset, "MAX_NODES", 124)
    with pytest.raises(ValueError, match="5 x 5 x 5 = 125 nodes"):
        geom.LevelSet.from_shape(shape, box, 0.5)


@pytest.mark.parametrize("max_rounds", [-1, 0, 2.5, True, "3", None])
def test_reinitialize_rejects_bad_max_rounds(max_rounds):
    with pytest.raises(ValueError, match="max_rounds"):
        sphere_level_set().reinitialize(max_rounds=max_rounds)


@pytest.mark.parametrize("tolerance", [np.nan, -1.0, np.inf, "small"])
def test_reinitialize_rejects_bad_tolerance(tolerance):
    with pytest.raises(ValueError, match="tolerance"):
        sphere_level_set().reinitialize(tolerance=tolerance)


def test_reinitialize_still_accepts_good_arguments():
    level_set = sphere_level_set()
    again = level_set.reinitialize(max_rounds=np.int64(3), tolerance=0.0)
    assert np.array_equal(np.sign(again.values), np.sign(level_set.values))
