"""Paper-style figures of learned costs, path precision and training, written as PNG files.

- :func:`cost_maps_figure` (the paper's Fig. 1): the aerial image beside cost maps, e.g. the
  hybrid learned cost, the geometric learned cost and the true cost, with paths laid over them.
- :func:`cost_difference_figure` (Fig. 2): geometric minus hybrid cost, after normalising each
  map with :func:`normalize_cost`, on a diverging colour map centred at 0.
- :func:`precision_figure` (Fig. 3): the mismatch count and the precision of every held-out
  trajectory, one series per model, with each model's median as a line.
- :func:`training_curves_figure`: the objective and the precisions per LEARCH iteration.
- :func:`labelled_path_map`: driven or planned paths over a map, coloured by a label each
  (the rollout verdicts of :mod:`sim.outcomes`, say).

Maps are drawn in metres with ``imshow(origin="lower", extent=...)``, so row 0 is at the bottom
(south) as in :mod:`learch.grid`. Non-finite (impassable) cells are drawn grey. Figures are
built on :class:`matplotlib.figure.Figure` with the Agg canvas (no pyplot state, no display)
and saved through :func:`learch.fileio.atomic_write`.
"""

from __future__ import annotations

import io
import os
import warnings
from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.colors import ListedColormap, TwoSlopeNorm
from matplotlib.figure import Figure

from learch.checks import check_history
from learch.errors import InputError
from learch.fileio import atomic_write
from learch.grid import check_cell_size

Extent = tuple[float, float, float, float]

_IMPASSABLE = "0.55"
_PATH_STYLES = ("w-", "c--", "m:", "y-.", "k-")
_DPI = 110


def grid_extent(
    shape: tuple[int, int], cell_size: float, origin: tuple[float, float] = (0.0, 0.0)
) -> Extent:
    """``(x0, x1, y0, y1)`` in metres of a grid of ``shape`` cells, for ``imshow(extent=...)``.

    Examples
    --------
    >>> grid_extent((50, 25), 4.0, (10.0, 0.0))
    (10.0, 110.0, 0.0, 200.0)
    """
    h = check_cell_size(cell_size)
    return (
        float(origin[0]),
        float(origin[0] + shape[1] * h),
        float(origin[1]),
        float(origin[1] + shape[0] * h),
    )


def normalize_cost(cost: np.ndarray) -> np.ndarray:
    """Scale a cost map to [0, 1] by its 1st and 99th percentiles over the finite cells.

    Values below the 1st percentile become 0, above the 99th become 1; non-finite cells become
    NaN. Learned cost maps of different models (and rules) have unrelated scales; this makes
    them comparable cell by cell while one extreme cell cannot flatten the rest.

    Parameters
    ----------
    cost : (R, C) float

    Returns
    -------
    (R, C) float64 in [0, 1], NaN where ``cost`` is not finite.

    Examples
    --------
    >>> normalize_cost(np.array([[0.0, 5.0], [10.0, np.inf]])).round(2).tolist()
    [[0.0, 0.5], [1.0, nan]]
    """
    c = _grid(cost, "cost")
    finite = np.isfinite(c)
    out = np.full(c.shape, np.nan)
    if not finite.any():
        return out
    lo, hi = np.percentile(c[finite], [1.0, 99.0])
    span = hi - lo
    out[finite] = 0.0 if span <= 0 else np.clip((c[finite] - lo) / span, 0.0, 1.0)
    return out


def _grid(a: np.ndarray, name: str) -> np.ndarray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim != 2 or min(arr.shape) < 1:
        raise InputError(f"{name} must be a 2-D (R, C) map, got shape {arr.shape}")
    return arr


def _extent(extent: Sequence[float]) -> Extent:
    e = tuple(float(v) for v in extent)
    if len(e) != 4 or not np.all(np.isfinite(e)) or e[1] <= e[0] or e[3] <= e[2]:
        raise InputError(f"extent must be (x0, x1, y0, y1) metres with x1 > x0, y1 > y0, got {e}")
    return e  # type: ignore[return-value]


def _save(fig: Figure, path: str | os.PathLike) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=_DPI)
    with atomic_write(path, "wb") as handle:
        handle.write(buf.getvalue())


