"""How well planned paths reproduce their example paths, per path and over many paths.

Every per-path metric compares a planned path with the example (demonstrated) path between the
same start and goal. Paths are ``(K, 2)`` integer ``(row, col)`` cells on one grid (see
:mod:`learch.grid`), or ``(K, 2)`` ``(x, y)`` points in metres for :func:`modified_hausdorff`.

- :func:`precision`: the fraction of planned cells that lie on the example.
- :func:`precision_within_one`: the same, where a planned cell counts when it or one of its 8
  neighbours lies on the example (equally good paths often tie on a grid and run side by side).
- :func:`mismatch`: the number of planned cells not on the example, the count of the paper's
  Fig. 3; :func:`relative_mismatch` divides it by the number of example cells.
- :func:`modified_hausdorff`: Dubuisson and Jain's modified Hausdorff distance, metres.
- :func:`cost_ratio`: the true cost of the planned path over the true cost of the example, with
  the planner's path-cost convention (:func:`learch.planning.planner.path_cost`).

:func:`summarize` reduces many values to a median with a seeded bootstrap 95 % confidence
interval, and :func:`evaluate_paths` computes every metric over a set of paths into a JSON-safe
table: per-trajectory lists and their summaries.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.spatial import cKDTree

from learch.checks import MAX_BOOTSTRAP, check_count, check_polyline, check_seed
from learch.errors import InputError
from learch.grid import cells_to_xy, check_cell_size, check_cells, first_outside

METRICS = (
    "precision",
    "precision_within_one",
    "mismatch",
    "relative_mismatch",
    "modified_hausdorff_m",
    "cost_ratio",
)
"""Names of the per-path metrics :func:`evaluate_paths` reports, in order."""

_NEIGHBOURHOOD = np.array([(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1)], dtype=np.int64)


def _on_set(query: np.ndarray, members: np.ndarray) -> np.ndarray:
    """Boolean ``(K,)`` mask: which rows of ``query (K, 2)`` appear among ``members (M, 2)``."""
    both = np.concatenate([query, members])
    low = both.min(axis=0)
    span = both.max(axis=0) - low + 1

    def key(a: np.ndarray) -> np.ndarray:
        return (a[:, 0] - low[0]) * span[1] + (a[:, 1] - low[1])

    return np.isin(key(query), key(members))


def precision(planned: np.ndarray, example: np.ndarray) -> float:
    """Fraction of planned cells that lie on the example path.

    Parameters
    ----------
    planned : (K, 2) int
        Cells of the planned path, ``(row, col)``.
    example : (M, 2) int
        Cells of the example path.

    Returns
    -------
    float in [0, 1]

    Examples
    --------
    >>> precision(np.array([[0, 0], [1, 1], [2, 2]]), np.array([[0, 0], [1, 0], [2, 2]]))
    0.6666666666666666
    """
    planned = check_cells(planned, "planned")
    return float(_on_set(planned, check_cells(example, "example")).mean())


def precision_within_one(planned: np.ndarray, example: np.ndarray) -> float:
    """Fraction of planned cells with an example cell among their 8 neighbours or themselves.

    Parameters
    ----------
    planned : (K, 2) int
        Cells of the planned path.
    example : (M, 2) int
        Cells of the example path.

    Returns
    -------
    float in [0, 1], never below :func:`precision`.

    Examples
    --------
    >>> precision_within_one(np.array([[0, 0], [1, 1], [3, 3]]), np.array([[0, 0], [1, 0]]))
    0.6666666666666666
    """
    planned = check_cells(planned, "planned")
    example = check_cells(example, "example")
    grown = (example[:, None, :] + _NEIGHBOURHOOD[None, :, :]).reshape(-1, 2)
    return float(_on_set(planned, grown).mean())


def mismatch(planned: np.ndarray, example: np.ndarray) -> int:
    """Number of planned cells that do not lie on the example: the paper's Fig. 3 count.

    Examples
    --------
    >>> mismatch(np.array([[0, 0], [1, 1], [2, 2]]), np.array([[0, 0], [1, 0], [2, 2]]))
    1
    """
    planned = check_cells(planned, "planned")
    return int(np.count_nonzero(~_on_set(planned, check_cells(example, "example"))))


def relative_mismatch(planned: np.ndarray, example: np.ndarray) -> float:
    """:func:`mismatch` divided by the number of example cells ``M``.

    Examples
    --------
    >>> relative_mismatch(np.array([[0, 0], [1, 1]]), np.array([[0, 0], [1, 0], [2, 0], [3, 0]]))
    0.25
    """
    return mismatch(planned, example) / len(check_cells(example, "example"))


def modified_hausdorff(planned_xy: np.ndarray, example_xy: np.ndarray) -> float:
    """Modified Hausdorff distance (Dubuisson and Jain, 1994) between two point sets, metres.

    ``max(mean_a min_b |a - b|, mean_b min_a |a - b|)``: the larger of the two mean
    nearest-neighbour distances. It is symmetric and 0 only for equal point sets.

    Parameters
    ----------
    planned_xy : (K, 2) float64, metres
    example_xy : (M, 2) float64, metres

    Returns
    -------
    float, metres

    Examples
    --------
    >>> modified_hausdorff(np.array([[0.0, 0.0], [4.0, 0.0]]), np.array([[0.0, 3.0]]))
    4.0
    """
    a = check_polyline(planned_xy, "planned_xy", min_points=1)
    b = check_polyline(example_xy, "example_xy", min_points=1)
    d_ab = cKDTree(b).query(a)[0].mean()
    d_ba = cKDTree(a).query(b)[0].mean()
    return float(max(d_ab, d_ba))


def _slips_through_corner(cost: np.ndarray, cells: np.ndarray) -> bool:
    """Whether a diagonal step of ``cells`` passes beside an impassable cell of ``cost``."""
    a, b = cells[:-1], cells[1:]
    diagonal = np.all(a != b, axis=1)
    a, b = a[diagonal], b[diagonal]
    beside = np.concatenate([cost[a[:, 0], b[:, 1]], cost[b[:, 0], a[:, 1]]])
    return bool(np.any(~(np.isfinite(beside) & (beside > 0))))


def cost_ratio(
    true_cost: np.ndarray,
    planned: np.ndarray,
    example: np.ndarray,
    cell_size: float,
    cut_corners: bool = False,
) -> float:
    """True cost of the planned path over the true cost of the example path.

    Both costs follow the planner's convention (:func:`learch.planning.planner.path_cost`): each
    step costs its length times the mean of its two cells' costs. A ratio near 1 means the planned
    path is as good as the example under the hidden cost, even where it takes other cells.

    Parameters
    ----------
    true_cost : (R, C) float64
        Hidden true cost per cell; ``inf`` where impassable.
    planned, example : (K, 2) and (M, 2) int
        Cells of the two paths, on the grid of ``true_cost``.
    cell_size : float
        Edge length of a cell, metres.
    cut_corners : bool
        The planner's corner rule (:func:`learch.planning.planner.plan`): when False (its default),
        a diagonal step beside an impassable cell drives over it, so it is impassable too.

    Returns
    -------
    float
        ``inf`` when the planned path crosses an impassable cell (or, without ``cut_corners``,
        slips diagonally past one). Two single-cell paths (zero length, zero cost) have a ratio
        of 1.

    Examples
    --------
    >>> cost = np.array([[1.0, np.inf], [1.0, 1.0]])
    >>> diagonal, around = np.array([[0, 0], [1, 1]]), np.array([[0, 0], [1, 0], [1, 1]])
    >>> round(cost_ratio(cost, around, diagonal, 1.0, cut_corners=True), 4)  # 2 / sqrt(2)
    1.4142
    >>> cost_ratio(cost, diagonal, around, 1.0)
    inf

    Raises
    ------
    InputError
        If a path leaves the grid, or the example itself has an infinite true cost.
    """
    from learch.planning.planner import path_cost

    h = check_cell_size(cell_size)
    grid = np.asarray(true_cost, dtype=np.float64)
    if grid.ndim != 2:
        raise InputError(f"true_cost must be a 2-D (R, C) grid, got shape {grid.shape}")
    planned = check_cells(planned, "planned")
    example = check_cells(example, "example")
    for name, path in (("planned", planned), ("example", example)):
        if first_outside(path, grid.shape) is not None:
            raise InputError(f"{name} leaves the {grid.shape} grid of true_cost")
    c_planned = float(path_cost(grid, planned, h))
    c_example = float(path_cost(grid, example, h))
    if not math.isfinite(c_example):
        raise InputError("example path crosses an impassable cell of true_cost (infinite cost)")
    if not cut_corners and _slips_through_corner(grid, planned):
        c_planned = math.inf
    if c_example == 0.0:
        return 1.0 if c_planned == 0.0 else math.inf
    return c_planned / c_example


def wilson_interval(successes: int, trials: int, z: float = 1.96) -> list[float]:
    """The Wilson score interval (95 % for ``z = 1.96``) of a success rate.

    Unlike a bootstrap of 0/1 outcomes, it does not collapse to a point at 0 or 100 %.

    >>> [round(v, 4) for v in wilson_interval(98, 100)]
    [0.93, 0.9945]
    >>> wilson_interval(0, 0)
    [nan, nan]
    """
    if trials <= 0:
        return [math.nan, math.nan]
    p = successes / trials
    centre = (p + z * z / (2 * trials)) / (1 + z * z / trials)
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials))
    half /= 1 + z * z / trials
    return [max(0.0, centre - half), min(1.0, centre + half)]


def _json_float(value: float) -> float | None:
    """A float for JSON: ``None`` stands for NaN and +-inf, which JSON cannot hold."""
    value = float(value)
    return value if math.isfinite(value) else None


def summarize(values: Sequence[float], seed: int = 0, n_boot: int = 2000) -> dict:
    """Median with a percentile-bootstrap 95 % confidence interval, mean and count.

    The interval is the 2.5th and 97.5th percentiles of the medians of ``n_boot`` resamples
    (with replacement) drawn with ``numpy.random.default_rng(seed)``; the same seed gives the
    same interval. Infinite values (a path through an impassable cell) take part as such; in the
    returned dict a non-finite number is written as ``None``.

    Parameters
    ----------
    values : sequence of float, length n
        One value per trajectory; NaN is refused.
    seed : int
        Seed of the bootstrap resampling.
    n_boot : int
        Number of bootstrap resamples, in ``[1, MAX_BOOTSTRAP]`` (:mod:`learch.checks`).

    Returns
    -------
    dict
        ``{"median", "ci95": [lo, hi], "mean", "n"}``; for ``n == 0`` every number is ``None``.

    Examples
    --------
    >>> s = summarize([1.0, 2.0, 3.0, 4.0, 100.0], seed=0, n_boot=200)
    >>> s["median"], s["n"], s["ci95"][0] <= 3.0 <= s["ci95"][1]
    (3.0, 5, True)
    """
    n_boot = check_count(n_boot, "n_boot", MAX_BOOTSTRAP)
    seed = check_seed(seed, "seed")
    x = np.asarray(values, dtype=np.float64).ravel()
    if np.any(np.isnan(x)):
        raise InputError("values must not contain NaN")
    n = int(x.size)
    if n == 0:
        return {"median": None, "ci95": [None, None], "mean": None, "n": 0}
    rng = np.random.default_rng(seed)
    medians = np.empty(int(n_boot))
    per_block = max(1, 2_000_000 // n)
    for start in range(0, int(n_boot), per_block):
        stop = min(int(n_boot), start + per_block)
        draws = rng.integers(0, n, size=(stop - start, n))
        medians[start:stop] = np.median(x[draws], axis=1)
    with np.errstate(invalid="ignore"):  # inf - inf inside the interpolation of infinite values
        lo, hi = np.percentile(medians, [2.5, 97.5], method="linear")
        mean = float(np.mean(x))
    return {
        "median": _json_float(np.median(x)),
        "ci95": [_json_float(lo), _json_float(hi)],
        "mean": _json_float(mean),
        "n": n,
    }


def path_metrics(
    planned: np.ndarray,
    example: np.ndarray,
    cell_size: float,
    true_cost: np.ndarray | None = None,
) -> dict[str, float]:
    """Every metric of :data:`METRICS` for one planned path against its example.

    ``cost_ratio`` is NaN when ``true_cost`` is None. The modified Hausdorff distance is
    measured between cell centres, in metres.
    """
    h = check_cell_size(cell_size)
    planned = check_cells(planned, "planned")
    example = check_cells(example, "example")
    on = _on_set(planned, example)
    return {
        "precision": float(on.mean()),
        "precision_within_one": precision_within_one(planned, example),
        "mismatch": int(np.count_nonzero(~on)),
        "relative_mismatch": float(np.count_nonzero(~on)) / len(example),
        "modified_hausdorff_m": modified_hausdorff(
            cells_to_xy(planned, h), cells_to_xy(example, h)
        ),
        "cost_ratio": (
            math.nan if true_cost is None else cost_ratio(true_cost, planned, example, h)
        ),
    }


def evaluate_paths(
    planned: Sequence[np.ndarray],
    examples: Sequence[np.ndarray],
    cell_size: float,
    true_costs: Sequence[np.ndarray] | None = None,
    seed: int = 0,
    n_boot: int = 2000,
) -> dict:
    """Metrics of many planned paths against their examples, per trajectory and summarised.

    Parameters
    ----------
    planned : sequence of (K_i, 2) int, length N
        The planned paths, ``(row, col)`` cells.
    examples : sequence of (M_i, 2) int, length N
        The example path of each planned path.
    cell_size : float
        Edge length of a cell, metres.
    true_costs : sequence of (R, C) float64, length N, optional
        The hidden true cost of the grid each pair lies on (the same array may repeat). Without
        it the cost ratio is left out.
    seed, n_boot :
        Bootstrap settings of :func:`summarize`.

    Returns
    -------
    dict, JSON-safe
        ``{"n": N, "per_trajectory": {metric: [value, ...]}, "summary": {metric: summary}}``,
        non-finite values written as ``None``.

    Examples
    --------
    >>> ex = np.array([[0, 0], [1, 1], [2, 2]])
    >>> out = evaluate_paths([ex, np.array([[0, 0], [1, 2], [2, 2]])], [ex, ex], 4.0, n_boot=50)
    >>> out["per_trajectory"]["mismatch"], out["summary"]["precision"]["median"]
    ([0, 1], 0.8333333333333333)
    """
    if len(planned) != len(examples):
        raise InputError(
            f"planned and examples must pair up, got {len(planned)} and {len(examples)} paths"
        )
    if true_costs is not None and len(true_costs) != len(planned):
        raise InputError(
            f"true_costs must give one grid per path, got {len(true_costs)} for "
            f"{len(planned)} paths"
        )
    names = [m for m in METRICS if true_costs is not None or m != "cost_ratio"]
    table: dict[str, list[float]] = {m: [] for m in names}
    for i, (p, e) in enumerate(zip(planned, examples, strict=True)):
        try:
            row = path_metrics(p, e, cell_size, None if true_costs is None else true_costs[i])
        except InputError as exc:
            raise InputError(f"path {i}: {exc}") from None
        for m in names:
            table[m].append(row[m])
    return {
        "n": len(planned),
        "per_trajectory": {
            m: [v if m == "mismatch" else _json_float(v) for v in vals] for m, vals in table.items()
        },
        "summary": {m: summarize(vals, seed=seed, n_boot=n_boot) for m, vals in table.items()},
    }
