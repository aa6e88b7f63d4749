"""The one place that fixes the grid convention of the whole project.

World frame: x east, y north, z up. A grid array ``a[row, col]`` has rows along +y and columns
along +x, and row 0 lies at the southern edge (MuJoCo's hfield order). The cell ``(r, c)`` of
size ``h`` on a grid whose south-west corner is ``(x0, y0)`` has its centre at
``(x0 + (c + 1/2) h, y0 + (r + 1/2) h)``.

Elevation samples of a :class:`learch.world.world.World` follow the same rule with ``h`` equal to
the world's resolution: sample ``(r, c)`` is the height at the centre of its square.
"""

from __future__ import annotations

import math

import numpy as np

from learch.checks import check_length
from learch.errors import InputError

__all__ = [
    "cell_centers",
    "cells_to_xy",
    "check_cell_size",
    "check_cells",
    "disc_window",
    "first_outside",
    "inside",
    "xy_to_cells",
]


def check_cell_size(cell_size: float, name: str = "cell_size") -> float:
    """Return ``cell_size`` (or a resolution) as a float in ``(0, MAX_LENGTH_M]`` metres.

    A real number only: booleans, strings and ``None`` are refused, not converted (see
    :func:`learch.checks.check_length`, which this is).

    Raises
    ------
    InputError
        Naming ``name``, the value and the allowed range.

    Examples
    --------
    >>> check_cell_size(4)
    4.0
    >>> check_cell_size(True, "resolution")
    Traceback (most recent call last):
    ...
    learch.errors.InputError: resolution must be a finite number > 0 m, got True; at most 1e+06 m
    """
    return check_length(cell_size, name)


def check_cells(
    cells: np.ndarray,
    name: str = "cells",
    shape: tuple[int, int] | None = None,
    min_cells: int = 1,
) -> np.ndarray:
    """Validate ``(K >= min_cells, 2)`` ``(row, col)`` cells and return them as int64.

    The one check of grid cells (paths, path ends, metrics' paths): an array of an integer
    dtype only, so that neither floats (integral or not) nor booleans pass; with ``shape``,
    every cell must lie on that grid (:func:`inside`). A batch of queries may be empty
    (``min_cells=0``); a path may not.

    Examples
    --------
    >>> check_cells([[0, 1], [1, 1]], shape=(2, 2)).tolist()
    [[0, 1], [1, 1]]
    >>> check_cells(np.array([[0.0, 1.0]]), "planned")
    Traceback (most recent call last):
    ...
    learch.errors.InputError: planned must hold integers (row, col), got dtype float64
    """
    try:
        arr = np.asarray(cells)
    except (TypeError, ValueError):  # a ragged sequence
        raise InputError(
            f"{name} must be a (K >= {min_cells}, 2) array of (row, col) integers"
        ) from None
    if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < min_cells:
        raise InputError(
            f"{name} must be a (K >= {min_cells}, 2) array of (row, col), got {arr.shape}"
        )
    if arr.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    if arr.dtype.kind not in "iu":
        raise InputError(f"{name} must hold integers (row, col), got dtype {arr.dtype}")
    if arr.dtype.kind == "u" and int(arr.max()) > np.iinfo(np.int64).max:
        raise InputError(f"{name} holds cells beyond 2**63 - 1")
    arr = arr.astype(np.int64)
    if shape is not None:
        i = first_outside(arr, shape)
        if i is not None:
            rows, cols = int(shape[0]), int(shape[1])
            raise InputError(
                f"{name}[{i}] = {tuple(arr[i].tolist())} lies outside the {rows}x{cols} grid"
            )
    return arr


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
    :func:`inside`. A point too far away for an int64 cell index (or NaN) maps to a cell of index
    ``-2**52`` or ``2**52``, outside every grid, without a warning.

    Examples
    --------
    >>> xy_to_cells(np.array([[102.0, 2.0], [110.0, 7.9]]), 4.0, (100.0, 0.0)).tolist()
    [[0, 0], [1, 2]]
    >>> bool(inside(xy_to_cells(np.array([np.nan, 1e300]), 4.0), (10, 10)))
    False
    """
    h = check_cell_size(cell_size)
    xy = np.asarray(xy, dtype=np.float64)
    far = float(2**52)
    with np.errstate(over="ignore", invalid="ignore"):
        col = np.floor((xy[..., 0] - origin[0]) / h)
        row = np.floor((xy[..., 1] - origin[1]) / h)
        rc = np.stack([row, col], axis=-1)
        rc = np.clip(np.nan_to_num(rc, nan=-far, posinf=far, neginf=-far), -far, far)
    return rc.astype(np.int64)


def inside(cells: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Boolean mask of the ``(..., 2)`` ``(row, col)`` cells that lie on a grid of ``shape``.

    The one inside-the-grid test: ``0 <= row < R`` and ``0 <= col < C``.

    Examples
    --------
    >>> inside(np.array([[0, 0], [2, 1], [-1, 0]]), (2, 2)).tolist()
    [True, False, False]
    """
    cells = np.asarray(cells)
    return (
        (cells[..., 0] >= 0)
        & (cells[..., 0] < shape[0])
        & (cells[..., 1] >= 0)
        & (cells[..., 1] < shape[1])
    )


def first_outside(cells: np.ndarray, shape: tuple[int, int]) -> int | None:
    """Index of the first of ``(K, 2)`` cells that is not :func:`inside` ``shape``, or None.

    Examples
    --------
    >>> first_outside(np.array([[0, 0], [0, 5]]), (2, 2))
    1
    """
    out = np.flatnonzero(~inside(cells, shape))
    return int(out[0]) if out.size else None


def disc_window(
    centre: tuple[float, float],
    radius: float,
    resolution: float,
    origin: tuple[float, float],
    shape: tuple[int, int],
) -> tuple[slice, slice, np.ndarray, np.ndarray] | None:
    """The samples of a grid whose centres fall in a disc's bounding box, or None if none do.

    Sample ``(r, c)`` has its centre at ``origin + ((c + 1/2) h, (r + 1/2) h)``. Returns the
    row and column slices and the centres' ``ys`` and ``xs`` (m) along them.

    >>> rows, cols, ys, xs = disc_window((1.0, 1.0), 0.5, 0.5, (0.0, 0.0), (4, 4))
    >>> rows, cols, xs.tolist()
    (slice(1, 3, None), slice(1, 3, None), [0.75, 1.25])
    """
    px, py = centre
    x0, y0 = origin
    h = resolution
    c0 = max(math.ceil((px - radius - x0) / h - 0.5), 0)
    c1 = min(math.floor((px + radius - x0) / h - 0.5) + 1, shape[1])
    r0 = max(math.ceil((py - radius - y0) / h - 0.5), 0)
    r1 = min(math.floor((py + radius - y0) / h - 0.5) + 1, shape[0])
    if c0 >= c1 or r0 >= r1:
        return None
    xs = x0 + (np.arange(c0, c1) + 0.5) * h
    ys = y0 + (np.arange(r0, r1) + 0.5) * h
    return slice(r0, r1), slice(c0, c1), ys, xs
