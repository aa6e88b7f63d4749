"""The 8-connected grid planner: Dijkstra / A*, loss-augmented planning and many queries at once.

Conventions
-----------
- A path is a ``(K, 2)`` int64 array of ``(row, col)`` cells from the start to the goal; each step
  goes to one of the 8 neighbours. Grid axes follow :mod:`learch.grid`.
- Edge cost (``skimage.graph.MCP_Geometric``'s convention, docs/formulation.md §2): the step between
  neighbouring cells ``a -> b`` costs ``len(a, b) * (C(a) + C(b)) / 2``, where ``len`` is
  ``cell_size`` for a straight step and ``sqrt(2) * cell_size`` for a diagonal one. A path's cost
  is the sum over its steps; a one-cell path costs 0.
- **Impassable cells**: a cost that is not finite (``inf``, ``nan``) or that is ``<= 0`` marks a
  cell the planner never enters. A start or goal on such a cell, or outside the grid, is an
  :class:`~learch.errors.InputError`.
- **Diagonal steps** go only between passable cells whose two shared straight neighbours are
  passable too, so a path never slips through the corner between two impassable cells (a robot
  would drive over them). ``cut_corners=True`` drops that rule, as ``MCP_Geometric`` does.
- **No path**: when no chain of passable cells joins start and goal, :func:`plan` raises
  :class:`~learch.errors.NoPathError`; it never returns a partial path.
- **Loss-augmented planning** (docs/formulation.md §2): with a loss field ``L`` and a margin ``λ``
  the planner minimises over the augmented cost ``max(C - λ L, ε)`` on the passable cells
  (impassable ones stay impassable). ``ε`` defaults to ``1e-3`` times the mean passable cost, so the
  clamp scales with the cost map. The returned ``total_cost`` is then the path's cost under the
  *augmented* cost; :func:`path_cost` evaluates any path under any cost map.
- A* (``heuristic=True``) uses the octile distance times the smallest passable (augmented) cost
  times ``cell_size``: admissible and consistent, so it returns Dijkstra's optimal cost. Among
  equally cheap paths the two may pick different ones.

The search runs in compiled, GIL-free numba kernels (:mod:`learch.planning._kernels`); they are
cached on disk, so only the first process on a machine pays the compile time (a few seconds).
"""

from __future__ import annotations

import functools
import os
from concurrent.futures import ThreadPoolExecutor
from typing import Literal

import numpy as np

from learch.errors import InputError, NoPathError
from learch.grid import check_cell_size, check_cells, first_outside
from learch.planning import _kernels as _k
from learch.planning.paths import cells_to_polyline, path_cost, polyline_to_cells, visitation

__all__ = [
    "cells_to_polyline",
    "default_eps",
    "path_cost",
    "plan",
    "plan_many",
    "polyline_to_cells",
    "visitation",
]

_EPS_FRACTION = 1e-3
_NO_LOSS = np.zeros((1, 1, 1))
_NO_MARKS = np.zeros((1, 0))
_MAX_LANDMARKS = 64


def _as_cost(cost: np.ndarray) -> np.ndarray:
    cost = np.ascontiguousarray(cost, dtype=np.float64)
    if cost.ndim != 2 or cost.size == 0:
        raise InputError(f"cost must be a non-empty 2-D (R, C) array, got shape {cost.shape}")
    if cost.size >= 2**31:
        raise InputError(f"cost has {cost.size} cells; the planner handles fewer than 2**31")
    return cost


def _passable(values: np.ndarray) -> np.ndarray:
    return np.isfinite(values) & (values > 0)


def default_eps(cost: np.ndarray) -> float:
    """The default clamp ``ε`` of loss-augmented planning: 1e-3 × the mean passable cost.

    Examples
    --------
    >>> default_eps(np.array([[1.0, 3.0], [np.inf, 0.0]]))
    0.002
    """
    cost = np.asarray(cost, dtype=np.float64)
    ok = _passable(cost)
    if not ok.any():
        raise InputError("cost has no passable cell (every cost is <= 0 or not finite)")
    return float(_EPS_FRACTION * cost[ok].mean())


def _check_margin_eps(margin: float, eps: float | None, cost: np.ndarray) -> tuple[float, float]:
    margin = float(margin)
    if not np.isfinite(margin) or margin < 0:
        raise InputError(f"margin must be a finite number >= 0, got {margin!r}")
    eps = default_eps(cost) if eps is None else float(eps)
    if not np.isfinite(eps) or eps <= 0:
        raise InputError(f"eps must be a finite number > 0, got {eps!r}")
    return margin, eps


