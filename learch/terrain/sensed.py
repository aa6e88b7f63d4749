"""Annotations sensed from a point cloud: the same :class:`~learch.terrain.annotate.Annotations`
that :func:`~learch.terrain.annotate.annotate` codes from the ground truth, measured from LiDAR
returns instead, so every downstream tool takes either.

Only the points' coordinates are used (never their hit classes), and of the world only its
extent, CRS and id, which fix the cell grid. The steps, all vectorised over the map:

1. **Ground.** A raster of the lowest return per ``pixel`` (empty pixels take their nearest
   neighbour's) is filtered by a progressive morphological filter (Zhang et al. 2003): grey
   openings with growing ``ground_windows``; a pixel that stands more than ``ground_slope``
   times the window's growth (at most ``ground_max_step``) above the opened surface is not
   ground. The returns within ``ground_tol`` of that surface are ground; the ground raster is
   then their mean height per pixel, holes filled inwards from their rims, and every return's
   height above ground is measured from it (bilinear).
2. **Ground plane.** Per cell, ``cga.fit_plane`` of the ground returns in the cell-local frame
   (origin at the cell centre and the mean ground height of its pixels), refitted once without
   the returns farther than ``2.5`` RMS (at least ``ground_tol``) from the first plane. The
   ``cell`` slope coding is its angle; the ``robot`` coding takes the steepest slope of the
   ground raster in the cell (central differences), leaning the fitted plane's way. Where a
   *ceiling* is given (:func:`carve`: the lowest height a ray passed at over each pixel), a
   pixel without a ground return is lowered to it first: the ground there lies below the rays
   that crossed it, so an edge whose drop the sensor could not see (the far side of a ravine's
   rim, seen from the rim) reads as the drop it at least is, not as the level ground the hole
   filling would make of it.
3. **Objects.** The other returns are clustered: 8-connected components of the occupied
   ``cluster_pixel`` raster. Each cluster of at least ``min_cluster_points`` is fitted with
   ``cga.fit_sphere`` and classed from its geometry: **vegetation** if rays pass through it
   (ground returns make more than ``veg_pass`` of the returns in its footprint), or its returns
   scatter in depth (median per-pixel spread of their distances from the fitted sphere above
   ``veg_scatter``), or they do not lie
   on the fitted sphere (RMS residual above ``rock_residual`` of its radius), or its top stands
   lower than ``min_rock_height`` (ground cover), or lower than ``min_rock_aspect`` times the
   radius of a disc of its footprint's area (a low, wide sheet: ground cover, a canopy, or
   ground the filter lifted); else **rubble** (a rock is a closed surface that stops every
   ray, and rocks stand about as tall as they are wide). A pile of touching rocks is one
   cluster, as wide as the pile and rubble all the same. Smaller clusters count as vegetation.
4. **Codes.** On the ``pixel`` raster, a rock column is the mean height of a pixel's rubble
   returns above the ground, a vegetation column the share of the pixel's returns that are
   vegetation times their highest height; the rubble flag, the rubble and vegetation spheres
   and the vegetation density follow from the columns exactly as
   :func:`learch.terrain.cells.cell_stats` derives them from the truth, except that a cell's
   vegetation is measured over its pixels that hold a return: a pixel no ray reached (behind
   a canopy, seen from a mast) is unknown, not bare.

Cells with fewer than ``min_ground_points`` ground returns are *sparse*: they get the ground
plane of the nearest cell that is not, no rubble and no vegetation (the features then read them
as open, level ground), and :attr:`SensedReport.sparse` marks them.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, fields

import numpy as np
from scipy import ndimage

import cga
from learch.errors import InputError
from learch.names import SLOPE_SCALE
from learch.terrain._carve import carve as _compiled_carve
from learch.terrain._fill import fill as _compiled_fill
from learch.terrain.annotate import (
    RUBBLE_MIN_COVER,
    RUBBLE_MIN_HEIGHT,
    Annotations,
    check_slope_scale,
    tilted_normal,
)
from learch.terrain.cells import mass_sphere
from learch.terrain.pointcloud import PointCloud, check_cloud
from learch.world.world import World

LABEL_GROUND = 0
"""Point label of a ground return (:attr:`SensedReport.label`)."""
LABEL_RUBBLE = 1
"""Point label of a return classed as rubble."""
LABEL_VEGETATION = 2
"""Point label of a return classed as vegetation."""
_FIT_MAX = 256  # points per set fed to a fit: an evenly spaced subset of larger sets


@dataclass(frozen=True)
class SensedConfig:
    """How returns become annotations (module docstring); the defaults run."""

    pixel: float = 0.5
    """Edge of the ground and column rasters, metres; divides the cell size."""
    cluster_pixel: float = 0.25
    """Edge of the raster on which objects are clustered, metres."""
    ground_windows: tuple[float, ...] = (1.0, 2.0, 3.0, 4.5)
    """Opening windows of the morphological ground filter, metres, growing; the last must
    exceed the widest object."""
    ground_slope: float = 0.2
    """Height step per metre of window growth the ground filter allows on level terrain, m/m;
    the terrain's own slope around a pixel (at the widest window) is added to it."""
    ground_max_step: float = 2.5
    """Largest height step the ground filter allows in one opening, metres."""
    ground_tol: float = 0.1
    """Height above the ground surface up to which a return is ground, metres."""
    min_ground_points: int = 8
    """Fewest ground returns of a cell that is not sparse."""
    min_cluster_points: int = 6
    """Fewest returns of a cluster that is fitted and may be rubble."""
    veg_pass: float = 0.05
    """Share of ground returns in a cluster's footprint (its core) above which it is
    vegetation."""
    veg_scatter: float = 0.08
    """Median per-pixel spread (m) of a cluster's distances from its sphere above which it is
    vegetation."""
    rock_residual: float = 0.15
    """RMS distance of a cluster's returns from its fitted sphere, in radii, above which it
    is vegetation."""
    min_rock_height: float = 0.3
    """Height above the ground (m) the top of a rubble cluster reaches at least; lower clusters
    are ground cover (vegetation)."""
    min_rock_aspect: float = 0.3
    """Height of a rubble cluster's top over the radius of a disc of its footprint's area, at
    least. A rock of the generated worlds stands 0.6-1.25 times its base radius and a pile of
    them less; the ground the filter lifts off knolls and ravine rims, and wide canopies that
    stop every ray, stand about a quarter of it (chosen on the training worlds ``mixed-1`` and
    ``mixed-2``, ``docs/sensing.md``)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            for v in value if isinstance(value, tuple) else (value,):
                if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v):
                    raise InputError(f"SensedConfig.{f.name} must be finite numbers, got {value!r}")
                if v <= 0 and f.name not in ("veg_pass",):
                    raise InputError(f"SensedConfig.{f.name} must be > 0, got {value!r}")
        w = self.ground_windows
        if not w or any(b <= a for a, b in itertools.pairwise(w)):
            raise InputError(f"SensedConfig.ground_windows must grow, got {w!r}")
        for name in ("min_ground_points", "min_cluster_points"):
            if not isinstance(getattr(self, name), int) or getattr(self, name) < 4:
                raise InputError(f"SensedConfig.{name} must be an integer >= 4")


@dataclass(frozen=True, eq=False)
class SensedReport:
    """What :func:`annotate_cloud` found besides the annotations."""

    sparse: np.ndarray
    """(R, C) bool, cells with too few ground returns (filled as the module docstring says)."""
    points: np.ndarray
    """(R, C) int64, returns per cell."""
    label: np.ndarray
    """(N,) uint8, class of each return of the cloud used (:data:`LABEL_GROUND` ...)."""
    cloud: PointCloud
    """The returns over the map that were used."""


def _pixels(xy: np.ndarray, origin, pixel: float, shape) -> np.ndarray:
    """Flat index of the ``pixel`` raster of ``shape`` holding each point (clipped to it)."""
    col = np.clip(((xy[:, 0] - origin[0]) // pixel).astype(np.int64), 0, shape[1] - 1)
    row = np.clip(((xy[:, 1] - origin[1]) // pixel).astype(np.int64), 0, shape[0] - 1)
    return row * shape[1] + col


def _fill(raster: np.ndarray) -> np.ndarray:
    """NaN pixels filled inwards from their rims, each ring the mean of its known neighbours
    (:func:`learch.terrain._fill.fill`, compiled); a copy."""
    return _compiled_fill(np.array(raster, dtype=np.float64, order="C"))


def _bilinear(raster: np.ndarray, xy: np.ndarray, origin, pixel: float) -> np.ndarray:
    """``raster`` (pixel centres) interpolated at ``xy`` (n, 2)."""
    rows = (xy[:, 1] - origin[1]) / pixel - 0.5
    cols = (xy[:, 0] - origin[0]) / pixel - 0.5
    return ndimage.map_coordinates(raster, [rows, cols], order=1, mode="nearest")


def _opening(z: np.ndarray, size: int) -> np.ndarray:
    """Grey opening of ``z`` by a ``size`` square, the raster extended linearly beyond its
    edges (odd reflection), so a plane comes out unchanged up to the map's edges."""
    pad = size
    big = np.pad(z, pad, mode="reflect", reflect_type="odd")
    return ndimage.grey_opening(big, size=(size, size), mode="nearest")[pad:-pad, pad:-pad]


