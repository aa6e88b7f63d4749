"""Real elevation as worlds: ``.npz`` DEMs and 16-bit PNG/TIFF heightmaps, resampled.

Sources
-------
- ``.npz``: an elevation array under one of :data:`ELEVATION_KEYS` and, optionally, its spacing
  under ``dx``/``dy`` (or ``spacing``/``pixel_size``/``resolution``, or the ``resolution`` of
  the JSON metadata of a roughnav ``.npz``). When the file also carries
  geographic bounds ``xmin, xmax, ymin, ymax`` (longitude and latitude in degrees, each pair
  in either order) and a spacing below 0.01, it is a raster on EPSG:4326: its transform is
  north-up from the bounds' north-west corner, at the spacing in degrees (the bounds must span
  the samples to within one), and it is projected to UTM exactly as a geographic GeoTIFF is
  (:func:`learch.world.geotiff.project_geographic`): the world gets the UTM zone as its CRS and
  a UTM origin. This needs the geo extra; without it such a file is refused, naming the extra.
  matplotlib's sample ``jacksboro_fault_dem.npz`` is such a file: 344 x 403 samples of 3
  arc-seconds at 36.6 N, 84.2 W, elevation in metres, which become 333 x 389 samples of
  74.60 x 92.51 m on EPSG:32616 (UTM 16 N).
- images (``.png``, ``.tif``, ``.tiff``): one channel of 8 or 16 bits (or a float TIFF), read
  with OpenCV, times ``vertical_scale`` metres per pixel unit. An image carries no scale: its
  pixel size must be given, never guessed.
- GeoTIFFs (a TIFF with GeoTIFF or GDAL tags): read with rasterio by :mod:`learch.world.geotiff`.
  A georeferenced one gives its pixel size, its origin (the south-west corner of the world) and
  its CRS (:attr:`World.crs`); a geographic one is projected to UTM. A given ``pixel_size`` or
  ``origin`` that disagrees with the georeference is refused. Nodata pixels are refused, or
  filled from the nearest valid ones (``nodata="fill"``), never used as heights; the same
  policy applies to the NaN samples of any other source.

Both are taken to be in raster order, row 0 at the *northern* edge, as GIS rasters and images
are; they are flipped to the project's convention (row 0 south). A roughnav world file (whose
metadata says ``roughnav.world``) is already in that order and keeps it. The imported world's origin
is its south-west corner: a georeferenced source's own (a GeoTIFF, a geographic ``.npz``), else
(0, 0) unless given. A ``window`` (``xmin, ymin, xmax, ymax`` in the world's coordinates) imports
that rectangle only: the source is cropped to the samples it needs before it is resampled, and
the world's origin is ``(xmin, ymin)``.

Resampling and slopes
---------------------
The source is resampled bilinearly onto the world's sample grid; when the target is coarser, it
is first filtered with a centred box of about the ratio of the spacings (the next odd number
of samples), so that the coarse samples are averages, not aliased picks. Slopes are gradients,
height over horizontal distance, so the horizontal scale matters:

- Declaring a spacing ``s'`` for a source whose true spacing is ``s`` multiplies every gradient
  by ``s / s'``: ``tan(theta') = (s / s') tan(theta)``. A 90 m DEM read as 0.5 m pixels is 180x
  steeper, and almost everything in it becomes a cliff. The vertical scale acts directly:
  gradients are proportional to ``vertical_scale``.
- Resampling at the *true* scale keeps the slopes of features longer than both spacings and
  smooths those shorter than the coarser spacing: slopes measured on a coarse grid are lower
  than the ground's (a 90 m DEM knows hillsides, not banks). On ``jacksboro_fault_dem.npz``
  (projected to UTM) the mean sample slope is 12.9 deg at its own 75 x 93 m spacing, 12.9 deg
  resampled to 50 m, 12.2 deg at 100 m and 10.0 deg at 200 m. Upsampling adds no detail: bilinear
  interpolation is linear along x and along y between source samples, so it adds no slope
  the source did not have.
- Cell slopes (:mod:`learch.terrain.cells`) are those of the plane fitted over a cell, an average
  over the cell: they are lower than, or equal to, the steepest sample-scale slope inside it.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from learch.checks import MAX_IMPORT_SAMPLES, check_array, check_length, check_point, shown
from learch.errors import FormatError, InputError
from learch.fileio import load_npz
from learch.grid import check_cell_size
from learch.world.geotiff import (
    NODATA_POLICIES,
    Raster,
    fill_nodata,
    is_geotiff,
    project_geographic,
    read_dem,
)
from learch.world.images import check_header
from learch.world.images import decode as decode_image
from learch.world.world import World

ELEVATION_KEYS = ("elevation", "z", "dem", "height", "heights", "heightmap")
"""Array names searched, in order, for the elevation of an ``.npz`` DEM."""
IMAGE_SUFFIXES = (".png", ".tif", ".tiff")
MAX_SAMPLES = MAX_IMPORT_SAMPLES
"""Largest resampled grid (samples) :func:`import_heightmap` builds (see :mod:`learch.checks`)."""


def read_heightmap(
    path: str | os.PathLike,
    pixel_size: float | tuple[float, float] | None = None,
    vertical_scale: float | None = None,
    *,
    lossy: bool = False,
    nodata: str = "refuse",
) -> tuple[np.ndarray, tuple[float, float]]:
    """Read a DEM or heightmap file.

    Parameters
    ----------
    path : path-like
        ``.npz`` DEM, or ``.png``/``.tif``/``.tiff`` heightmap or GeoTIFF. What an image is comes
        from its first bytes, not its name (:mod:`learch.world.images`).
    pixel_size : float or (float, float), optional
        Source spacing ``(dx, dy)`` in metres; overrides what an ``.npz`` says, must agree with
        a GeoTIFF's georeference. Required for an image without one.
    vertical_scale : float, optional
        Metres per stored unit (default 1).
    lossy : bool
        Accept a lossy image (a JPEG, or a JPEG-compressed TIFF); refused by default.
    nodata : {"refuse", "fill"}
        What to do with nodata (and NaN) samples (:func:`learch.world.geotiff.fill_nodata`).

    Returns
    -------
    elevation : (H, W) float64, metres, row 0 south
    spacing : (dx, dy) metres

    Raises
    ------
    InputError, FormatError
        Naming the file and the field (or option) at fault.
    """
    source = read_source(path, pixel_size, vertical_scale, lossy=lossy, nodata=nodata)
    return source.values, source.spacing


def read_source(
    path: str | os.PathLike,
    pixel_size: float | tuple[float, float] | None = None,
    vertical_scale: float | None = None,
    *,
    lossy: bool = False,
    nodata: str = "refuse",
) -> Raster:
    """:func:`read_heightmap` with the georeference: origin and CRS (None when the file has none).

    The returned :class:`~learch.world.geotiff.Raster` holds the heights in metres (vertical
    scale applied) and always a spacing.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file does not exist")
    if nodata not in NODATA_POLICIES:
        raise InputError(f"nodata must be one of {', '.join(NODATA_POLICIES)}, got {shown(nodata)}")
    scale = 1.0 if vertical_scale is None else _positive(vertical_scale, "vertical_scale", path)
    suffix = path.suffix.lower()
    geo = None
    if suffix == ".npz":
        raw, spacing, geo = _read_npz(path, nodata)
    elif suffix in IMAGE_SUFFIXES:
        header = check_header(path, lossy)
        if header.kind == "tiff" and is_geotiff(path, header.geotiff):
            geo = read_dem(path, nodata)
            raw, spacing = geo.values, geo.spacing
        else:
            raw, spacing = _read_image(path, lossy), None
    else:
        raise FormatError(f"{path}: not a heightmap (expected .npz, {', '.join(IMAGE_SUFFIXES)})")
    if pixel_size is not None:
        pair = _pair(pixel_size)
        if pair is None:
            raise InputError(
                f"{path}: field pixel_size: one or two numbers, got {shown(pixel_size)}"
            )
        given = (_positive(pair[0], "pixel_size", path), _positive(pair[1], "pixel_size", path))
        if geo is not None and geo.spacing is not None:
            _agree(path, given, geo)
        spacing = given
    if spacing is None:
        raise InputError(
            f"{path}: field pixel_size: the file carries no scale roughnav reads (an image, or "
            "a TIFF without georeference): give its metres per pixel (--pixel-size)"
        )
    elevation = _finite(raw, scale, nodata, path)
    return Raster(
        np.ascontiguousarray(elevation),
        spacing,
        None if geo is None else geo.origin,
        None if geo is None else geo.crs,
        None if geo is None else geo.source_crs,
        projected=geo is not None and geo.projected,
    )