def _as_loss(loss: np.ndarray, cost: np.ndarray, n_queries: int | None) -> np.ndarray:
    """Validate a loss field and return it as a C-contiguous (L, R, C) float64 array."""
    loss = np.ascontiguousarray(loss, dtype=np.float64)
    if loss.shape == cost.shape:
        loss = loss[None]
    elif not (n_queries is not None and loss.shape == (n_queries, *cost.shape)):
        allowed = f"{cost.shape}" + ("" if n_queries is None else f" or {(n_queries, *cost.shape)}")
        raise InputError(f"loss must have shape {allowed}, got {loss.shape}")
    if not np.all(np.isfinite(loss)):
        raise InputError("loss must be finite everywhere; it holds NaN or infinite values")
    return loss


def _as_cells(cells: np.ndarray, name: str) -> np.ndarray:
    """``(row, col)`` query cells as ``(K, 2)`` int64; one cell may be given as a pair."""
    try:
        arr = np.asarray(cells)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be (row, col) cells of integers, got {cells!r}") from None
    return check_cells(arr[None] if arr.ndim == 1 else arr, name, min_cells=0)


def _check_endpoints(cost: np.ndarray, cells: np.ndarray, name: str) -> np.ndarray:
    """Flat node indices of ``cells``; raises InputError naming ``name`` and the query index."""
    rows, cols = cost.shape
    which = (lambda i: name) if len(cells) == 1 else (lambda i: f"{name}[{i}]")
    i = first_outside(cells, cost.shape)
    if i is not None:
        raise InputError(
            f"{which(i)} {tuple(cells[i].tolist())} lies outside the grid: rows must be in "
            f"[0, {rows - 1}] and cols in [0, {cols - 1}]"
        )
    r, c = cells[:, 0], cells[:, 1]
    values = cost[r, c]
    bad = np.flatnonzero(~_passable(values))
    if bad.size:
        i = int(bad[0])
        raise InputError(
            f"{which(i)} {tuple(cells[i].tolist())} is on an impassable cell (cost "
            f"{float(values[i])!r}); costs must be finite and > 0"
        )
    return r * cols + c


def _endpoint(cost: np.ndarray, cell, name: str) -> np.ndarray:
    """The flat node index, as a (1,) int64 array, of one checked ``(row, col)`` cell."""
    # The common case in a few scalar operations (a 50 x 50 query takes tens of microseconds);
    # anything else, and every error, goes through the full checks below.
    pair = None
    if isinstance(cell, tuple | list) and len(cell) == 2:
        if all(isinstance(v, int | np.integer) and not isinstance(v, bool) for v in cell):
            pair = cell
    elif isinstance(cell, np.ndarray) and cell.shape == (2,) and cell.dtype.kind in "iu":
        pair = cell
    if pair is not None:
        r, c = int(pair[0]), int(pair[1])
        rows, cols = cost.shape
        if 0 <= r < rows and 0 <= c < cols and 0.0 < cost[r, c] < np.inf:
            return np.array([r * cols + c], dtype=np.int64)
    try:
        shape = np.shape(cell)
    except (TypeError, ValueError):  # a ragged sequence
        shape = None
    if shape != (2,):
        raise InputError(f"{name} must be one (row, col) cell of integers, got {cell!r}")
    return _check_endpoints(cost, _as_cells(cell, name), name)


@functools.cache
def _pool(workers: int) -> ThreadPoolExecutor:
    """One long-lived thread pool per worker count, so small batches do not pay thread start-up."""
    return ThreadPoolExecutor(max_workers=workers, thread_name_prefix="learch-plan")


def _run(cost, loss, per_query, has_loss, margin, eps, cut, s, g, h, heuristic, marks=_NO_MARKS):
    totals, status, nodes, offsets = _k.plan_batch(
        cost, loss, per_query, has_loss, margin, eps, cut, s, g, h, heuristic, marks
    )
    rc = np.empty((len(nodes), 2), dtype=np.int64)
    np.divmod(nodes, cost.shape[1], out=(rc[:, 0], rc[:, 1]))
    return [
        (rc[offsets[q] : offsets[q + 1]], float(totals[q])) if status[q] == _k.STATUS_OK else None
        for q in range(len(s))
    ]


