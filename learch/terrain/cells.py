"""Per-cell physical statistics of a world: the ground truth behind annotations and true costs.

A world of resolution ``s`` is cut into square cells of ``cell_size = k s`` (``k`` a whole
number), each holding ``k x k`` elevation samples. :func:`cell_stats` measures, for every cell at
once (the elevation is reshaped into ``(R, k, C, k)`` blocks, rocks and plants are rasterised with
numpy):

- the ground's best-fit plane ``z = zc + gx u + gy v``, least squares in z over the cell's
  samples, in the *cell-local frame*: origin at the cell centre ``(xc, yc)`` and at the mean
  height ``zc`` of the cell's samples, axes those of the world. On a planar cell it is exactly
  ``cga.fit_plane``'s orthogonal (PCA) fit; on a curved one it stays the terrain's mean
  gradient, where the orthogonal fit of a V-shaped ravine cell turns vertical. The plane passes
  through the samples' centroid, so its distance ``d`` from the local origin is 0 up to
  rounding; its unit normal points up. ``slope`` is the angle of that normal from +z;
- ``slope_max``, the steepest sample-scale slope in the cell (central differences), and
  ``roughness``, the RMS orthogonal distance of the samples from the plane;
- rubble: the highest rock surface in the cell, the fraction of its area covered by rocks, and
  the *rubble sphere* of the rock mass: its volume is the cell's rock volume
  ``sum(rock height) * s^2`` over the samples, its centre lies under that volume's centroid at
  half the highest rock's height above the (volume-weighted) mean ground height beneath it;
- vegetation: the mean density of ground cover (grass and plant canopies combined as
  independent layers), its density-weighted height, and the *vegetation sphere*, built the same
  way from the foliage volume ``sum(density * height) * s^2``, its centre at half the
  (density-weighted) vegetation height above the ground beneath it.

A rock is a spherical cap of base radius ``r`` and height ``h`` (its sphere has radius
``(r^2 + h^2) / 2h``), and claims at least the sample nearest its centre at its full height, so
rocks smaller than a sample are not lost; a plant is a column of its canopy radius, height and
density; grass is :data:`GRASS_HEIGHT` tall. A cell without rocks (plants) has a rubble
(vegetation) sphere of radius 0 at the local origin: the point ``e0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from learch.errors import InputError
from learch.grid import check_cell_size, inside, xy_to_cells
from learch.world.world import World

GRASS_HEIGHT = 0.3
"""Height of the grass layer, metres."""


def cell_grid(world: World, cell_size: float) -> tuple[int, int, int]:
    """Check ``cell_size`` against ``world``; return ``(k, R, C)``: samples per cell edge, R, C.

    Raises
    ------
    InputError
        If ``cell_size`` is not > 0, is smaller than the resolution, is not a whole multiple of
        it, or does not divide the map.

    Examples
    --------
    >>> w = World(elevation=np.zeros((16, 24)), resolution=0.5)
    >>> cell_grid(w, 4.0)
    (8, 2, 3)
    """
    h = check_cell_size(cell_size)
    res = world.resolution
    rows, cols = world.shape
    if h < res * (1 - 1e-9):
        raise InputError(f"cell_size {h} m is smaller than the world resolution {res} m")
    ratio = h / res  # may be inf (a subnormal resolution): compared before round()
    if not ratio <= min(rows, cols) * (1 + 1e-9):
        raise InputError(
            f"cell_size {h:g} m is larger than the map of {cols * res:g} x {rows * res:g} m"
        )
    k = round(ratio)
    if abs(k * res - h) > 1e-9 * h:
        raise InputError(f"cell_size {h} m is not a whole multiple of the resolution {res} m")
    if rows % k or cols % k:
        raise InputError(
            f"cell_size {h} m does not divide the map of {rows} x {cols} samples "
            f"({cols * res:g} x {rows * res:g} m)"
        )
    return k, rows // k, cols // k


def blocks(a: np.ndarray, k: int) -> np.ndarray:
    """View an ``(R k, C k, ...)`` sample array as ``(R, C, k k, ...)`` blocks (row-major)."""
    rows, cols = a.shape[0] // k, a.shape[1] // k
    b = a.reshape(rows, k, cols, k, *a.shape[2:]).swapaxes(1, 2)
    return b.reshape(rows, cols, k * k, *a.shape[2:])


@dataclass(frozen=True, eq=False)
class SurfaceLayers:
    """Rocks and vegetation rasterised on a sample grid, row 0 south (:func:`surface_layers`)."""

    rock_height: np.ndarray
    """(H, W) float64, height of the rock surface above the ground, m (0 where bare)."""
    rock_id: np.ndarray
    """(H, W) int64, index of the rock whose surface is highest there, -1 where bare."""
    veg_density: np.ndarray
    """(H, W) float64 in [0, 1], combined density of grass and canopies."""
    veg_height: np.ndarray
    """(H, W) float64, height of the tallest vegetation there, m."""


def _discs(
    xy: np.ndarray, radius: np.ndarray, shape: tuple[int, int], pixel: float, origin
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Samples covered by discs; each disc also claims the sample nearest its centre.

    Discs are handled in groups of equal window size (a handful of groups), so small rocks do
    not pay for the window of the largest canopy. Returns item index, flat sample index,
    distance (m) and an is-centre flag, all ``(P,)``.
    """
    window = np.ceil(radius / pixel).astype(np.int64) + 1
    parts = []
    for m in np.unique(window):
        ids = np.flatnonzero(window == m)
        off = np.arange(-m, m + 1)
        dr, dc = (a.ravel() for a in np.meshgrid(off, off, indexing="ij"))
        col0 = np.floor((xy[ids, 0] - origin[0]) / pixel).astype(np.int64)
        row0 = np.floor((xy[ids, 1] - origin[1]) / pixel).astype(np.int64)
        rows = row0[:, None] + dr[None, :]
        cols = col0[:, None] + dc[None, :]
        dist = np.hypot(
            origin[0] + (cols + 0.5) * pixel - xy[ids, :1],
            origin[1] + (rows + 0.5) * pixel - xy[ids, 1:],
        )
        centre = np.broadcast_to((dr == 0) & (dc == 0), dist.shape)
        keep = ((dist <= radius[ids, None]) | centre) & inside(np.stack([rows, cols], -1), shape)
        item = np.broadcast_to(ids[:, None], keep.shape)[keep]
        parts.append((item, (rows * shape[1] + cols)[keep], dist[keep], centre[keep]))
    if not parts:
        empty = np.zeros(0, np.int64)
        return empty, empty, np.zeros(0), np.zeros(0, bool)
    return tuple(np.concatenate(column) for column in zip(*parts, strict=True))