def _finite(raw: np.ndarray, scale: float, nodata: str, path: Path) -> np.ndarray:
    """``raw * scale`` as float64, its NaN or infinite samples refused or filled (``nodata``)."""
    with np.errstate(over="ignore", invalid="ignore"):
        elevation = raw.astype(np.float64) * scale
    bad = ~np.isfinite(elevation)
    if bad.any():
        # A height the vertical scale overflows is no nodata: refused whatever the policy.
        if nodata == "refuse" or np.any(bad & np.isfinite(raw)):
            raise InputError(
                f"{path}: field elevation: {int(np.count_nonzero(bad))} NaN or infinite values "
                "(--nodata fill fills them from the nearest valid samples)"
            )
        elevation = fill_nodata(elevation, bad, nodata, str(path))
    return elevation


def _agree(path: Path, given: tuple[float, float], geo: Raster) -> None:
    """Refuse a pixel size that disagrees with a GeoTIFF's georeference."""
    if geo.projected:
        raise InputError(
            f"{path}: field pixel_size: the file's georeference gives its pixel size (it is "
            f"projected to {geo.crs}, {geo.spacing[0]:.6g} x {geo.spacing[1]:.6g} m); drop "
            "--pixel-size"
        )
    if not np.allclose(given, geo.spacing, rtol=1e-6, atol=0.0):
        raise InputError(
            f"{path}: field pixel_size: ({given[0]:g}, {given[1]:g}) m disagrees with the "
            f"file's georeference ({geo.spacing[0]:.10g}, {geo.spacing[1]:.10g}) m; drop "
            "--pixel-size"
        )


