"""The one place that fixes the grid convention of the whole project.

World frame: x east, y north, z up. A grid array ``a[row, col]`` has rows along +y and columns
along +x, and row 0 lies at the southern edge (MuJoCo's hfield order). The cell ``(r, c)`` of
size ``h`` on a grid whose south-west corner is ``(x0, y0)`` has its centre at
``(x0 + (c + 1/2) h, y0 + (r + 1/2) h)``.

Elevation samples of a :class:`learch.world.world.World` follow the same rule with ``h`` equal to
the
world's resolution: sample ``(r, c)`` is the height at the centre of its square.
"""

from __future__ import annotations

import numpy as np

from learch.errors import InputError


def check_cell_size(cell_size: float, name: str = "cell_size") -> float:
    """Return ``cell_size`` as a float, or raise :class:`InputError` if it is not > 0 m."""
    value = float(cell_size)
    if not np.isfinite(value) or value <= 0:
        raise InputError(f"{name} must be a finite number > 0 m, got {cell_size!r}")
    return value


def cell_centers(
    shape: tuple[int, int], cell_size: float, origin: tuple[float, float] = (0.0, 0.0)
) -> tuple[np.ndarray, np.ndarray]:
    """Centres of every cell of a grid.

    Parameters
    ----------
    shape : (int, int)
        Rows and columns of the grid.
    cell_size : float
        Edge length of a square cell, metres.
    origin : (float, float)
        South-west corner ``(x0, y0)`` of the grid, metres.

    Returns
    -------
    x, y : (R, C) float64, metres
        Easting and northing of each cell centre.

    Examples
    --------
    >>> x, y = cell_centers((2, 3), 4.0)
    >>> x[0].tolist(), y[:, 0].tolist()
    ([2.0, 6.0, 10.0], [2.0, 6.0])
    """
    h = check_cell_size(cell_size)
    rows, cols = int(shape[0]), int(shape[1])
    xs = origin[0] + (np.arange(cols) + 0.5) * h
    ys = origin[1] + (np.arange(rows) + 0.5) * h
    return np.meshgrid(xs, ys)


def cells_to_xy(
    cells: np.ndarray, cell_size: float, origin: tuple[float, float] = (0.0, 0.0)
) -> np.ndarray:
    """Map ``(..., 2)`` integer ``(row, col)`` cells to ``(..., 2)`` ``(x, y)`` centres in metres.

    Examples
    --------
    >>> cells_to_xy(np.array([[0, 0], [1, 2]]), 4.0, (100.0, 0.0)).tolist()
    [[102.0, 2.0], [110.0, 6.0]]
    """
    h = check_cell_size(cell_size)
    cells = np.asarray(cells)
    x = origin[0] + (cells[..., 1] + 0.5) * h
    y = origin[1] + (cells[..., 0] + 0.5) * h
    return np.stack([x, y], axis=-1).astype(np.float64)


def xy_to_cells(
    xy: np.ndarray, cell_size: float, origin: tuple[float, float] = (0.0, 0.0)
) -> np.ndarray:
    """Map ``(..., 2)`` ``(x, y)`` metres to the ``(..., 2)`` ``(row, col)`` cells holding them.

    Points on a shared edge go to the cell to the north or east. No bounds check is made: see
    :func:`inside`.

    Examples
    --------
    >>> xy_to_cells(np.array([[102.0, 2.0], [110.0, 7.9]]), 4.0, (100.0, 0.0)).tolist()
    [[0, 0], [1, 2]]
    """
    h = check_cell_size(cell_size)
    xy = np.asarray(xy, dtype=np.float64)
    col = np.floor((xy[..., 0] - origin[0]) / h)
    row = np.floor((xy[..., 1] - origin[1]) / h)
    return np.stack([row, col], axis=-1).astype(np.int64)


def inside(cells: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Boolean mask of the ``(..., 2)`` ``(row, col)`` cells that lie on a grid of ``shape``."""
    cells = np.asarray(cells)
    return (
        (cells[..., 0] >= 0)
        & (cells[..., 0] < shape[0])
        & (cells[..., 1] >= 0)
        & (cells[..., 1] < shape[1])
    )
