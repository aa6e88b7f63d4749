"""Grid paths: their cost, their visitation, and the round trip to polylines in metres.

A grid path is a ``(K, 2)`` int64 array of ``(row, col)`` cells in which every step goes to one
of the 8 neighbours and no cell repeats the one before it. Steps are ``cell_size`` long when
straight and ``sqrt(2) * cell_size`` when diagonal, and a step ``a -> b`` costs
``len * (C(a) + C(b)) / 2`` (the convention of :mod:`learch.planning.planner`).
"""

from __future__ import annotations

import numpy as np

from learch.checks import MAX_SAMPLES, check_polyline
from learch.errors import InputError
from learch.grid import cells_to_xy, check_cell_size, check_cells, first_outside, xy_to_cells

__all__ = ["cells_to_polyline", "check_path", "path_cost", "polyline_to_cells", "visitation"]


def check_path(cells: np.ndarray, shape: tuple[int, int] | None = None) -> np.ndarray:
    """Validate a grid path and return it as ``(K, 2)`` int64.

    Raises :class:`InputError` if ``cells`` is not ``(K >= 1, 2)`` integers, leaves a grid of
    ``shape`` (both :func:`learch.grid.check_cells`), or has a step that is not to one of the 8
    neighbours (a repeat or a jump).
    """
    arr = check_cells(cells, "cells", shape)
    step = np.abs(np.diff(arr, axis=0))
    bad = np.flatnonzero((step.max(axis=1, initial=0) != 1) if len(step) else [])
    if bad.size:
        i = int(bad[0])
        raise InputError(
            f"cells[{i}] -> cells[{i + 1}] ({tuple(arr[i].tolist())} -> "
            f"{tuple(arr[i + 1].tolist())}) is not a step to one of the 8 neighbours"
        )
    return arr


def _step_lengths(cells: np.ndarray, cell_size: float) -> np.ndarray:
    step = np.abs(np.diff(cells, axis=0))
    return np.where((step[:, 0] == 1) & (step[:, 1] == 1), np.sqrt(2.0), 1.0) * cell_size


def visitation(cells: np.ndarray, shape: tuple[int, int], cell_size: float = 1.0) -> np.ndarray:
    """Each cell's visitation by a path: the half-lengths of the path's steps that touch it.

    ``(visitation(cells, C.shape, h) * C).sum() == path_cost(C, cells, h)`` for passable ``C``;
    this is the quantity the LEARCH functional gradient needs (docs/formulation.md §2).

    Parameters
    ----------
    cells : (K, 2) int
        A grid path.
    shape : (int, int)
        ``(R, C)`` of the grid.
    cell_size : float
        Metres per cell.

    Returns
    -------
    (R, C) float64, metres

    Examples
    --------
    >>> visitation(np.array([[0, 0], [0, 1], [1, 2]]), (2, 3)).round(3).tolist()
    [[0.5, 1.207, 0.0], [0.0, 0.0, 0.707]]
    """
    h = check_cell_size(cell_size)
    cells = check_path(cells, shape)
    rows, cols = int(shape[0]), int(shape[1])
    flat = cells[:, 0] * cols + cells[:, 1]
    half = 0.5 * _step_lengths(cells, h)
    counts = np.bincount(flat[:-1], weights=half, minlength=rows * cols)
    counts += np.bincount(flat[1:], weights=half, minlength=rows * cols)
    return counts.reshape(rows, cols)


