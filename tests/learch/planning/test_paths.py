import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from learch.errors import InputError
from learch.planning.paths import (
    cells_to_polyline,
    check_path,
    path_cost,
    polyline_to_cells,
    visitation,
)

STEPS = np.array([[-1, -1], [-1, 0], [-1, 1], [0, -1], [0, 1], [1, -1], [1, 0], [1, 1]])


def _assert_contiguous(cells):
    step = np.abs(np.diff(cells, axis=0))
    assert np.all(step.max(axis=1) == 1), "8-connected, with no repeated consecutive cell"


def test_rasterise_hand_cases():
    # A shallow line: one diagonal step where the row changes.
    got = polyline_to_cells(np.array([[0.5, 0.5], [4.5, 1.5]]), 1.0)
    assert got.tolist() == [[0, 0], [0, 1], [1, 2], [1, 3], [1, 4]]
    # A vertex that stays in its cell adds nothing; a return trip is kept.
    xy = np.array([[2.0, 2.0], [3.0, 3.0], [10.0, 2.0], [2.0, 2.0]])
    assert polyline_to_cells(xy, 4.0).tolist() == [[0, 0], [0, 1], [0, 2], [0, 1], [0, 0]]
    # Origin and cell size are respected.
    assert polyline_to_cells(np.array([[101.0, -9.0]]), 4.0, (100.0, -10.0)).tolist() == [[0, 0]]


@settings(max_examples=80, deadline=None)
@given(
    pts=st.lists(st.tuples(st.floats(0.0, 99.99), st.floats(0.0, 79.99)), min_size=1, max_size=12),
    cell_size=st.sampled_from([1.0, 2.5, 4.0]),
)
def test_rasterisation_is_8_connected_without_repeats(pts, cell_size):
    xy = np.array(pts, dtype=np.float64)
    cells = polyline_to_cells(xy, cell_size, (0.0, 0.0))
    _assert_contiguous(cells)
    vertex_cells = np.floor(xy[:, ::-1] / cell_size).astype(int)
    assert tuple(cells[0]) == tuple(vertex_cells[0]) and tuple(cells[-1]) == tuple(vertex_cells[-1])
    # Every vertex's cell is on the rasterised path.
    on_path = {tuple(c) for c in cells.tolist()}
    assert all(tuple(v) in on_path for v in vertex_cells.tolist())


@settings(max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    k=st.integers(1, 60),
    origin=st.tuples(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4)),
    cell_size=st.sampled_from([0.5, 1.0, 3.7, 4.0]),
)
def test_cells_polyline_round_trip(seed, k, origin, cell_size):
    rng = np.random.default_rng(seed)
    cells = np.cumsum(np.vstack([[[20, 20]], STEPS[rng.integers(0, 8, size=k - 1)]]), axis=0)
    xy = cells_to_polyline(cells, cell_size, origin)
    assert xy.shape == (k, 2) and xy.dtype == np.float64
    back = polyline_to_cells(xy, cell_size, origin)
    np.testing.assert_array_equal(back, cells)


def test_cells_to_polyline_centres():
    xy = cells_to_polyline(np.array([[0, 0], [1, 1], [1, 2]]), 4.0, (-8.0, 100.0))
    assert xy.tolist() == [[-6.0, 102.0], [-2.0, 106.0], [2.0, 106.0]]


def test_bad_inputs():
    with pytest.raises(InputError, match=r"xy\[1\].*outside the 3x3 grid"):
        polyline_to_cells(np.array([[1.0, 1.0], [13.0, 1.0]]), 4.0, shape=(3, 3))
    with pytest.raises(InputError, match="NaN"):
        polyline_to_cells(np.array([[1.0, np.nan]]), 4.0)
    with pytest.raises(InputError, match=r"\(K >= 1, 2\)"):
        polyline_to_cells(np.zeros((0, 2)), 4.0)
    with pytest.raises(InputError, match=r"cells\[0\] -> cells\[1\]"):
        check_path(np.array([[0, 0], [0, 2]]))
    with pytest.raises(InputError, match=r"cells\[1\] -> cells\[2\]"):
        check_path(np.array([[0, 0], [0, 1], [0, 1]]))
    with pytest.raises(InputError, match="outside the 2x2 grid"):
        visitation(np.array([[0, 0], [2, 1]]), (2, 2))
    with pytest.raises(InputError, match="integers"):
        check_path(np.array([[0.0, 0.0]]))


def test_visitation_and_path_cost_exact():
    cells = np.array([[0, 0], [1, 1], [1, 2], [0, 2]])
    vis = visitation(cells, (2, 3), cell_size=2.0)
    d = np.sqrt(2.0)
    expected = np.array([[d, 0.0, 1.0], [0.0, d + 1.0, 2.0]])
    np.testing.assert_allclose(vis, expected, rtol=1e-15)
    cost = np.array([[1.0, 5.0, 2.0], [7.0, 3.0, 4.0]])
    # 2*sqrt2*(1+3)/2 + 2*(3+4)/2 + 2*(4+2)/2
    assert path_cost(cost, cells, 2.0) == pytest.approx(4 * d + 7.0 + 6.0, rel=1e-15)
    assert (vis * cost).sum() == pytest.approx(path_cost(cost, cells, 2.0), rel=1e-15)
    cost[1, 2] = np.inf
    assert path_cost(cost, cells, 2.0) == np.inf
    assert visitation(np.array([[1, 1]]), (2, 3)).sum() == 0.0