def ground_surface(
    xyz: np.ndarray, origin, shape: tuple[int, int], config: SensedConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Step 1 of the module docstring: the ground raster and each return's height above it.

    Returns
    -------
    ground : (H, W) float64
        Ground height per ``config.pixel`` (row 0 south), metres.
    height : (N,) float64
        Height of each return above the ground, metres.
    """
    p = config.pixel
    flat = _pixels(xyz[:, :2], origin, p, shape)
    low = np.full(shape[0] * shape[1], np.inf)
    np.minimum.at(low, flat, xyz[:, 2])
    low = low.reshape(shape)
    empty = ~np.isfinite(low)
    if empty.any():
        nearest = ndimage.distance_transform_edt(empty, return_distances=False, return_indices=True)
        low = low[tuple(nearest)]
    sizes = [max(1, round(window / p) | 1) for window in config.ground_windows]
    # The terrain's own steepness, from the surface opened at the widest window (no objects
    # left), at its steepest around each pixel: ravine walls and their rims may drop steeply.
    trend = _opening(low, sizes[-1])
    gy, gx = np.gradient(trend, p)
    steep = ndimage.maximum_filter(np.hypot(gx, gy), size=sizes[-1], mode="nearest")
    surface, objects, previous = low, np.zeros(shape, bool), 1
    for size in sizes:
        opened = _opening(surface, size)
        step = (config.ground_slope + steep**2) * (size - previous) * p
        objects |= low - opened > np.clip(step, config.ground_tol, config.ground_max_step)
        surface, previous = opened, size
    # an object's low flanks pass the filter: its margin of one pixel is not ground either
    objects = ndimage.binary_dilation(objects, structure=np.ones((3, 3)))
    first = np.where(objects | empty, np.nan, low)
    first = _fill(first)
    # The lowest return of a pixel on a slope lies at its downhill edge: up to the slope times
    # the pixel's diagonal below the pixel's mean ground, hence the slope-scaled tolerance.
    reach = config.ground_tol + steep.ravel()[flat] * p * np.sqrt(2.0)
    near = xyz[:, 2] - _bilinear(first, xyz[:, :2], origin, p) <= reach
    total = np.bincount(flat[near], weights=xyz[near, 2], minlength=low.size)
    count = np.bincount(flat[near], minlength=low.size)
    ground = np.where(count > 0, total / np.maximum(count, 1), np.nan).reshape(shape)
    ground = _fill(np.where(objects, np.nan, ground))
    return ground, xyz[:, 2] - _bilinear(ground, xyz[:, :2], origin, p)


def carve(
    ceiling: np.ndarray,
    origin,
    pixel: float,
    station: np.ndarray,
    ends: np.ndarray,
    stop: float | None = None,
) -> np.ndarray:
    """Lower the ceiling raster under the rays of one scan: the free space the rays crossed.

    Each ray runs from ``station`` to one of ``ends``; every pixel it passes over (sampled
    every quarter pixel) gets the least of its ceiling and the ray's height there, except
    within ``stop`` metres (horizontally, default one pixel) of the ray's end, where a grazing
    ray runs within the range noise of the ground it meets.

    Parameters
    ----------
    ceiling : (H, W) float64
        Updated in place; ``inf`` where no ray has passed yet. Row 0 is the south edge.
    origin : (2,) south-west corner of the raster, m
    pixel : float
        Pixel edge, m.
    station : (3,) the sensor's position, m
    ends : (n, 3) the rays' returns, m
    stop : float, optional

    Returns
    -------
    ceiling

    Examples
    --------
    >>> c = np.full((1, 8), np.inf)
    >>> ray = np.array([0.0, 0.25, 1.0]), np.array([[4.0, 0.25, 0.0]])  # z = 1 - x / 4
    >>> carve(c, (0.0, 0.0), 0.5, *ray)[0]  # each pixel's last sample, x = 0.375, 0.875, ...
    array([0.90625, 0.78125, 0.65625, 0.53125, 0.40625, 0.28125, 0.15625,
               inf])
    """
    if ceiling.dtype != np.float64 or ceiling.ndim != 2 or not ceiling.flags.c_contiguous:
        raise InputError("ceiling must be a C-contiguous 2-D float64 raster")
    ends = np.ascontiguousarray(ends, dtype=np.float64).reshape(-1, 3)
    station = np.ascontiguousarray(station, dtype=np.float64).reshape(3)
    stop = float(pixel if stop is None else stop)
    return _compiled_carve(
        ceiling, float(origin[0]), float(origin[1]), float(pixel), station, ends, stop
    )


def fit_groups(points: np.ndarray, group: np.ndarray, n: int, fit, minimum: int) -> np.ndarray:
    """``fit`` (``cga.fit_plane`` or ``cga.fit_sphere``) of the points of each of ``n`` groups.

    Planes are fitted in one pass over all groups (:func:`cga.fit_plane_groups`), spheres in
    one batched call per group size; a group of more than 256 points is fitted on an evenly
    spaced subset of 256.

    Parameters
    ----------
    points : (N, 3) float64
    group : (N,) int64 in [0, n)
    n : int
    fit : callable
        ``(..., K, 3) -> (..., 32)``.
    minimum : int
        Fewest points of a group that is fitted.

    Returns
    -------
    (n, 32) float64
        The fitted entities; zeros for groups of fewer than ``minimum`` points.

    Examples
    --------
    >>> pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [5, 5, 5.0]])
    >>> e = fit_groups(pts, np.array([0, 0, 0, 0, 1]), 2, cga.fit_plane, 3)
    >>> np.round(cga.plane_params(e[0])[0], 9).tolist(), bool(e[1].any())
    ([0.0, 0.0, 1.0], False)
    """
    order = np.argsort(group, kind="stable")
    sorted_points = points[order]
    counts = np.bincount(group, minlength=n)
    starts = np.r_[0, np.cumsum(counts)[:-1]]
    take = np.minimum(counts, _FIT_MAX)
    out = np.zeros((n, 32))
    if fit is cga.fit_plane:  # one pass over every group, whatever their sizes
        ids = np.flatnonzero(counts >= minimum)
        k = take[ids]
        owner = np.repeat(np.arange(len(ids)), k)
        rank = np.arange(len(owner)) - np.repeat(np.cumsum(k) - k, k)
        index = starts[ids][owner] + (rank * counts[ids][owner]) // k[owner]
        out[ids] = cga.fit_plane_groups(sorted_points[index], owner, len(ids))
        return out
    for k in np.unique(take[counts >= minimum]):
        ids = np.flatnonzero((counts >= minimum) & (take == k))
        index = starts[ids, None] + (np.arange(k)[None, :] * counts[ids, None]) // k
        out[ids] = fit(sorted_points[index])
    return out


@dataclass(frozen=True, eq=False)
class Clusters:
    """The above-ground returns' clusters and their geometry (step 3 of the module docstring);
    ``(K + 1,)`` arrays indexed by cluster id, id 0 unused."""

    of: np.ndarray
    """(M,) int64, cluster id of each above-ground return."""
    size: np.ndarray
    """Returns per cluster."""
    passed: np.ndarray
    """Share of ground returns among all returns of the cluster's footprint pixels."""
    scatter: np.ndarray
    """Median over the cluster's pixels of the standard deviation of the returns' distances
    from the fitted sphere, m."""
    residual: np.ndarray
    """RMS distance of the returns from the fitted sphere, in radii (inf where not fitted)."""
    center: np.ndarray
    """(K + 1, 3) centre of the fitted sphere, m."""
    radius: np.ndarray
    """Radius of the fitted sphere, m."""
    top: np.ndarray
    """Height of the cluster's highest return above the ground, m."""
    area: np.ndarray
    """Footprint of the cluster (its occupied pixels), m^2."""