def plan(
    cost: np.ndarray,
    start: tuple[int, int] | np.ndarray,
    goal: tuple[int, int] | np.ndarray,
    cell_size: float = 1.0,
    *,
    loss: np.ndarray | None = None,
    margin: float = 1.0,
    eps: float | None = None,
    heuristic: bool = True,
    cut_corners: bool = False,
) -> tuple[np.ndarray, float]:
    """The cheapest 8-connected path from ``start`` to ``goal`` on a cost grid.

    Parameters
    ----------
    cost : (R, C) float
        Cost per unit length of each cell; not finite or ``<= 0`` means impassable.
    start, goal : (row, col) int
        End cells; must be inside the grid and passable.
    cell_size : float
        Edge length of a cell, metres; scales every step (and ``total_cost``).
    loss : (R, C) float, optional
        Loss field ``L`` (finite; 0 on the example path, up to 1 away from it). When given, the
        search runs on ``max(cost - margin * loss, eps)``.
    margin : float
        The margin scale ``λ >= 0`` that multiplies ``loss``.
    eps : float, optional
        Lower clamp of the augmented cost, > 0; default :func:`default_eps` of ``cost``.
    heuristic : bool
        A* with the octile heuristic (True) or plain Dijkstra (False); same optimal cost.
    cut_corners : bool
        Allow a diagonal step past an impassable straight neighbour (MCP_Geometric's rule).
        By default a diagonal step needs both cells it passes between to be passable.

    Returns
    -------
    cells : (K, 2) int64
        ``(row, col)`` cells from ``start`` to ``goal`` inclusive.
    total_cost : float
        The path's cost (cost units × metres); under the augmented cost when ``loss`` is given.

    Raises
    ------
    InputError
        Bad shapes or values, or ``start``/``goal`` outside the grid or on an impassable cell.
    NoPathError
        No chain of passable cells joins ``start`` and ``goal``.

    Examples
    --------
    >>> cost = np.array([[1.0, 1.0, 1.0], [np.inf, np.inf, 1.0], [1.0, 1.0, 1.0]])
    >>> cells, total = plan(cost, (0, 0), (2, 0))
    >>> cells.tolist(), total
    ([[0, 0], [0, 1], [0, 2], [1, 2], [2, 2], [2, 1], [2, 0]], 6.0)
    >>> cells, total = plan(cost, (0, 0), (2, 0), cut_corners=True)
    >>> cells.tolist(), round(total, 6)
    ([[0, 0], [0, 1], [1, 2], [2, 1], [2, 0]], 4.828427)
    """
    cost = _as_cost(cost)
    h = check_cell_size(cell_size)
    s = _endpoint(cost, start, "start")
    g = _endpoint(cost, goal, "goal")
    has_loss = loss is not None
    margin, eps = _check_margin_eps(margin, eps, cost) if has_loss else (0.0, 1.0)
    loss3 = _as_loss(loss, cost, None) if has_loss else _NO_LOSS
    (result,) = _run(
        cost, loss3, False, has_loss, margin, eps, bool(cut_corners), s, g, h, bool(heuristic)
    )
    if result is None:
        raise NoPathError(
            f"no path of passable cells joins start {divmod(int(s[0]), cost.shape[1])} and goal "
            f"{divmod(int(g[0]), cost.shape[1])} on the {cost.shape[0]}x{cost.shape[1]} cost grid"
        )
    return result


