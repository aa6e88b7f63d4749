"""The numpy side of :mod:`sim.record.recording`: entity names, colours, terrain grids and lifted
paths.

Nothing here imports rerun; :mod:`sim.record.recording` turns these arrays into rerun archetypes.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from learch.checks import check_polyline
from learch.errors import InputError
from learch.grid import xy_to_cells
from learch.world.world import World
from sim.outcomes import TRACE_KEYS

DEMO_COLOR = (255, 255, 255)
"""Colour of the demonstrated paths."""

PALETTE = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (23, 190, 207),
    (188, 189, 34),
    (127, 127, 127),
)
"""Colours of the planners (tab10), given out in the sorted order of planner names."""

IMPASSABLE_COLOR = (200, 20, 20)
"""Colour of the impassable cells (infinite, NaN or <= 0 cost) in cost images and layers."""


def entity_part(name: str) -> str:
    """A name made safe as one entity-path part: runs of other characters become ``_``.

    Examples
    --------
    >>> entity_part("planned/hybrid #2")
    'planned_hybrid_2'
    """
    part = re.sub(r"[^A-Za-z0-9_.\-]+", "_", str(name)).strip("_")
    return part or "_"


def key_path(key: str) -> str:
    """A ``/``-separated key (``"planned/hybrid"``) as entity-path parts."""
    return "/".join(entity_part(p) for p in str(key).split("/") if p) or "_"


def planner_colors(names: Sequence[str]) -> dict[str, tuple[int, int, int]]:
    """Colour of each planner name: :data:`PALETTE` in sorted order; ``demo`` is white.

    Examples
    --------
    >>> planner_colors(["true", "hybrid", "demo"])
    {'demo': (255, 255, 255), 'hybrid': (31, 119, 180), 'true': (255, 127, 14)}
    """
    others = sorted({str(n) for n in names} - {"demo"})
    colors = {n: PALETTE[i % len(PALETTE)] for i, n in enumerate(others)}
    return {"demo": DEMO_COLOR, **colors} if "demo" in names else colors


def path_planner(key: str) -> str:
    """The planner a path key names: its last ``/`` part (``planned/hybrid`` -> ``hybrid``)."""
    return str(key).rstrip("/").split("/")[-1]


def cost_to_rgb(cost: np.ndarray, colormap: str = "viridis") -> tuple[np.ndarray, dict]:
    """Colour a cost map; impassable cells get :data:`IMPASSABLE_COLOR`.

    Costs spanning a factor of 10 or more are coloured on a log scale, others linearly.

    Parameters
    ----------
    cost : (R, C) float
        Costs; non-finite or <= 0 means impassable.
    colormap : str
        A matplotlib colormap name.

    Returns
    -------
    rgb : (R, C, 3) uint8
    scale : dict
        ``{"lo", "hi", "log", "colormap"}``: the cost range mapped onto the colormap.

    Examples
    --------
    >>> rgb, scale = cost_to_rgb(np.array([[1.0, 100.0], [np.inf, 10.0]]))
    >>> scale["log"], rgb[1, 0].tolist()
    (True, [200, 20, 20])
    """
    import matplotlib

    cost = np.asarray(cost, dtype=np.float64)
    ok = np.isfinite(cost) & (cost > 0)
    lo, hi = (float(cost[ok].min()), float(cost[ok].max())) if ok.any() else (1.0, 1.0)
    log = hi >= 10 * lo
    value = np.where(ok, cost, lo)
    if log:
        value, lo_v, hi_v = np.log10(value), math.log10(lo), math.log10(hi)
    else:
        lo_v, hi_v = lo, hi
    u = (value - lo_v) / (hi_v - lo_v) if hi_v > lo_v else np.zeros_like(value)
    rgb = (matplotlib.colormaps[colormap](np.clip(u, 0, 1))[..., :3] * 255).round()
    rgb = rgb.astype(np.uint8)
    rgb[~ok] = IMPASSABLE_COLOR
    return rgb, {"lo": lo, "hi": hi, "log": bool(log), "colormap": colormap}


def colorbar_image(scale: dict, title: str) -> np.ndarray:
    """A readable colour bar of a cost scale (ticks, title, impassable swatch) as an RGBA image.

    Returns
    -------
    (H, W, 4) uint8
    """
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import LogNorm, Normalize
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    lo, hi = scale["lo"], scale["hi"]
    if hi <= lo:
        hi = lo * 1.001 + 1e-9
    norm = LogNorm(lo, hi) if scale["log"] else Normalize(lo, hi)
    fig = Figure(figsize=(4.8, 1.1), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.04, 0.55, 0.68, 0.2))
    mappable = matplotlib.cm.ScalarMappable(norm=norm, cmap=scale["colormap"])
    fig.colorbar(mappable, cax=ax, orientation="horizontal")
    ax.set_title(f"{title}: cost ({'log' if scale['log'] else 'linear'} scale)", fontsize=9)
    ax.tick_params(labelsize=8)
    swatch = Patch(color=np.array(IMPASSABLE_COLOR) / 255, label="impassable")
    fig.legend(handles=[swatch], loc="center right", fontsize=8, frameon=False)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba()).copy()


def grid_indices(n: int, most: int) -> np.ndarray:
    """At most ``most`` sample indices spread evenly over ``0 .. n-1``, both ends included."""
    return np.unique(np.linspace(0, n - 1, min(n, most)).round().astype(np.int64))


def terrain_grid(world: World, max_side: int = 200) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The decimated terrain surface: vertices, triangles and normals.

    Returns
    -------
    vertices : (n_r, n_c, 3) float32, metres
        Elevation samples at the centres of their squares (every ``k``-th sample).
    triangles : (2 (n_r-1)(n_c-1), 3) uint32
        Counter-clockwise seen from above, indices into ``vertices.reshape(-1, 3)``.
    normals : (n_r, n_c, 3) float32, unit

    Examples
    --------
    >>> w = World(elevation=np.tile(np.arange(5.0), (5, 1)), resolution=1.0)  # z = x - 0.5
    >>> v, tri, nrm = terrain_grid(w, max_side=3)
    >>> v.shape, tri.shape, v[0, 1].tolist(), [round(float(u), 3) + 0.0 for u in nrm[0, 0]]
    ((3, 3, 3), (8, 3), [2.5, 0.5, 2.0], [-0.707, 0.0, 0.707])
    """
    rows, cols = grid_indices(world.shape[0], max_side), grid_indices(world.shape[1], max_side)
    xs = world.origin[0] + (cols + 0.5) * world.resolution
    ys = world.origin[1] + (rows + 0.5) * world.resolution
    z = world.elevation[np.ix_(rows, cols)]
    x, y = np.meshgrid(xs, ys)
    vertices = np.stack([x, y, z], axis=-1).astype(np.float32)
    dz_dy, dz_dx = np.gradient(z, ys, xs)
    normals = np.stack([-dz_dx, -dz_dy, np.ones_like(z)], axis=-1)
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    n_r, n_c = z.shape
    a = (np.arange(n_r - 1)[:, None] * n_c + np.arange(n_c - 1)[None, :]).ravel()
    b, c, d = a + 1, a + n_c, a + n_c + 1
    triangles = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)]).astype(np.uint32)
    return vertices, triangles, normals.astype(np.float32)