def _pair(value: object) -> tuple | None:
    """``(v, v)`` for a number (or a one-element sequence), ``(a, b)`` for two, else None."""
    if isinstance(value, np.ndarray | np.generic):
        value = value.tolist()
    if isinstance(value, str | bytes) or not hasattr(value, "__len__"):
        return (value, value)
    items = tuple(value)
    return items * 2 if len(items) == 1 else items if len(items) == 2 else None


def _positive(value: object, name: str, path: Path) -> float:
    """A positive length or scale read from ``path`` (a real number, not a string or a bool)."""
    try:
        return check_length(value, name)
    except InputError as exc:
        raise InputError(f"{path}: field {exc}") from None


def _real(arrays: dict[str, np.ndarray], name: str, path: Path) -> np.ndarray | None:
    """The field ``name`` of a DEM ``.npz`` as one or two real numbers, or None if absent."""
    if name not in arrays:
        return None
    try:
        value = check_array(arrays[name], name, finite=False).ravel()
    except InputError as exc:
        raise InputError(f"{path}: field {exc}") from None
    if value.size not in (1, 2):
        raise InputError(
            f"{path}: field {name}: must be one or two numbers, got shape {arrays[name].shape}"
        )
    return value


def _meta_spacing(value: object, path: Path) -> np.ndarray:
    """The ``resolution`` of a roughnav ``.npz``'s metadata: a number, or a list of one or two."""
    items = value if isinstance(value, list) else [value]
    if not 1 <= len(items) <= 2:
        raise InputError(
            f"{path}: field resolution (metadata): one or two numbers, got {shown(value)}"
        )
    return np.array([_positive(v, "resolution", path) for v in items])