def _cmap(name: str):
    from matplotlib import colormaps

    return colormaps[name].with_extremes(bad=_IMPASSABLE)


def _cost_image(fig, ax, c: np.ndarray, ext, cmap, label: str) -> None:
    """Draw cost grid ``c`` (row 0 south) with robust colour limits and a labelled colour bar."""
    lo, hi = _robust_limits(c)
    im = ax.imshow(
        np.ma.masked_invalid(c),
        origin="lower",
        extent=ext,
        cmap=cmap,
        vmin=lo,
        vmax=hi,
        interpolation="nearest",
    )
    fig.colorbar(im, ax=ax, shrink=0.8, label=label)


def _robust_limits(c: np.ndarray) -> tuple[float, float]:
    finite = c[np.isfinite(c)]
    if finite.size == 0:
        return 0.0, 1.0
    lo, hi = np.percentile(finite, [1.0, 99.0])
    return (float(lo), float(hi)) if hi > lo else (float(lo), float(lo) + 1.0)


def _map_axes(ax, title: str, extent: Extent) -> None:
    ax.set_title(title)
    ax.set_xlabel("x (m, east)")
    ax.set_ylabel("y (m, north)")
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")


def _draw_paths(ax, paths: Mapping[str, np.ndarray] | None) -> None:
    if not paths:
        return
    for i, (label, xy) in enumerate(paths.items()):
        xy = np.asarray(xy, dtype=np.float64)
        if xy.ndim != 2 or xy.shape[1] != 2:
            raise InputError(f"paths[{label!r}] must be (K, 2) x, y metres, got {xy.shape}")
        ax.plot(xy[:, 0], xy[:, 1], _PATH_STYLES[i % len(_PATH_STYLES)], lw=1.5, label=label)
    ax.legend(loc="upper right", fontsize="small", framealpha=0.7)


def cost_maps_figure(
    path: str | os.PathLike,
    cost_maps: Mapping[str, np.ndarray],
    extent: Sequence[float],
    aerial: np.ndarray | None = None,
    paths: Mapping[str, np.ndarray] | None = None,
    title: str | None = None,
) -> None:
    """Fig. 1: the aerial image beside cost maps, with optional paths overlaid.

    Parameters
    ----------
    path : path-like
        The PNG to write.
    cost_maps : mapping of str to (R, C) float
        Panel title to cost map, drawn in order (e.g. hybrid, geometric, true). Colour limits
        are each map's 1st and 99th percentiles; non-finite cells are grey.
    extent : (x0, x1, y0, y1), metres
        Area the maps (and the aerial image) cover.
    aerial : (H, W, 3) uint8, optional
        The aerial image, row 0 south; drawn as the first panel.
    paths : mapping of str to (K, 2) float, metres, optional
        Paths drawn on every panel, labelled in a legend.
    title : str, optional
        Title of the whole figure.
    """
    ext = _extent(extent)
    if not cost_maps:
        raise InputError("cost_maps must hold at least one map")
    n = len(cost_maps) + (aerial is not None)
    fig = Figure(figsize=(4.6 * n, 4.4), layout="constrained")
    axes = fig.subplots(1, n, squeeze=False)[0]
    i = 0
    if aerial is not None:
        img = np.asarray(aerial)
        if img.ndim != 3 or img.shape[2] not in (3, 4):
            raise InputError(f"aerial must be an (H, W, 3) image, got shape {img.shape}")
        axes[0].imshow(img, origin="lower", extent=ext, interpolation="nearest")
        _map_axes(axes[0], "aerial image", ext)
        _draw_paths(axes[0], paths)
        i = 1
    cmap = _cmap("viridis")
    for ax, (name, cost) in zip(axes[i:], cost_maps.items(), strict=True):
        c = _grid(cost, f"cost_maps[{name!r}]")
        _cost_image(fig, ax, c, ext, cmap, "cost (grey: impassable)")
        _map_axes(ax, name, ext)
        _draw_paths(ax, paths)
    if title:
        fig.suptitle(title)
    _save(fig, path)