def cap_sphere_radius(base_radius: np.ndarray, height: np.ndarray) -> np.ndarray:
    """Radius (m) of the sphere whose cap of ``height`` has ``base_radius`` (both m).

    Examples
    --------
    >>> float(cap_sphere_radius(np.array(1.0), np.array(1.0)))
    1.0
    """
    return (base_radius**2 + height**2) / (2.0 * height)


def surface_layers(world: World, pixel_size: float | None = None) -> SurfaceLayers:
    """Rasterise the rocks and the vegetation of ``world`` on a grid of ``pixel_size`` (m).

    The default grid is the elevation grid. ``pixel_size`` must divide the resolution when
    given (used by :mod:`learch.world.aerial` for sharper images); grass is repeated onto finer
    pixels.
    """
    res = world.resolution
    pixel = res if pixel_size is None else check_cell_size(pixel_size, "pixel_size")
    f = round(res / pixel)
    if f < 1 or abs(f * pixel - res) > 1e-9 * res:
        raise InputError(f"pixel_size {pixel} m must divide the resolution {res} m")
    shape = (world.shape[0] * f, world.shape[1] * f)
    size = shape[0] * shape[1]

    item, flat, dist, centre = _discs(world.rock_xy, world.rock_radius, shape, pixel, world.origin)
    r, h = world.rock_radius[item], world.rock_height[item]
    rho = cap_sphere_radius(r, h)
    cap = np.sqrt(np.maximum(rho**2 - np.minimum(dist, r) ** 2, 0.0)) - (rho - h)
    z = np.where(centre, h, np.maximum(cap, 0.0))
    solid = z > 0
    item, flat, z = item[solid], flat[solid], z[solid]
    order = np.lexsort((z, flat))  # by sample, then by height: the last of each run is highest
    last = np.r_[flat[order][1:] != flat[order][:-1], True][: len(order)]
    rock_height = np.zeros(size)
    rock_id = np.full(size, -1, dtype=np.int64)
    rock_height[flat[order][last]] = z[order][last]
    rock_id[flat[order][last]] = item[order][last]

    item, flat, dist, centre = _discs(
        world.plant_xy, world.plant_radius, shape, pixel, world.origin
    )
    inside = (dist <= world.plant_radius[item]) | centre
    item, flat = item[inside], flat[inside]
    d = np.minimum(world.plant_density[item], 1.0 - 1e-12)
    grass = np.repeat(np.repeat(world.grass, f, axis=0), f, axis=1).ravel()
    log_clear = np.log1p(-np.minimum(grass, 1.0 - 1e-12))
    log_clear += np.bincount(flat, weights=np.log1p(-d), minlength=size)
    veg_density = np.clip(-np.expm1(log_clear), 0.0, 1.0)
    veg_height = np.where(grass > 0, GRASS_HEIGHT, 0.0)
    np.maximum.at(veg_height, flat, np.where(d > 0, world.plant_height[item], 0.0))
    return SurfaceLayers(
        rock_height=rock_height.reshape(shape),
        rock_id=rock_id.reshape(shape),
        veg_density=veg_density.reshape(shape),
        veg_height=veg_height.reshape(shape),
    )