def path_cost(cost: np.ndarray, cells: np.ndarray, cell_size: float = 1.0) -> float:
    """Cost of a grid path under any cost grid: ``sum(len * (C(a) + C(b)) / 2)`` over its steps.

    Returns ``inf`` if the path enters an impassable cell (cost not finite or ``<= 0``).

    Examples
    --------
    >>> path_cost(np.array([[1.0, 3.0]]), np.array([[0, 0], [0, 1]]), cell_size=2.0)
    4.0
    """
    h = check_cell_size(cell_size)
    cost = np.asarray(cost, dtype=np.float64)
    if cost.ndim != 2:
        raise InputError(f"cost must be a 2-D (R, C) array, got shape {cost.shape}")
    cells = check_path(cells, cost.shape)
    values = cost[cells[:, 0], cells[:, 1]]
    if not np.all(np.isfinite(values) & (values > 0)):
        return float("inf")
    return float(np.sum(_step_lengths(cells, h) * 0.5 * (values[:-1] + values[1:])))


def cells_to_polyline(
    cells: np.ndarray, cell_size: float, origin: tuple[float, float] = (0.0, 0.0)
) -> np.ndarray:
    """The cell centres of a grid path as a ``(K, 2)`` float64 polyline ``(x, y)`` in metres.

    Examples
    --------
    >>> cells_to_polyline(np.array([[0, 0], [1, 1]]), 4.0, (10.0, 0.0)).tolist()
    [[12.0, 2.0], [16.0, 6.0]]
    """
    return cells_to_xy(check_path(cells), cell_size, origin)


def polyline_to_cells(
    xy: np.ndarray,
    cell_size: float,
    origin: tuple[float, float] = (0.0, 0.0),
    shape: tuple[int, int] | None = None,
) -> np.ndarray:
    """Rasterise a polyline in metres into a contiguous 8-connected grid path.

    Each vertex is snapped to the cell that holds it (:func:`learch.grid.xy_to_cells`) and
    consecutive vertex cells are joined by a digital straight line (exact integer Bresenham:
    ``a + round(k (b - a) / n)``, ``n = max |b - a|``). Every step of the result goes to one of
    the 8 neighbours and no cell repeats the one before it. Cell centres of a grid path map back to
    exactly that path, so ``polyline_to_cells(cells_to_polyline(p, h, o), h, o) == p``.

    Parameters
    ----------
    xy : (K, 2) float, metres
        Vertices ``(x, y)``, K >= 1, finite.
    cell_size : float
        Metres per cell.
    origin : (float, float)
        South-west corner of the grid, metres.
    shape : (int, int), optional
        When given, every vertex must lie on a grid of this shape.

    Returns
    -------
    (M, 2) int64
        ``(row, col)`` cells.

    Examples
    --------
    >>> polyline_to_cells(np.array([[0.5, 0.5], [3.5, 1.5]]), 1.0).tolist()
    [[0, 0], [0, 1], [1, 2], [1, 3]]
    """
    xy = check_polyline(xy, "xy", min_points=1)
    vertex = xy_to_cells(xy, cell_size, origin)
    if shape is not None:
        rows, cols = int(shape[0]), int(shape[1])
        i = first_outside(vertex, shape)
        if i is not None:
            raise InputError(
                f"xy[{i}] = {tuple(xy[i].tolist())} m lies outside the {rows}x{cols} grid of "
                f"{cell_size} m cells at origin {tuple(origin)}"
            )
    d = np.diff(vertex, axis=0)
    n = np.abs(d).max(axis=1, initial=0) if len(d) else np.zeros(0, dtype=np.int64)
    if n.sum(dtype=np.float64) > MAX_SAMPLES:
        raise InputError(
            f"xy rasterises to {n.sum(dtype=np.float64):.4g} cells of {cell_size} m, more than "
            f"{MAX_SAMPLES}"
        )
    keep = n > 0
    a, d, n = vertex[:-1][keep], d[keep], n[keep]
    seg = np.repeat(np.arange(len(n)), n)
    k = np.arange(seg.size) - np.repeat(np.cumsum(n) - n, n) + 1
    nn = n[seg][:, None]
    steps = a[seg] + (2 * k[:, None] * d[seg] + nn) // (2 * nn)
    return np.concatenate([vertex[:1], steps.reshape(-1, 2)]).astype(np.int64)