def _read_npz(
    path: Path, nodata: str = "refuse"
) -> tuple[np.ndarray, tuple[float, float] | None, Raster | None]:
    """Heights (row 0 south), spacing (m, or None) and, for geographic bounds, the projection."""
    arrays, meta = load_npz(path)
    key = next((k for k in ELEVATION_KEYS if k in arrays), None)
    if key is None:
        raise FormatError(
            f"{path}: field elevation: none of {', '.join(ELEVATION_KEYS)} in {sorted(arrays)}"
        )
    raw = arrays[key]
    if raw.dtype.kind not in "iuf":
        raise FormatError(f"{path}: field {key}: must hold real numbers, got dtype {raw.dtype}")
    if raw.ndim != 2 or min(raw.shape) < 2:
        raise FormatError(
            f"{path}: field {key}: expected a 2-D array of at least 2 x 2, got shape {raw.shape}"
        )
    if meta.get("format") != "roughnav.world":
        raw = raw[::-1]  # raster order (row 0 north) to the project's (row 0 south)
    fields = {k: _real(arrays, k, path) for k in ("dx", "dy", "spacing", "pixel_size")}
    fields["resolution"] = _real(arrays, "resolution", path)
    bounds = {k: _real(arrays, k, path) for k in ("xmin", "xmax", "ymin", "ymax")}
    if fields["dx"] is not None:
        dx = _positive(fields["dx"][0], "dx", path)
        dy = dx if fields["dy"] is None else _positive(fields["dy"][0], "dy", path)
    else:
        name = next(
            (k for k in ("spacing", "pixel_size", "resolution") if fields[k] is not None), None
        )
        if name is not None:
            both = fields[name]
        elif "resolution" in meta:  # a roughnav .npz (a world) says it in its metadata
            name, both = "resolution", _meta_spacing(meta["resolution"], path)
        else:
            return raw, None, None
        pair = np.broadcast_to(both, (2,))
        dx, dy = _positive(pair[0], name, path), _positive(pair[1], name, path)
    if all(b is not None for b in bounds.values()) and max(dx, dy) < 0.01:
        lon = np.array([bounds["xmin"][0], bounds["xmax"][0]], dtype=np.float64)
        lat = np.array([bounds["ymin"][0], bounds["ymax"][0]], dtype=np.float64)
        if np.all(np.abs(lon) <= 180) and np.all(np.abs(lat) <= 90):
            geo = _geographic(path, raw, lon, lat, (dx, dy), nodata)
            return geo.values, geo.spacing, geo
    return raw, (float(dx), float(dy)), None


def _geographic(
    path: Path,
    raw: np.ndarray,
    lon: np.ndarray,
    lat: np.ndarray,
    spacing: tuple[float, float],
    nodata: str,
) -> Raster:
    """An ``.npz`` DEM on longitude and latitude, projected to UTM (module docstring)."""
    rows, cols = raw.shape
    for name, span, count, step in (
        ("xmin/xmax", np.ptp(lon), cols, spacing[0]),
        ("ymin/ymax", np.ptp(lat), rows, spacing[1]),
    ):
        if not abs(span - count * step) <= step:
            raise FormatError(
                f"{path}: field {name}: the bounds span {span:.9g} deg, but {count} samples "
                f"of {step:.9g} deg span {count * step:.9g} deg"
            )
    values = _finite(raw[::-1], 1.0, nodata, path)  # back to raster order, row 0 north
    return project_geographic(values, float(lon.min()), float(lat.max()), spacing, str(path))


def _read_image(path: Path, lossy: bool = False) -> np.ndarray:
    image = decode_image(path, lossy)
    if image.ndim == 3:
        if image.shape[2] != 1:
            raise FormatError(
                f"{path}: field channels: a heightmap has one channel, got {image.shape[2]}"
            )
        image = image[..., 0]
    if image.dtype not in (np.uint8, np.uint16, np.int16, np.float32, np.float64):
        raise FormatError(f"{path}: field dtype: unsupported pixel type {image.dtype}")
    if image.ndim != 2 or min(image.shape) < 2:
        raise FormatError(f"{path}: field elevation: expected at least 2 x 2 pixels")
    return image[::-1]  # image rows run north to south