def sample_image(image: np.ndarray, world: World, xy: np.ndarray) -> np.ndarray:
    """Pixels at ``(..., 2)`` points (m) of an ``(h, w, 3)`` image of the world, row 0 south."""
    h, w = image.shape[:2]
    width, height = world.size_m
    col = np.clip(((xy[..., 0] - world.origin[0]) * w / width).astype(np.int64), 0, w - 1)
    row = np.clip(((xy[..., 1] - world.origin[1]) * h / height).astype(np.int64), 0, h - 1)
    return image[row, col, :3]


def map_cells(xy: np.ndarray, shape: tuple[int, int], cell_size: float, world: World):
    cells = xy_to_cells(xy, cell_size, world.origin)
    return np.clip(cells[..., 0], 0, shape[0] - 1), np.clip(cells[..., 1], 0, shape[1] - 1)


def lift_path(world: World, xy: np.ndarray, lift_m: float, step_m: float) -> np.ndarray:
    """Resample a ``(K, 2)`` polyline every ``step_m`` metres and set z to ground + ``lift_m``.

    Returns
    -------
    (M, 3) float32, metres
        Every original vertex is kept, so corners stay sharp.

    Examples
    --------
    >>> w = World(elevation=np.full((4, 4), 2.0), resolution=1.0)
    >>> lift_path(w, np.array([[0.5, 0.5], [2.5, 0.5]]), 0.5, 1.0).tolist()
    [[0.5, 0.5, 2.5], [1.5, 0.5, 2.5], [2.5, 0.5, 2.5]]
    """
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if len(xy) > 1:
        seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        extra = np.linspace(0.0, s[-1], max(2, math.ceil(s[-1] / step_m) + 1))
        s_all = np.union1d(s, extra)
        xy = np.stack([np.interp(s_all, s, xy[:, 0]), np.interp(s_all, s, xy[:, 1])], axis=1)
    z = world.height_at(xy) + lift_m
    return np.column_stack([xy, z]).astype(np.float32)


def check_path(key: str, i: int, xy: Any) -> np.ndarray:
    return check_polyline(xy, f"paths[{key!r}][{i}]", min_points=1)


def check_trace(planner: str, i: int, rollout: Any) -> dict[str, np.ndarray]:
    where = f"rollouts[{planner!r}][{i}]"
    trace = getattr(rollout, "trace", None)
    if not isinstance(getattr(rollout, "verdict", None), str) or not isinstance(trace, Mapping):
        raise InputError(
            f"{where} must have a str verdict and a trace dict (a sim.rollout.Rollout)"
        )
    missing = [f for f in TRACE_KEYS if f not in trace]
    if missing:
        raise InputError(f"{where}.trace lacks the fields {missing}")
    out = {f: np.asarray(trace[f], dtype=np.float64) for f in TRACE_KEYS}
    n = len(out["t"])
    widths = {"pos": 3, "quat_wxyz": 4, "wheel_torque": 4}
    for name, arr in out.items():
        want = (n, widths[name]) if name in widths else (n,)
        if arr.shape != want:
            raise InputError(f"{where}.trace[{name!r}] has shape {arr.shape}, expected {want}")
    if n and (np.any(np.diff(out["t"]) < 0) or not np.all(np.isfinite(out["t"]))):
        raise InputError(f"{where}.trace['t'] must be finite and non-decreasing")
    return out


def decimate(t: np.ndarray, rate_hz: float) -> np.ndarray:
    """Indices of samples at least ``1 / rate_hz`` apart, the first and the last one kept."""
    if len(t) <= 2:
        return np.arange(len(t))
    bins = np.floor((t - t[0]) * rate_hz).astype(np.int64)
    keep = np.flatnonzero(np.diff(bins, prepend=-1) > 0)
    return np.union1d(keep, [len(t) - 1])
