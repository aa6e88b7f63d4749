import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from learch.errors import InputError
from learch.grid import cell_centers, cells_to_xy, inside, xy_to_cells


def test_cell_centre_convention_row0_south():
    x, y = cell_centers((3, 2), 4.0, origin=(10.0, 20.0))
    assert x.shape == (3, 2)
    assert x[0, 0] == 12.0 and y[0, 0] == 22.0
    assert x[0, 1] == 16.0 and y[2, 0] == 30.0


@given(
    st.integers(-50, 50),
    st.integers(-50, 50),
    st.floats(0.1, 10.0),
    st.floats(-1e3, 1e3),
    st.floats(-1e3, 1e3),
)
def test_cells_xy_round_trip(r, c, h, x0, y0):
    cells = np.array([[r, c]])
    back = xy_to_cells(cells_to_xy(cells, h, (x0, y0)), h, (x0, y0))
    assert back.tolist() == cells.tolist()


def test_inside_mask():
    cells = np.array([[0, 0], [-1, 0], [2, 3], [1, 4]])
    assert inside(cells, (3, 4)).tolist() == [True, False, True, False]


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_cell_size(bad):
    with pytest.raises(InputError, match="cell_size"):
        cell_centers((2, 2), bad)