@dataclass(frozen=True, eq=False)
class CellStats:
    """Physical statistics of every cell; ``(R, C)`` arrays unless stated, local frames per cell."""

    cell_size: float
    """Edge of a cell, metres."""
    origin: tuple[float, float]
    """South-west corner of the grid, metres (the world's origin)."""
    center_z: np.ndarray
    """Height of each cell-local frame's origin: the mean of the cell's samples, m."""
    plane_normal: np.ndarray
    """(R, C, 3) unit normal of the best-fit ground plane, n_z > 0."""
    plane_d: np.ndarray
    """Distance of that plane from the local origin, m (0 up to rounding, see the module doc)."""
    slope: np.ndarray
    """Angle of the plane from horizontal, rad."""
    slope_max: np.ndarray
    """Steepest sample-scale slope inside the cell, rad."""
    roughness: np.ndarray
    """RMS orthogonal distance of the samples from the plane, m."""
    rock_count: np.ndarray
    """(R, C) int64, number of rocks whose centre lies in the cell."""
    rock_height_max: np.ndarray
    """Highest rock surface above the ground in the cell, m."""
    rock_cover: np.ndarray
    """Fraction of the cell's samples covered by rock, in [0, 1]."""
    veg_density: np.ndarray
    """Mean vegetation density (grass and canopies), in [0, 1]."""
    veg_height: np.ndarray
    """Density-weighted mean vegetation height, m (0 where bare)."""
    veg_center: np.ndarray
    """(R, C, 3) centre of the vegetation sphere in the local frame, m."""
    veg_radius: np.ndarray
    """Radius of the vegetation sphere (volume-equivalent of the foliage), m."""
    rubble_center: np.ndarray
    """(R, C, 3) centre of the rubble sphere in the local frame, m."""
    rubble_radius: np.ndarray
    """Radius of the rubble sphere (volume-equivalent of the rocks), m; 0 where bare."""

    @property
    def shape(self) -> tuple[int, int]:
        """(R, C), the number of cell rows and columns."""
        return self.slope.shape