def plan_many(
    cost: np.ndarray,
    starts: np.ndarray,
    goals: np.ndarray,
    cell_size: float = 1.0,
    *,
    loss: np.ndarray | None = None,
    margin: float = 1.0,
    eps: float | None = None,
    heuristic: bool = True,
    cut_corners: bool = False,
    workers: int | None = None,
    on_no_path: Literal["raise", "none"] = "raise",
    landmarks: int = 0,
) -> list[tuple[np.ndarray, float] | None]:
    """Plan many start/goal pairs on one cost grid, in parallel threads of the GIL-free kernel.

    Parameters
    ----------
    cost : (R, C) float
        As in :func:`plan`.
    starts, goals : (N, 2) int
        ``(row, col)`` of each query's end cells.
    cell_size, margin, eps, heuristic, cut_corners
        As in :func:`plan`; ``eps`` defaults to :func:`default_eps` of ``cost``.
    loss : (R, C) or (N, R, C) float, optional
        One loss field for all queries, or one per query.
    workers : int, optional
        Threads to use; default ``os.cpu_count()``. 1 plans in the calling thread.
    on_no_path : {"raise", "none"}
        Raise :class:`NoPathError` naming the first query without a path, or put ``None`` in
        its place.
    landmarks : int
        With ``L > 0``, first plan from ``L`` landmarks (picked farthest first from
        ``starts[0]``) to every cell, then run each A* with the larger of the octile bound and
        the landmarks' triangle-inequality bound (ALT). Both are consistent, so the costs stay
        optimal; the search settles fewer cells, which pays off over many queries on one map.
        Needs ``heuristic=True`` and one cost for all queries (no per-query ``loss``); uses
        ``8 L`` bytes per cell. 0 (the default) plans as :func:`plan` does.

    Returns
    -------
    list of (cells (K, 2) int64, total_cost float), or None where there is no path
        One entry per query, in query order; identical to calling :func:`plan` on each. With
        ``landmarks`` the costs are the same optimal ones (up to rounding, about 1e-15
        relative), but among equally cheap paths another may come back.

    Examples
    --------
    >>> cost = np.ones((3, 4))
    >>> [(c.shape[0], round(t, 3)) for c, t in plan_many(cost, [[0, 0], [2, 0]], [[0, 3], [0, 0]])]
    [(4, 3.0), (3, 2.0)]
    """
    cost = _as_cost(cost)
    h = check_cell_size(cell_size)
    starts = _as_cells(starts, "starts")
    goals = _as_cells(goals, "goals")
    if len(starts) != len(goals):
        raise InputError(f"starts has {len(starts)} rows but goals has {len(goals)}")
    if on_no_path not in ("raise", "none"):
        raise InputError(f"on_no_path must be 'raise' or 'none', got {on_no_path!r}")
    n = len(starts)
    if workers is None:
        workers = os.cpu_count() or 1
    if int(workers) != workers or workers < 1:
        raise InputError(f"workers must be an integer >= 1, got {workers!r}")
    if isinstance(landmarks, bool) or not isinstance(landmarks, int | np.integer):
        raise InputError(f"landmarks must be an integer >= 0, got {landmarks!r}")
    if not 0 <= landmarks <= _MAX_LANDMARKS:
        raise InputError(f"landmarks must be in [0, {_MAX_LANDMARKS}], got {landmarks}")
    if landmarks and not heuristic:
        raise InputError("landmarks are an A* heuristic; heuristic=False plans by Dijkstra")
    s = _check_endpoints(cost, starts, "starts")
    g = _check_endpoints(cost, goals, "goals")
    has_loss = loss is not None
    margin, eps = _check_margin_eps(margin, eps, cost) if has_loss else (0.0, 1.0)
    loss3 = _as_loss(loss, cost, n) if has_loss else _NO_LOSS
    per_query = has_loss and np.ndim(loss) == 3
    if landmarks and per_query:
        raise InputError(
            "landmarks need one cost for all queries; a (N, R, C) loss gives each query its own"
        )
    if n == 0:
        return []
    marks = _NO_MARKS
    if landmarks:
        marks = _k.landmark_costs(
            cost, loss3[0], has_loss, margin, eps, bool(cut_corners), int(s[0]), int(landmarks), h
        )

    def chunk(lo: int, hi: int) -> list:
        part = loss3[lo:hi] if per_query else loss3
        cut = bool(cut_corners)
        return _run(
            cost,
            part,
            per_query,
            has_loss,
            margin,
            eps,
            cut,
            s[lo:hi],
            g[lo:hi],
            h,
            bool(heuristic),
            marks,
        )

    workers = min(int(workers), n)
    if workers == 1:
        results = chunk(0, n)
    else:
        # A few chunks per thread balance uneven queries; each chunk reuses one workspace.
        bounds = np.linspace(0, n, min(n, 4 * workers) + 1).astype(int)
        parts = _pool(workers).map(chunk, bounds[:-1], bounds[1:])
        results = [r for part in parts for r in part]
    if on_no_path == "raise":
        for q, result in enumerate(results):
            if result is None:
                raise NoPathError(
                    f"query {q}: no path of passable cells joins starts[{q}] "
                    f"{tuple(starts[q].tolist())} and goals[{q}] {tuple(goals[q].tolist())}"
                )
    return results