def clusters(xyz, height, above, origin, extent, config: SensedConfig) -> Clusters:
    """Cluster the ``above`` returns and measure each cluster (step 3 of the module docstring).

    Parameters
    ----------
    xyz : (N, 3) float64
    height : (N,) float64, height above the ground, m
    above : (N,) bool, the returns that are not ground
    origin : (2,) south-west corner of the map, m
    extent : (2,) width and height of the map, m
    config : SensedConfig
    """
    q = config.cluster_pixel
    shape = (int(np.ceil(extent[1] / q)), int(np.ceil(extent[0] / q)))
    flat = _pixels(xyz[:, :2], origin, q, shape)
    occupied = np.zeros(shape[0] * shape[1], bool)
    occupied[flat[above]] = True
    labels, count = ndimage.label(occupied.reshape(shape), structure=np.ones((3, 3)))
    labels = labels.ravel()
    n_pix, n = labels.size, count + 1
    # the return pattern: ground returns among all returns of the footprint's pixels
    # (on the cluster's core, the pixels whose neighbours all belong to it, where it has one:
    # rays past the rim of a rock meet the ground beside it)
    ground_px = np.bincount(flat[~above], minlength=n_pix)
    above_px = np.bincount(flat[above], minlength=n_pix)
    core = ndimage.binary_erosion(occupied.reshape(shape), structure=np.ones((3, 3))).ravel()
    has_core = np.bincount(labels[core], minlength=n) > 0
    use = np.where(has_core[labels], core, True)
    ground_cl = np.bincount(labels[use], weights=ground_px[use], minlength=n)
    above_cl = np.bincount(labels[use], weights=above_px[use], minlength=n)
    passed = ground_cl / np.maximum(ground_cl + above_cl, 1)
    # a closed surface: the returns lie on a sphere
    of = labels[flat[above]]
    size = np.bincount(of, minlength=n)
    fitted = size >= config.min_cluster_points
    spheres = fit_groups(xyz[above], of, n, cga.fit_sphere, config.min_cluster_points)
    center, radius = cga.sphere_params(np.where(fitted[:, None], spheres, _UNIT_SPHERE))
    # a planar set fits a plane (s0 = 0): no finite sphere, so no closed surface
    planar = ~(np.isfinite(center).all(axis=1) & np.isfinite(radius))
    fitted &= ~planar
    center[planar], radius[planar] = 0.0, 0.0
    distance = np.abs(np.linalg.norm(xyz[above] - center[of], axis=1) - radius[of])
    rms = np.sqrt(np.bincount(of, weights=distance**2, minlength=n) / np.maximum(size, 1))
    residual = np.where(fitted, rms / np.maximum(radius, 1e-9), np.inf)
    # the spread in depth: the standard deviation, per pixel, of the returns' signed distances
    # from the fitted sphere (a surface, however steep, gives none), median over the cluster
    signed = np.linalg.norm(xyz[above] - center[of], axis=1) - radius[of]
    per = np.maximum(above_px, 1)
    s1 = np.bincount(flat[above], weights=signed, minlength=n_pix) / per
    s2 = np.bincount(flat[above], weights=signed * signed, minlength=n_pix) / per
    spread = np.sqrt(np.maximum(s2 - s1 * s1, 0.0))
    several = above_px >= 2
    scatter = np.zeros(n)
    if several.any():
        by, sp = labels[several], spread[several]
        order = np.lexsort((sp, by))
        by, sp = by[order], sp[order]
        first = np.r_[0, np.flatnonzero(np.diff(by)) + 1]
        runs = np.diff(np.r_[first, len(by)])
        scatter[by[first]] = sp[first + runs // 2]
    top = np.zeros(n)
    np.maximum.at(top, of, height[above])
    area = np.bincount(labels, minlength=n) * q * q
    return Clusters(of, size, passed, scatter, residual, center, radius, top, area)


def _classify(xyz, height, above, origin, extent, config: SensedConfig) -> np.ndarray:
    """Step 3: label of every return (ground, rubble, vegetation)."""
    label = np.full(len(xyz), LABEL_GROUND, np.uint8)
    label[above] = LABEL_VEGETATION
    if not above.any():
        return label
    c = clusters(xyz, height, above, origin, extent, config)
    rock = (
        (c.passed <= config.veg_pass)
        & (c.scatter <= config.veg_scatter)
        & (c.residual <= config.rock_residual)
        & (c.top >= config.min_rock_height)
        & (c.top >= config.min_rock_aspect * np.sqrt(c.area / np.pi))
    )
    rock[0] = False
    label[np.flatnonzero(above)[rock[c.of]]] = LABEL_RUBBLE
    return label


_UNIT_SPHERE = cga.sphere(np.zeros(3), 1.0)


def annotate_cloud(
    cloud: PointCloud,
    world: World,
    cell_size: float = 4.0,
    config: SensedConfig | None = None,
    slope_scale: str = SLOPE_SCALE,
    where: str = "cloud",
    ceiling: np.ndarray | None = None,
) -> tuple[Annotations, SensedReport]:
    """Code the cells of ``world``'s map from the returns of ``cloud`` (module docstring).

    Parameters
    ----------
    cloud : PointCloud
        Returns in the world's CRS; only those over the map are used.
    world : World
        Gives the map's extent, CRS and id only.
    cell_size : float
        Cell edge, metres; divides the map and is a whole multiple of ``config.pixel``.
    config : SensedConfig, optional
    slope_scale : {"robot", "cell"}
        How the slope and the ground plane are coded (as :func:`learch.terrain.annotate.annotate`).
    where : str
        Name of the cloud (its file) in error messages.
    ceiling : (H, W) float64, optional
        Over the map at ``config.pixel`` (row 0 south): the height the ground lies below,
        from the rays that crossed each pixel (:func:`carve`; ``inf`` where none did). Used by
        the ``robot`` slope coding only (module docstring, step 2).

    Returns
    -------
    Annotations, SensedReport

    Raises
    ------
    InputError
        If the cloud's CRS is not the world's, no return lies over the map, there are too few
        for any cell's fit, or the cell size does not fit the map or the pixel.
    """
    cfg = SensedConfig() if config is None else config
    check_slope_scale(slope_scale)
    h = float(cell_size)
    xmin, ymin, xmax, ymax = world.bounds
    rows, cols = round((ymax - ymin) / h), round((xmax - xmin) / h)
    k = round(h / cfg.pixel)
    if (
        not h > 0
        or rows < 1
        or cols < 1
        or abs(rows * h - (ymax - ymin)) > 1e-6 * h
        or abs(cols * h - (xmax - xmin)) > 1e-6 * h
    ):
        raise InputError(
            f"cell_size {h:g} m does not divide the map of {xmax - xmin:g} x {ymax - ymin:g} m"
        )
    if abs(k * cfg.pixel - h) > 1e-9 * h:
        raise InputError(f"cell_size {h:g} m is not a whole multiple of the pixel {cfg.pixel:g} m")
    cloud = check_cloud(cloud, world, cfg.min_ground_points, where)
    xyz, origin = cloud.xyz, (xmin, ymin)
    shape = (rows * k, cols * k)
    ground, height = ground_surface(xyz, origin, shape, cfg)
    above = height > cfg.ground_tol
    label = _classify(xyz, height, above, origin, (xmax - xmin, ymax - ymin), cfg)

    cell = _pixels(xyz[:, :2], origin, h, (rows, cols))
    n_cells = rows * cols
    points = np.bincount(cell, minlength=n_cells)
    off = (np.arange(k) + 0.5) * cfg.pixel - h / 2
    v, u = (a.ravel() for a in np.meshgrid(off, off, indexing="ij"))
    gb = _blocks(ground, k)
    center_z = gb.mean(axis=-1)
    centre_x = xmin + (np.arange(cols) + 0.5) * h
    centre_y = ymin + (np.arange(rows) + 0.5) * h
    r_of, c_of = np.divmod(cell, cols)
    local = np.column_stack(
        [xyz[:, 0] - centre_x[c_of], xyz[:, 1] - centre_y[r_of], xyz[:, 2] - center_z.ravel()[cell]]
    )

    is_ground = label == LABEL_GROUND
    n_ground = np.bincount(cell[is_ground], minlength=n_cells)
    sparse = n_ground < cfg.min_ground_points
    normal, d = _robust_plane(local[is_ground], cell[is_ground], n_cells, sparse, cfg)
    if sparse.all():
        raise InputError(
            f"{where}: no cell holds {cfg.min_ground_points} ground returns; "
            "too few points for any fit"
        )
    if sparse.any():
        nearest = ndimage.distance_transform_edt(
            sparse.reshape(rows, cols), return_distances=False, return_indices=True
        )
        take = (nearest[0] * cols + nearest[1]).ravel()
        normal, d = normal[take], d[take]
    normal, d = normal.reshape(rows, cols, 3), d.reshape(rows, cols)
    sparse = sparse.reshape(rows, cols)
    n_pix = shape[0] * shape[1]
    flat = _pixels(xyz[:, :2], origin, cfg.pixel, shape)
    if slope_scale == "robot":
        surface = ground
        if ceiling is not None:
            if np.shape(ceiling) != shape:
                raise InputError(f"ceiling of shape {np.shape(ceiling)} is not the map's {shape}")
            seen = np.bincount(flat[is_ground], minlength=n_pix).reshape(shape) > 0
            surface = np.where(~seen & (ceiling < ground), ceiling, ground)
        gy, gx = np.gradient(surface, cfg.pixel)
        slope = _blocks(np.arctan(np.hypot(gx, gy)), k).max(axis=-1)
        normal = tilted_normal(slope, normal)
    else:
        slope = np.arctan2(np.hypot(normal[..., 0], normal[..., 1]), normal[..., 2])

    returns = np.bincount(flat, minlength=n_pix).astype(np.float64)
    rock = label == LABEL_RUBBLE
    rock_n = np.bincount(flat[rock], minlength=n_pix)
    rock_sum = np.bincount(flat[rock], weights=height[rock], minlength=n_pix)
    rock_h = np.maximum(rock_sum / np.maximum(rock_n, 1), 0.0).reshape(shape)
    veg = label == LABEL_VEGETATION
    veg_share = (np.bincount(flat[veg], minlength=n_pix) / np.maximum(returns, 1)).reshape(shape)
    veg_top = np.zeros(n_pix)
    np.maximum.at(veg_top, flat[veg], np.maximum(height[veg], 0.0))
    veg_top = veg_top.reshape(shape)

    zrel = gb - center_z[..., None]
    rh = _blocks(rock_h, k)
    rock_height_max = rh.max(axis=-1)
    rock_cover = np.mean(rh > 0, axis=-1)
    rubble = (rock_cover >= RUBBLE_MIN_COVER) | (rock_height_max >= RUBBLE_MIN_HEIGHT)
    rubble &= ~sparse
    rubble_center, rubble_radius = mass_sphere(rh, rock_height_max, zrel, u, v, cfg.pixel)
    # A pixel no return reached (behind a canopy, seen from a mast) is unknown, not bare: the
    # foliage of a cell is measured over the pixels seen and stands for the whole cell.
    seen_pixels = _blocks(returns.reshape(shape) > 0, k).sum(axis=-1)
    dens = _blocks(veg_share, k) * (k * k / np.maximum(seen_pixels, 1))[..., None]
    vh = _blocks(veg_top, k)
    mass = dens.sum(axis=-1)
    vegetation = np.where(sparse, 0.0, np.clip(mass / (k * k), 0.0, 1.0))
    veg_height = np.where(mass > 0, (dens * vh).sum(axis=-1) / np.where(mass > 0, mass, 1.0), 0.0)
    veg_center, veg_radius = mass_sphere(dens * vh, veg_height, zrel, u, v, cfg.pixel)
    veg_center = np.where(sparse[..., None], 0.0, veg_center)
    veg_radius = np.where(sparse, 0.0, veg_radius)
    annotations = Annotations(
        vegetation=vegetation,
        rubble=rubble.astype(np.float64),
        slope=slope,
        plane_normal=normal,
        plane_d=d,
        veg_center=veg_center,
        veg_radius=veg_radius,
        rubble_center=np.where(rubble[..., None], rubble_center, 0.0),
        rubble_radius=np.where(rubble, rubble_radius, 0.0),
        cell_size=h,
        origin=origin,
        world_id=world.world_id,
        slope_scale=slope_scale,
    )
    report = SensedReport(
        sparse=sparse, points=points.reshape(rows, cols), label=label, cloud=cloud
    )
    return annotations, report


def _blocks(a: np.ndarray, k: int) -> np.ndarray:
    rows, cols = a.shape[0] // k, a.shape[1] // k
    return a.reshape(rows, k, cols, k).swapaxes(1, 2).reshape(rows, cols, k * k)


def _robust_plane(local, cell, n_cells, sparse, cfg: SensedConfig):
    """Step 2: ``(n, 3)`` unit normals (n_z >= 0) and distances of each cell's ground plane."""
    normal = np.tile([0.0, 0.0, 1.0], (n_cells, 1))
    d = np.zeros(n_cells)
    if sparse.all():
        return normal, d
    level = cga.plane(np.array([0.0, 0.0, 1.0]), 0.0)
    for _ in range(2):
        planes = fit_groups(local, cell, n_cells, cga.fit_plane, cfg.min_ground_points)
        fitted = ~sparse & (np.bincount(cell, minlength=n_cells) >= cfg.min_ground_points)
        n_fit, d_fit = cga.plane_params(np.where(fitted[:, None], planes, level))
        flip = np.where(n_fit[:, 2] < 0, -1.0, 1.0)
        normal = np.where(fitted[:, None], n_fit * flip[:, None], normal)
        d = np.where(fitted, d_fit * flip, d)
        residual = np.abs(np.einsum("ij,ij->i", local, normal[cell]) - d[cell])
        mean_square = np.bincount(cell, weights=residual**2, minlength=n_cells)
        rms = np.sqrt(mean_square / np.maximum(np.bincount(cell, minlength=n_cells), 1))
        keep = residual <= np.maximum(2.5 * rms[cell], cfg.ground_tol)
        local, cell = local[keep], cell[keep]
    return normal, d