def cost_difference_figure(
    path: str | os.PathLike,
    geometric: np.ndarray,
    hybrid: np.ndarray,
    extent: Sequence[float],
    labels: tuple[str, str] = ("geometric", "hybrid"),
) -> np.ndarray:
    """Fig. 2: ``normalize_cost(geometric) - normalize_cost(hybrid)``, diverging around 0.

    Red cells cost relatively more under the first map, blue cells under the second. Both maps
    are first scaled to [0, 1] by :func:`normalize_cost`, so the difference lies in [-1, 1].

    Returns
    -------
    (R, C) float64
        The difference that was drawn (NaN where either map is not finite).
    """
    g = _grid(geometric, "geometric")
    hyb = _grid(hybrid, "hybrid")
    if g.shape != hyb.shape:
        raise InputError(f"geometric and hybrid must have one shape, got {g.shape}, {hyb.shape}")
    ext = _extent(extent)
    diff = normalize_cost(g) - normalize_cost(hyb)
    fig = Figure(figsize=(6.4, 5.4), layout="constrained")
    ax = fig.subplots()
    im = ax.imshow(
        np.ma.masked_invalid(diff),
        origin="lower",
        extent=ext,
        cmap=_cmap("RdBu_r"),
        norm=TwoSlopeNorm(vcenter=0.0, vmin=-1.0, vmax=1.0),
        interpolation="nearest",
    )
    fig.colorbar(im, ax=ax, shrink=0.85, label="normalised cost difference")
    title = f"{labels[0]} − {labels[1]}\n(each map scaled to [0, 1] by its 1st–99th percentiles)"
    _map_axes(ax, title, ext)
    _save(fig, path)
    return diff


