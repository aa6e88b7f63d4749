"""Expert demonstrations: a synthetic expert on the hidden true cost, and GeoJSON / CSV files.

The expert (:func:`generate_demos`) samples start/goal pairs on traversable cells of a world, far
enough apart that the path must cross terrain, and plans them on :func:`learch.truecost.true_cost`
with :func:`learch.planner.plan_many`. Without noise its paths are exact optima under the true
cost. With :class:`ExpertNoise` it imitates a person, all seeded:

1. *Boltzmann-noisy choices* by perturb-and-MAP: the expert plans on the true cost times
   ``exp(σ G)``, with ``G`` a smooth unit-variance Gaussian field, so that routes of nearly equal
   cost are picked at random, and clearly worse ones rarely;
2. *small detours*: with some probability the path goes through a waypoint beside the middle of
   the optimal route;
3. *smoothing*: the polyline is resampled along its length and smoothed with a Gaussian kernel,
   as a walked track is; a smoothed track that would cut into an impassable cell is kept unsmoothed.

Files. Demonstrations are GeoJSON ``FeatureCollection`` s of ``LineString`` s in map metres
``(x, y)``, one feature per demonstration, with ``world_id`` (and, when known, the ``start`` and
``goal`` cells as ``[row, col]``) in its properties. CSV files hold one track each, one ``x,y`` row
per point (an ``x,y`` header is allowed). Every imported track is validated (:func:`check_track`):
at least two finite points, inside the map, and continuous: consecutive points at most
``max_gap_m`` apart, so that, once each segment is densified to cell-diagonal steps, no jump is
longer than a cell diagonal. Errors name the file and the feature index (or the CSV row).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from learch.cells import cell_grid
from learch.errors import FormatError, InputError, NoPathError
from learch.fileio import read_json, write_json
from learch.grid import check_cell_size
from learch.paths import cells_to_polyline, polyline_to_cells
from learch.planner import plan, plan_many
from learch.truecost import TrueCostConfig, true_cost
from learch.world import World

__all__ = [
    "DEMOS_FORMAT",
    "Demo",
    "ExpertNoise",
    "check_track",
    "demo_cells",
    "generate_demos",
    "load_csv",
    "load_geojson",
    "save_geojson",
]

log = logging.getLogger(__name__)

DEMOS_FORMAT = "roughnav.demos"
DEMOS_VERSION = 1


@dataclass(frozen=True, eq=False)
class Demo:
    """One demonstrated path on one world."""

    world_id: str
    """Id of the :class:`~learch.world.World` the path was walked on."""
    xy: np.ndarray
    """(K, 2) float64, the track ``(x, y)`` in map metres, K >= 2, read-only."""
    start: tuple[int, int] | None = None
    """``(row, col)`` start cell on the expert's grid, when known."""
    goal: tuple[int, int] | None = None
    """``(row, col)`` goal cell on the expert's grid, when known."""

    def __post_init__(self) -> None:
        xy = np.array(self.xy, dtype=np.float64)
        if xy.ndim != 2 or xy.shape[1] != 2 or len(xy) < 2:
            raise InputError(f"Demo.xy must be a (K >= 2, 2) array of (x, y) m, got {xy.shape}")
        if not np.all(np.isfinite(xy)):
            raise InputError("Demo.xy holds NaN or infinite coordinates")
        xy.setflags(write=False)
        object.__setattr__(self, "xy", xy)
        object.__setattr__(self, "world_id", str(self.world_id))
        for name in ("start", "goal"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, (int(value[0]), int(value[1])))

    def cells(
        self, cell_size: float, origin: tuple[float, float], shape: tuple[int, int] | None = None
    ) -> np.ndarray:
        """The track rasterised to an 8-connected ``(M, 2)`` grid path (see polyline_to_cells)."""
        return polyline_to_cells(self.xy, cell_size, origin, shape)