def _plane_fit(z: np.ndarray, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares planes ``z = zc + gx u + gy v`` of ``(R, C, n)`` heights over ``(n,)`` offsets.

    ``u`` and ``v`` are the samples' offsets from the cell centre, symmetric about 0, so the
    normal equations decouple. Returns the unit normals ``(R, C, 3)`` (n_z > 0) and the RMS
    orthogonal distance of the samples from the plane ``(R, C)``.
    """
    w = z - z.mean(axis=-1, keepdims=True)
    gx = (w * u).sum(axis=-1) / np.sum(u * u)
    gy = (w * v).sum(axis=-1) / np.sum(v * v)
    normal = np.stack([0.0 - gx, 0.0 - gy, np.ones_like(gx)], axis=-1)  # no -0.0
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    residual = w - gx[..., None] * u - gy[..., None] * v
    return normal, np.sqrt(np.mean(residual**2, axis=-1)) * normal[..., 2]


def mass_sphere(
    column: np.ndarray, height: np.ndarray, ground: np.ndarray, u, v, res: float
) -> tuple[np.ndarray, np.ndarray]:
    """The sphere of a cell's rock or foliage mass, from ``(R, C, n)`` per-sample columns (m).

    Its volume is that of the columns, ``sum(column) res^2``; its centre lies under the
    columns' centroid, ``height / 2`` above their mean ground height (``ground`` holds the
    samples' heights in the local frame). No mass: the point at the origin.
    """
    total = column.sum(axis=-1)
    present = total > 0
    safe = np.where(present, total, 1.0)
    cu, cv = (column * u).sum(axis=-1) / safe, (column * v).sum(axis=-1) / safe
    base = (column * ground).sum(axis=-1) / safe
    centre = np.stack([cu, cv, np.where(present, base + height / 2, 0.0)], axis=-1)
    return centre, np.cbrt(3.0 * total * res * res / (4.0 * np.pi))


PLANE_FITS = ("vertical", "orthogonal")
"""Ground-plane fits of :func:`cell_stats`: least squares in z, or ``cga.fit_plane`` (PCA)."""


def _orthogonal_fit(zb: np.ndarray, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``cga.fit_plane`` of each cell's samples in its local frame: normals and RMS residuals."""
    import cga

    points = np.stack(np.broadcast_arrays(u, v, zb - zb.mean(axis=-1, keepdims=True)), axis=-1)
    normal, d = cga.plane_params(cga.fit_plane(points))
    residual = np.einsum("...ki,...i->...k", points, normal) - d[..., None]
    return normal, np.sqrt(np.mean(residual**2, axis=-1))


def cell_stats(world: World, cell_size: float = 4.0, plane_fit: str = "vertical") -> CellStats:
    """Measure the physical statistics of every ``cell_size`` cell of ``world``.

    Parameters
    ----------
    world : World
    cell_size : float
        Cell edge, metres: a whole multiple of the world's resolution that divides the map.
    plane_fit : {"vertical", "orthogonal"}
        The ground plane: least squares in z (the terrain's mean gradient, the default), or
        ``cga.fit_plane``, least squares in orthogonal distance (PCA). They agree on planar
        cells; across a V-shaped ravine the orthogonal plane can turn vertical.

    Returns
    -------
    CellStats
        ``(R, C)`` arrays, ``R = rows / k``, ``C = cols / k``, ``k = cell_size / resolution``.

    Examples
    --------
    >>> y = (np.arange(8) + 0.5) * 0.5
    >>> w = World(elevation=np.repeat(y[:, None], 8, axis=1), resolution=0.5)  # 45 deg north
    >>> s = cell_stats(w, cell_size=2.0)
    >>> s.shape, np.degrees(s.slope).round(6).tolist()[0]
    ((2, 2), [45.0, 45.0])
    """
    if plane_fit not in PLANE_FITS:
        raise InputError(f"plane_fit must be one of {', '.join(PLANE_FITS)}, got {plane_fit!r}")
    k, rows, cols = cell_grid(world, cell_size)
    h, res = float(cell_size), world.resolution
    off = (np.arange(k) + 0.5) * res - h / 2
    v, u = (a.ravel() for a in np.meshgrid(off, off, indexing="ij"))
    zb = blocks(world.elevation, k)
    center_z = zb.mean(axis=-1)
    fit = _plane_fit if plane_fit == "vertical" else _orthogonal_fit
    normal, roughness = fit(zb, u, v)
    plane_d = normal[..., 0] * 0.0  # both fits run through the centroid, the local origin
    slope = np.arctan2(np.hypot(normal[..., 0], normal[..., 1]), normal[..., 2])
    gy, gx = np.gradient(world.elevation, res)
    slope_max = blocks(np.arctan(np.hypot(gx, gy)), k).max(axis=-1)

    layers = surface_layers(world)

    rock_h = blocks(layers.rock_height, k)
    rock_height_max = rock_h.max(axis=-1)
    rock_cover = np.mean(rock_h > 0, axis=-1)
    zrel = zb - center_z[..., None]
    rubble_center, rubble_radius = mass_sphere(rock_h, rock_height_max, zrel, u, v, res)
    cell_of = xy_to_cells(world.rock_xy, h, world.origin)
    cell_of = cell_of[inside(cell_of, (rows, cols))]
    rock_count = np.zeros((rows, cols), dtype=np.int64)
    np.add.at(rock_count, (cell_of[:, 0], cell_of[:, 1]), 1)

    dens, vh = blocks(layers.veg_density, k), blocks(layers.veg_height, k)
    mass = dens.sum(axis=-1)
    veg_density = mass / (k * k)
    veg_height = np.where(mass > 0, (dens * vh).sum(axis=-1) / np.where(mass > 0, mass, 1.0), 0.0)
    veg_center, veg_radius = mass_sphere(dens * vh, veg_height, zrel, u, v, res)
    return CellStats(
        cell_size=h,
        origin=world.origin,
        center_z=center_z,
        plane_normal=normal,
        plane_d=plane_d,
        slope=slope,
        slope_max=slope_max,
        roughness=roughness,
        rock_count=rock_count,
        rock_height_max=rock_height_max,
        rock_cover=rock_cover,
        veg_density=veg_density,
        veg_height=veg_height,
        veg_center=veg_center,
        veg_radius=veg_radius,
        rubble_center=rubble_center,
        rubble_radius=rubble_radius,
    )