def precision_figure(
    path: str | os.PathLike,
    per_trajectory: Mapping[str, Mapping[str, Sequence[float]]],
    metric: str = "precision",
) -> None:
    """Fig. 3: per-trajectory mismatch count and precision, one series per model.

    Parameters
    ----------
    path : path-like
        The PNG to write.
    per_trajectory : mapping of str to mapping
        Model name to its per-trajectory table (``evaluate_paths(...)["per_trajectory"]``),
        holding at least ``"mismatch"`` and ``metric`` lists over the same trajectories.
    metric : str
        The precision-like metric of the lower panel (``"precision"`` or
        ``"precision_within_one"``).
    """
    if not per_trajectory:
        raise InputError("per_trajectory must hold at least one model")
    fig = Figure(figsize=(10.5, 6.4), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    for i, (name, table) in enumerate(per_trajectory.items()):
        for key in ("mismatch", metric):
            if key not in table:
                raise InputError(f"per_trajectory[{name!r}] has no {key!r} list")
        colour = f"C{i}"
        for ax, key in ((top, "mismatch"), (bottom, metric)):
            v = np.array([np.nan if x is None else x for x in table[key]], dtype=np.float64)
            t = np.arange(1, v.size + 1)
            ax.plot(t, v, "o-", color=colour, ms=3, lw=0.8, alpha=0.85, label=name)
            if np.isfinite(v).any():
                med = float(np.nanmedian(v))
                ax.axhline(med, color=colour, ls="--", lw=1.2, label=f"{name} median {med:.3g}")
    top.set_title("planned states not on the example path, per held-out trajectory")
    top.set_ylabel("mismatch (cells)")
    bottom.set_title(f"{metric.replace('_', ' ')} per held-out trajectory")
    bottom.set_ylabel(metric.replace("_", " "))
    bottom.set_xlabel("trajectory")
    bottom.set_ylim(-0.02, 1.02)
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
        ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    _save(fig, path)


def training_curves_figure(
    path: str | os.PathLike,
    histories: Mapping[str, Sequence[Mapping[str, float]]],
    objective_key: str = "objective",
    precision_keys: Sequence[str] = ("train_precision", "val_precision"),
) -> None:
    """The LEARCH objective (eq. 7) and the precisions per iteration, one colour per model.

    Parameters
    ----------
    path : path-like
        The PNG to write.
    histories : mapping of str to sequence of mapping
        Model name to its training log: one record per iteration. A record lacking a key (or
        holding ``None``) leaves a gap.
    objective_key : str
        Record key of the objective.
    precision_keys : sequence of str
        Record keys of the precisions drawn in the right panel (solid, dashed, dotted).
    """
    if not histories:
        raise InputError("histories must hold at least one training log")
    histories = {n: check_history(r, f"histories[{n!r}]") for n, r in histories.items()}

    def series(records: Sequence[Mapping[str, float]], key: str) -> np.ndarray:
        return np.array([np.nan if r.get(key) is None else r[key] for r in records], np.float64)

    # Absurd values (a hand-edited history of 1e308) are drawn as well as matplotlib can; its
    # overflow warnings are not the caller's concern.
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        fig = Figure(figsize=(10.0, 4.0), layout="constrained")
        left, right = fig.subplots(1, 2)
        for i, (name, records) in enumerate(histories.items()):
            it = np.arange(1, len(records) + 1)
            left.plot(it, series(records, objective_key), "o-", color=f"C{i}", ms=3, label=name)
            for j, key in enumerate(precision_keys):
                p = series(records, key)
                if np.isfinite(p).any():
                    style = ("-", "--", ":", "-.")[j % 4]
                    right.plot(it, p, style, color=f"C{i}", marker=".", label=f"{name} {key}")
        left.set(title="objective (eq. 7)", xlabel="iteration", ylabel="objective")
        if all(np.nanmin(series(r, objective_key), initial=np.inf) > 0 for r in histories.values()):
            left.set_yscale("log")
        right.set(title="precision", xlabel="iteration", ylabel="precision", ylim=(-0.02, 1.02))
        for ax in (left, right):
            ax.grid(alpha=0.3)
            ax.legend(fontsize="small")
        _save(fig, path)


def labelled_path_map(
    path: str | os.PathLike,
    background: np.ndarray,
    extent: Sequence[float],
    paths: Sequence[np.ndarray],
    labels: Sequence[str],
    colours: Mapping[str, str],
    title: str = "paths",
    background_label: str = "cost",
) -> None:
    """Paths over a map, each coloured by its label (a rollout verdict, say), with a legend.

    Parameters
    ----------
    path : path-like
        The PNG to write.
    background : (R, C) float or (H, W, 3) uint8
        A cost map (drawn in grey levels, with a colour bar) or an aerial image.
    extent : (x0, x1, y0, y1), metres
    paths : sequence of (K_i, 2) float, metres
        Driven (or planned) paths; each starts with a circle and ends with a cross.
    labels : sequence of str, one per path
        Keys of ``colours``.
    colours : mapping of str to a matplotlib colour
        The colour of each label; the legend lists the labels in this mapping's order.
    """
    ext = _extent(extent)
    if len(paths) != len(labels):
        raise InputError(f"paths and labels must pair up, got {len(paths)} and {len(labels)}")
    unknown = sorted(set(labels) - set(colours))
    if unknown:
        raise InputError(f"labels {unknown} have no colour; known: {list(colours)}")
    fig = Figure(figsize=(6.4, 5.6), layout="constrained")
    ax = fig.subplots()
    bg = np.asarray(background)
    if bg.ndim == 3:
        ax.imshow(bg, origin="lower", extent=ext, interpolation="nearest")
    else:
        c = _grid(bg, "background")
        levels = np.linspace(0.95, 0.35, 256)[:, None].repeat(3, axis=1)
        grey = ListedColormap(levels).with_extremes(bad="0.15")
        _cost_image(fig, ax, c, ext, grey, f"{background_label} (black: impassable)")
    seen: dict[str, int] = {}
    for xy, label in zip(paths, labels, strict=True):
        xy = np.asarray(xy, dtype=np.float64)
        if xy.ndim != 2 or xy.shape[1] != 2 or len(xy) == 0:
            raise InputError(f"each path must be (K, 2) x, y metres with K >= 1, got {xy.shape}")
        colour = colours[label]
        ax.plot(xy[:, 0], xy[:, 1], "-", color=colour, lw=1.6)
        ax.plot(*xy[0], "o", color=colour, ms=4)
        ax.plot(*xy[-1], "x", color=colour, ms=6)
        seen[label] = seen.get(label, 0) + 1
    for label in colours:
        if label in seen:
            ax.plot([], [], "-", color=colours[label], label=f"{label} ({seen[label]})")
    if seen:
        ax.legend(loc="upper right", fontsize="small", framealpha=0.8)
    _map_axes(ax, title, ext)
    _save(fig, path)