@dataclass(frozen=True)
class ExpertNoise:
    """Human-like imperfection of the synthetic expert (module docstring, steps 1-3)."""

    cost_noise: float = 0.3
    """σ of the log-normal cost perturbation (0 disables step 1)."""
    correlation_m: float = 12.0
    """Correlation length (Gaussian σ) of the perturbation field, metres."""
    detour_prob: float = 0.3
    """Probability that a demonstration goes through a detour waypoint (0 disables step 2)."""
    detour_m: float = 16.0
    """Largest sideways offset of the detour waypoint from the route's middle, metres."""
    smoothing_m: float = 3.0
    """Gaussian σ of the track smoothing along its length, metres (0 disables step 3)."""

    def __post_init__(self) -> None:
        for name in ("cost_noise", "detour_m", "smoothing_m"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InputError(f"ExpertNoise.{name} must be a finite number >= 0, got {value!r}")
        if not (np.isfinite(self.correlation_m) and self.correlation_m > 0):
            raise InputError(f"ExpertNoise.correlation_m must be > 0 m, got {self.correlation_m!r}")
        if not 0.0 <= self.detour_prob <= 1.0:
            raise InputError(
                f"ExpertNoise.detour_prob must lie in [0, 1], got {self.detour_prob!r}"
            )


def _sample_pairs(
    passable: np.ndarray, n: int, h: float, min_sep: float, rng: np.random.Generator, wid: str
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` start/goal cells on one connected traversable region, ``>= min_sep`` m apart."""
    # The planner takes a diagonal step only beside two passable cells, so its connected
    # regions are the 4-connected ones.
    labels, _ = ndimage.label(passable)
    flat = labels.ravel()
    cells = np.flatnonzero(flat)
    if cells.size < 2:
        raise InputError(f"world {wid!r}: fewer than two traversable cells")
    cols = passable.shape[1]
    rr, cc = cells // cols, cells % cols
    starts, goals = np.zeros((n, 2), np.int64), np.zeros((n, 2), np.int64)
    for i in range(n):
        for _ in range(100):
            s = cells[rng.integers(cells.size)]
            far = (flat[cells] == flat[s]) & (
                np.hypot(rr - s // cols, cc - s % cols) * h >= min_sep
            )
            if far.any():
                g = rng.choice(cells[far])
                starts[i], goals[i] = (s // cols, s % cols), (g // cols, g % cols)
                break
        else:
            raise InputError(
                f"world {wid!r}: no two connected traversable cells lie >= {min_sep:g} m apart; "
                f"lower min_separation_m (the map is {passable.shape[1] * h:g} x "
                f"{passable.shape[0] * h:g} m)"
            )
    return starts, goals


def _noisy_cost(cost: np.ndarray, noise: ExpertNoise, h: float, rng) -> np.ndarray:
    if noise.cost_noise == 0:
        return cost
    field = ndimage.gaussian_filter(
        rng.standard_normal(cost.shape), noise.correlation_m / h, mode="reflect"
    )
    field /= max(field.std(), 1e-12)
    return cost * np.exp(noise.cost_noise * field)


def _detour(cost, start, goal, route, noise: ExpertNoise, h: float, rng) -> np.ndarray:
    """The route through a random waypoint beside its middle, or the route itself."""
    if noise.detour_m == 0 or rng.random() >= noise.detour_prob or len(route) < 3:
        return route
    mid = route[len(route) // 2].astype(np.float64)
    along = (goal - start).astype(np.float64)
    side = np.array([-along[1], along[0]]) / max(np.hypot(*along), 1e-12)
    via = np.rint(mid + side * rng.uniform(-noise.detour_m, noise.detour_m) / h).astype(np.int64)
    if not (0 <= via[0] < cost.shape[0] and 0 <= via[1] < cost.shape[1]):
        return route
    if not np.isfinite(cost[via[0], via[1]]):
        return route
    try:
        first, _ = plan(cost, start, via, h)
        second, _ = plan(cost, via, goal, h)
    except NoPathError:  # the waypoint sits in a pocket cut off from start or goal
        return route
    return np.concatenate([first, second[1:]])


def _smooth(xy: np.ndarray, cost: np.ndarray, sigma_m: float, h: float, origin) -> np.ndarray:
    """Gaussian-smoothed track, resampled every h/2 m; the input if it would enter inf cost."""
    seg = np.hypot(*np.diff(xy, axis=0).T)
    s = np.r_[0.0, np.cumsum(seg)]
    if sigma_m == 0 or s[-1] == 0:
        return xy
    t = np.linspace(0.0, s[-1], max(int(np.ceil(s[-1] / (0.5 * h))), 1) + 1)
    dense = np.column_stack([np.interp(t, s, xy[:, 0]), np.interp(t, s, xy[:, 1])])
    smooth = ndimage.gaussian_filter1d(dense, sigma_m / (t[1] - t[0]), axis=0, mode="nearest")
    smooth[0], smooth[-1] = xy[0], xy[-1]
    cells = polyline_to_cells(smooth, h, origin, cost.shape)
    if not np.all(np.isfinite(cost[cells[:, 0], cells[:, 1]])):
        return xy
    return smooth


def generate_demos(
    world: World,
    n: int,
    seed: int | np.random.Generator,
    cell_size: float = 4.0,
    *,
    noise: ExpertNoise | None = None,
    min_separation_m: float = 100.0,
    cost_config: TrueCostConfig | None = None,
) -> list[Demo]:
    """Demonstrations of the synthetic expert on ``world``.

    Parameters
    ----------
    world : World
    n : int
        Number of demonstrations, >= 0.
    seed : int or numpy.random.Generator
        All randomness (pairs and noise); the same seed gives the same demonstrations.
    cell_size : float
        The expert's grid, metres (see :func:`learch.truecost.true_cost`).
    noise : ExpertNoise, optional
        Human-like imperfection; None plans exact optima of the true cost.
    min_separation_m : float
        Least straight-line distance between start and goal cell centres, metres.
    cost_config : TrueCostConfig, optional
        The true cost's weights and limits.

    Returns
    -------
    list of Demo
        ``xy`` are cell centres of the optimal path (noise-free) or the noisy, smoothed track.
    """
    if int(n) != n or n < 0:
        raise InputError(f"n must be an integer >= 0, got {n!r}")
    h = check_cell_size(cell_size)
    if not (np.isfinite(min_separation_m) and min_separation_m >= 0):
        raise InputError(f"min_separation_m must be a finite number >= 0, got {min_separation_m!r}")
    rng = np.random.default_rng(seed)
    cost = true_cost(world, h, cost_config)
    starts, goals = _sample_pairs(
        np.isfinite(cost), int(n), h, min_separation_m, rng, world.world_id
    )
    if noise is None:
        routes = [cells for cells, _ in plan_many(cost, starts, goals, h)]
        xys = [cells_to_polyline(cells, h, world.origin) for cells in routes]
    else:
        xys = []
        for s, g in zip(starts, goals, strict=True):
            noisy = _noisy_cost(cost, noise, h, rng)
            route, _ = plan(noisy, s, g, h)
            route = _detour(noisy, s, g, route, noise, h, rng)
            xy = cells_to_polyline(route, h, world.origin)
            xys.append(_smooth(xy, cost, noise.smoothing_m, h, world.origin))
    return [
        Demo(world.world_id, xy, tuple(s.tolist()), tuple(g.tolist()))
        for xy, s, g in zip(xys, starts, goals, strict=True)
    ]


def check_track(
    xy: np.ndarray,
    where: str,
    bounds: tuple[float, float, float, float] | None = None,
    cell_size: float = 4.0,
    max_gap_m: float | None = None,
) -> np.ndarray:
    """Validate an imported track and return it as ``(K, 2)`` float64 metres.

    Parameters
    ----------
    xy : (K, 2) array_like
    where : str
        Names the track in error messages, e.g. ``"demos.geojson: feature 3"``.
    bounds : (xmin, ymin, xmax, ymax), optional
        The map; points must satisfy ``xmin <= x < xmax`` and ``ymin <= y < ymax``.
    cell_size : float
        The grid the track will be rasterised on, metres.
    max_gap_m : float, optional
        Longest allowed distance between consecutive points (default: 3 cell diagonals).

    Raises
    ------
    InputError
        Naming ``where``, the point index, the bad value and the allowed range.
    """
    h = check_cell_size(cell_size)
    gap = 3.0 * np.sqrt(2.0) * h if max_gap_m is None else float(max_gap_m)
    try:
        xy = np.asarray(xy, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{where}: coordinates must be numbers") from None
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise InputError(f"{where}: expected (x, y) points, got an array of shape {xy.shape}")
    if len(xy) < 2:
        raise InputError(f"{where}: a track needs at least 2 points, got {len(xy)}")
    bad = np.flatnonzero(~np.all(np.isfinite(xy), axis=1))
    if bad.size:
        raise InputError(f"{where}: point {bad[0]} has a NaN or infinite coordinate")
    if bounds is not None:
        x0, y0, x1, y1 = bounds
        out = np.flatnonzero(
            (xy[:, 0] < x0) | (xy[:, 0] >= x1) | (xy[:, 1] < y0) | (xy[:, 1] >= y1)
        )
        if out.size:
            i = int(out[0])
            raise InputError(
                f"{where}: point {i} ({xy[i, 0]:g}, {xy[i, 1]:g}) m lies outside the map "
                f"x in [{x0:g}, {x1:g}), y in [{y0:g}, {y1:g})"
            )
    seg = np.hypot(*np.diff(xy, axis=0).T)
    jump = np.flatnonzero(seg > gap)
    if jump.size:
        i = int(jump[0])
        raise InputError(
            f"{where}: points {i} and {i + 1} are {seg[i]:.2f} m apart, more than max_gap_m = "
            f"{gap:.2f} m; the points must be in order along a continuous track"
        )
    if seg.sum() == 0:
        raise InputError(f"{where}: all {len(xy)} points coincide; a track must have length > 0")
    return xy


def save_geojson(demos: Sequence[Demo], path: str | os.PathLike) -> None:
    """Atomically write ``demos`` as a GeoJSON FeatureCollection of LineStrings in map metres."""
    if len(demos) == 0:
        raise InputError(f"{path}: no demonstrations to write")
    features = []
    for demo in demos:
        props: dict = {"world_id": demo.world_id}
        if demo.start is not None:
            props["start"] = list(demo.start)
        if demo.goal is not None:
            props["goal"] = list(demo.goal)
        geometry = {"type": "LineString", "coordinates": demo.xy.tolist()}
        features.append({"type": "Feature", "geometry": geometry, "properties": props})
    write_json(
        path,
        {
            "type": "FeatureCollection",
            "format": DEMOS_FORMAT,
            "version": DEMOS_VERSION,
            "units": "m",
            "features": features,
        },
    )


def _worlds_by_id(world: World | Sequence[World] | None) -> dict[str, World] | None:
    if world is None:
        return None
    worlds = [world] if isinstance(world, World) else list(world)
    return {w.world_id: w for w in worlds}


def _cell(value, where: str, name: str) -> tuple[int, int] | None:
    if value is None:
        return None
    if (
        not isinstance(value, list)
        or len(value) != 2
        or not all(isinstance(v, int) and not isinstance(v, bool) for v in value)
    ):
        raise InputError(f"{where}: property {name} must be [row, col] integers, got {value!r}")
    return (value[0], value[1])


def load_geojson(
    path: str | os.PathLike,
    world: World | Sequence[World] | None = None,
    *,
    cell_size: float = 4.0,
    max_gap_m: float | None = None,
) -> list[Demo]:
    """Read and validate demonstrations from a GeoJSON file (see the module docstring).

    Parameters
    ----------
    path : path-like
    world : World or sequence of World, optional
        When given, every feature's ``world_id`` must name one of them (a feature without one
        takes the id of a single world), and its points must lie inside that world's map.
    cell_size, max_gap_m
        As in :func:`check_track`.

    Returns
    -------
    list of Demo, in file order

    Raises
    ------
    InputError, FormatError
        Naming the file and the feature index.
    """
    data = read_json(path)
    if not isinstance(data, dict) or data.get("type") != "FeatureCollection":
        raise FormatError(f"{path}: expected a GeoJSON FeatureCollection")
    if data.get("version", DEMOS_VERSION) != DEMOS_VERSION:
        raise FormatError(
            f"{path}: field version: unknown demonstrations format version "
            f"{data.get('version')!r} (this roughnav reads version {DEMOS_VERSION})"
        )
    features = data.get("features")
    if not isinstance(features, list) or not features:
        raise InputError(f"{path}: the file holds no demonstrations (no features)")
    worlds = _worlds_by_id(world)
    demos = []
    for i, feature in enumerate(features):
        where = f"{path}: feature {i}"
        geometry = feature.get("geometry") if isinstance(feature, dict) else None
        if not isinstance(geometry, dict) or geometry.get("type") != "LineString":
            raise FormatError(f"{where}: geometry must be a LineString")
        coords = geometry.get("coordinates")
        if not isinstance(coords, list) or not all(
            isinstance(p, list) and len(p) in (2, 3) for p in coords
        ):
            raise FormatError(f"{where}: coordinates must be a list of [x, y] positions")
        props = feature.get("properties") or {}
        wid = props.get("world_id")
        if wid is None and worlds is not None and len(worlds) == 1:
            wid = next(iter(worlds))
        if not isinstance(wid, str):
            raise InputError(f"{where}: property world_id must be a string, got {wid!r}")
        bounds = None
        if worlds is not None:
            if wid not in worlds:
                raise InputError(
                    f"{where}: world_id {wid!r} is not among the given worlds {sorted(worlds)}"
                )
            bounds = worlds[wid].bounds
        xy = check_track([p[:2] for p in coords], where, bounds, cell_size, max_gap_m)
        start = _cell(props.get("start"), where, "start")
        goal = _cell(props.get("goal"), where, "goal")
        demos.append(Demo(wid, xy, start, goal))
    return demos


def _read_csv(path: Path) -> np.ndarray:
    if not path.is_file():
        raise InputError(f"{path}: file does not exist")
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except UnicodeDecodeError:
        raise FormatError(f"{path}: not a UTF-8 text file") from None
    rows = []
    for number, line in enumerate(lines, start=1):
        text = line.strip()
        if not text:
            continue
        parts = [p.strip() for p in text.split(",")]
        if not rows and [p.lower() for p in parts] == ["x", "y"]:
            continue
        try:
            if len(parts) != 2:
                raise ValueError
            rows.append((float(parts[0]), float(parts[1])))
        except ValueError:
            raise FormatError(
                f"{path}: row {number}: expected two numbers x,y, got {line!r}"
            ) from None
    if not rows:
        raise InputError(f"{path}: empty file; expected one x,y row (metres) per point")
    return np.array(rows, dtype=np.float64)


def load_csv(
    paths: str | os.PathLike | Sequence[str | os.PathLike],
    world_id: str,
    world: World | None = None,
    *,
    cell_size: float = 4.0,
    max_gap_m: float | None = None,
) -> list[Demo]:
    """Read one demonstration per CSV file of ``x,y`` rows in map metres, validated.

    Parameters
    ----------
    paths : path-like or sequence of path-like
    world_id : str
        The world the tracks were walked on.
    world : World, optional
        When given, its id must equal ``world_id`` and points must lie inside its map.
    cell_size, max_gap_m
        As in :func:`check_track`.
    """
    if isinstance(paths, str | os.PathLike):
        paths = [paths]
    if world is not None and world.world_id != world_id:
        raise InputError(f"world_id {world_id!r} does not match the world's id {world.world_id!r}")
    bounds = None if world is None else world.bounds
    demos = []
    for p in paths:
        xy = check_track(_read_csv(Path(p)), f"{p}", bounds, cell_size, max_gap_m)
        demos.append(Demo(world_id, xy))
    return demos


def demo_cells(demo: Demo, world: World, cell_size: float = 4.0) -> np.ndarray:
    """``demo`` rasterised on the ``cell_size`` grid of ``world`` (an 8-connected grid path)."""
    _, rows, cols = cell_grid(world, cell_size)
    return polyline_to_cells(demo.xy, cell_size, world.origin, (rows, cols))