def resample(
    elevation: np.ndarray,
    spacing: tuple[float, float],
    resolution: float,
    window: tuple[float, float, float, float] | None = None,
) -> np.ndarray:
    """Resample a grid of ``spacing`` ``(dx, dy)`` (m) onto square samples of ``resolution`` (m).

    Sample centres follow :mod:`learch.grid` on both grids, the output's from the south-west
    corner of ``window`` (the source's by default). The output covers whole samples only:
    ``floor(W dx / resolution)`` columns (``floor((xmax - xmin) / resolution)`` of a window)
    and likewise rows. A window's samples are those of the whole source resampled from the
    same corner: only the source samples they need are filtered and interpolated.

    Parameters
    ----------
    elevation : (H, W) float64, metres, row 0 south
    spacing : (dx, dy) metres
    resolution : float, metres
    window : (xmin, ymin, xmax, ymax), optional
        Metres from the source's south-west corner, inside its ``W dx`` x ``H dy`` extent.

    Examples
    --------
    >>> z = np.arange(4.0)[None, :].repeat(4, axis=0)   # 1 m per metre east, 1 m spacing
    >>> resample(z, (1.0, 1.0), 0.5)[0].tolist()
    [0.0, 0.25, 0.75, 1.25, 1.75, 2.25, 2.75, 3.0]
    >>> resample(z, (1.0, 1.0), 0.5, window=(1.0, 0.0, 3.0, 1.0))[0].tolist()
    [0.75, 1.25, 1.75, 2.25]
    """
    from scipy import ndimage

    resolution = check_cell_size(resolution, "resolution")
    dx, dy = spacing
    height, width = elevation.shape
    if window is None:
        x0, y0, x1, y1 = 0.0, 0.0, width * dx, height * dy
    else:
        x0, y0, x1, y1 = (float(v) for v in window)
        slack = 1e-9 * max(width * dx, height * dy)
        if not (
            -slack <= x0 < x1 <= width * dx + slack and -slack <= y0 < y1 <= height * dy + slack
        ):
            raise InputError(
                f"window ({x0:g}, {y0:g}, {x1:g}, {y1:g}) m is not inside the source's "
                f"{width * dx:g} x {height * dy:g} m"
            )
    # Counted as floats first: a tiny resolution or a huge spacing overflows int().
    rows_f = float(np.floor((y1 - y0) / resolution + 1e-9))
    cols_f = float(np.floor((x1 - x0) / resolution + 1e-9))
    if rows_f < 2 or cols_f < 2:
        raise InputError(
            f"resolution {resolution} m leaves fewer than 2 x 2 samples of a "
            f"{x1 - x0:g} x {y1 - y0:g} m source"
        )
    if not rows_f * cols_f <= MAX_SAMPLES:
        raise InputError(
            f"resolution {resolution:g} m makes {cols_f:.4g} x {rows_f:.4g} samples of a "
            f"{width} x {height} source of pixel_size ({dx:g}, {dy:g}) m, "
            f"more than {MAX_SAMPLES}; choose a coarser resolution, a smaller pixel_size or "
            "a window"
        )
    rows, cols = int(rows_f), int(cols_f)
    # A centred (odd) box of about the spacing ratio, so that a plane stays where it is.
    box = tuple(2 * int(resolution / (2 * d)) + 1 for d in (dy, dx))
    whole = window is None or (x0, y0, x1, y1) == (0.0, 0.0, width * dx, height * dy)
    if whole and box == (1, 1) and dx == resolution and dy == resolution:
        return elevation[:rows, :cols].copy()  # the samples themselves: nothing to interpolate
    # Output centres in source sample coordinates, and the source samples they need: their
    # interpolation neighbours and the boxes around those.
    at_r = (y0 + (np.arange(rows) + 0.5) * resolution) / dy - 0.5
    at_c = (x0 + (np.arange(cols) + 0.5) * resolution) / dx - 0.5
    (r_lo, r_hi), (c_lo, c_hi) = (
        (max(0, min(int(np.floor(at[0])) - b // 2, n - 2)), min(n, int(at[-1]) + 2 + b // 2))
        for at, b, n in ((at_r, box[0], height), (at_c, box[1], width))
    )
    source = elevation[r_lo:r_hi, c_lo:c_hi]
    if box != (1, 1):
        source = ndimage.uniform_filter(source, size=box, mode="nearest")
    # Bilinear, separably: along the rows, then along the columns (what
    # ndimage.map_coordinates(order=1, mode="nearest") computes, in two gathers).
    r0, t = _linear_weights(source.shape[0], at_r - r_lo)
    c0, u = _linear_weights(source.shape[1], at_c - c_lo)
    along = source[r0] * (1.0 - t)[:, None] + source[r0 + 1] * t[:, None]
    return along[:, c0] * (1.0 - u) + along[:, c0 + 1] * u


def _linear_weights(n: int, at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Left neighbour index and weight of the right one, for linear interpolation at ``at``
    (source sample coordinates) on ``n >= 2`` samples, clamped to the first and last."""
    at = np.clip(at, 0.0, n - 1.0)
    left = np.minimum(np.floor(at).astype(np.intp), n - 2)
    return left, at - left


def import_heightmap(
    path: str | os.PathLike,
    resolution: float = 0.5,
    pixel_size: float | tuple[float, float] | None = None,
    vertical_scale: float | None = None,
    origin: tuple[float, float] | None = None,
    world_id: str | None = None,
    crop_to: float | None = None,
    *,
    lossy: bool = False,
    nodata: str = "refuse",
    aerial: str | os.PathLike | None = None,
    window: tuple[float, float, float, float] | None = None,
) -> World:
    """Import a DEM or heightmap file as a bare :class:`World` (no rocks, no plants).

    Parameters
    ----------
    path : path-like
        ``.npz`` DEM, ``.png``/``.tif``/``.tiff`` heightmap or GeoTIFF (see the module doc).
    resolution : float
        Sample spacing of the world, metres.
    pixel_size : float or (float, float), optional
        The source's metres per pixel. Default: what an ``.npz`` DEM or a georeferenced
        GeoTIFF says (a value that disagrees with the georeference is refused); an image
        without one carries no scale, so it needs it given.
    vertical_scale : float, optional
        Metres per stored unit, default 1.
    origin : (float, float), optional
        South-west corner of the world, metres. Default: a GeoTIFF's own (a value that
        disagrees with it is refused), else ``(0, 0)``.
    world_id : str, optional
        Default: the file's stem.
    crop_to : float, optional
        Crop the east and north edges so that the map is a whole number of ``crop_to``-metre
        cells (a whole multiple of ``resolution``), ready for annotation at that cell size.
    lossy : bool
        Accept a lossy image (a JPEG, or a JPEG-compressed TIFF); refused by default, whatever
        the file is called.
    nodata : {"refuse", "fill"}
        Refuse a source with nodata (or NaN) samples, or fill them from the nearest valid ones.
    aerial : path-like, optional
        An aerial image of the source's extent, stored in :attr:`World.aerial`
        (:func:`learch.world.aerial.import_aerial`).
    window : (xmin, ymin, xmax, ymax), optional
        Import this rectangle only, in the world's coordinates (metres of its CRS after any
        projection to UTM, else map metres from ``origin``): the world's south-west corner is
        ``(xmin, ymin)``. The source is cropped before it is resampled, so a small piece of a
        large DEM imports at a fine resolution quickly. A window not inside the map, or
        empty, is refused.

    Examples
    --------
    >>> import matplotlib.cbook
    >>> dem = matplotlib.cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False)
    >>> w = import_heightmap(dem, resolution=100.0, crop_to=400.0)
    >>> w.shape, w.world_id, w.crs
    ((308, 288), 'jacksboro_fault_dem', 'EPSG:32616')
    """
    path = Path(path)
    resolution = check_cell_size(resolution, "resolution")
    if crop_to is not None:
        crop_to = check_cell_size(crop_to, "crop_to")
    source = read_source(path, pixel_size, vertical_scale, lossy=lossy, nodata=nodata)
    origin = _origin(path, origin, source.origin)
    relative = None if window is None else _window(path, window, origin, source)
    try:
        grid = resample(source.values, source.spacing, resolution, relative)
        if crop_to is not None:
            if crop_to > min(grid.shape) * resolution:
                raise InputError(
                    f"crop_to {crop_to:g} m is larger than the map of "
                    f"{grid.shape[1] * resolution:g} x {grid.shape[0] * resolution:g} m"
                )
            k = round(crop_to / resolution)
            if k < 1 or abs(k * resolution - crop_to) > 1e-9 * crop_to:
                raise InputError(
                    f"crop_to {crop_to} m must be a whole multiple of the resolution {resolution} m"
                )
            rows, cols = (grid.shape[0] // k) * k, (grid.shape[1] // k) * k
            if rows == 0 or cols == 0:
                raise InputError(f"crop_to {crop_to} m is larger than the map")
            grid = grid[:rows, :cols]
        world = World(
            elevation=grid,
            resolution=resolution,
            origin=origin if window is None else (float(window[0]), float(window[1])),
            world_id=path.stem if world_id is None else world_id,
            crs=source.crs,
        )
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    if aerial is None:
        return world
    from learch.world.aerial import import_aerial

    height, width = source.values.shape
    extent = (  # the source's, which a window's world lies inside
        origin[0],
        origin[1],
        origin[0] + width * source.spacing[0],
        origin[1] + height * source.spacing[1],
    )
    return import_aerial(world, aerial, extent, source.source_crs)


def _window(
    path: Path, window: object, origin: tuple[float, float], source: Raster
) -> tuple[float, float, float, float]:
    """A window in world coordinates, checked, as metres from the source's south-west corner."""
    values = _pair4(window)
    if values is None:
        raise InputError(
            f"{path}: window: four finite numbers XMIN,YMIN,XMAX,YMAX (m), got {shown(window)}"
        )
    x0, y0, x1, y1 = values
    if not (x0 < x1 and y0 < y1):
        raise InputError(
            f"{path}: window ({x0:.10g}, {y0:.10g}, {x1:.10g}, {y1:.10g}) is empty: it needs "
            "XMIN < XMAX and YMIN < YMAX"
        )
    height, width = source.values.shape
    e0, n0 = origin
    e1, n1 = e0 + width * source.spacing[0], n0 + height * source.spacing[1]
    slack = 1e-9 * max(abs(e0), abs(n0), abs(e1), abs(n1), 1.0)
    if x0 < e0 - slack or y0 < n0 - slack or x1 > e1 + slack or y1 > n1 + slack:
        raise InputError(
            f"{path}: window ({x0:.10g}, {y0:.10g}, {x1:.10g}, {y1:.10g}) is not inside the "
            f"map x [{e0:.10g}, {e1:.10g}], y [{n0:.10g}, {n1:.10g}]"
        )
    return (
        max(0.0, x0 - e0),
        max(0.0, y0 - n0),
        min(x1 - e0, width * source.spacing[0]),
        min(y1 - n0, height * source.spacing[1]),
    )


def _pair4(value: object) -> tuple[float, float, float, float] | None:
    """Four finite real numbers from a sequence, else None."""
    if isinstance(value, str | bytes) or not hasattr(value, "__len__") or len(value) != 4:
        return None
    items = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
            return None
        if not np.isfinite(v):
            return None
        items.append(float(v))
    return tuple(items)


def _origin(
    path: Path, given: tuple[float, float] | None, georeferenced: tuple[float, float] | None
) -> tuple[float, float]:
    """The world's origin: the file's (a given one must agree), the given one, or (0, 0)."""
    if georeferenced is None:
        return (0.0, 0.0) if given is None else given
    if given is not None:
        try:
            point = check_point(given, "origin")
        except InputError as exc:
            raise InputError(f"{path}: {exc}") from None
        pairs = zip(point, georeferenced, strict=True)
        if not all(abs(a - b) <= 1e-6 * max(1.0, abs(b)) for a, b in pairs):
            raise InputError(
                f"{path}: field origin: ({point[0]:g}, {point[1]:g}) m disagrees with the file's "
                f"georeference, whose south-west corner is ({georeferenced[0]:.10g}, "
                f"{georeferenced[1]:.10g}); drop --origin"
            )
    return georeferenced
