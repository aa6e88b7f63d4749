"""GeoTIFF rasters with their georeference, read with rasterio: DEMs and aerial images.

What a GeoTIFF is
-----------------
A TIFF carrying GeoTIFF or GDAL tags (:data:`learch.world.images.GEO_TAGS`), or beside a
``.tfw`` / ``.aux.xml`` sidecar, is read here, with rasterio; OpenCV never reads one. Its
georeference is rasterio's: a CRS, or a geotransform other than the identity. A file with
neither is a plain raster: its pixels are read here (its nodata flag included), its scale must
be given (``--pixel-size``), as for any image.

The georeference of a DEM
-------------------------
- The geotransform must be north-up: no rotation, no shear (the terms ``b`` and ``d`` of the
  affine transform zero). A rotated or sheared raster is refused (warp it first, e.g.
  ``gdalwarp``). Columns may run west or east and rows south or north: they are put in the
  grid order of :mod:`learch.grid` (row 0 south).
- The pixel size ``(dx, dy)`` and the origin, the south-west corner of the raster's outer
  pixel edges, come from the transform, in the units of the CRS.
- A metric CRS (its two horizontal axes in metres: a projected CRS such as UTM, or a metric
  local one) is kept: the world's coordinates are that CRS's, and :attr:`World.crs` names it
  (``"EPSG:nnnn"`` where it has an EPSG code, else its WKT).
- Any other CRS (a geographic one in degrees, such as EPSG:4326, or a projected one in feet)
  is projected to WGS 84 / UTM (EPSG:326zz north of the equator, 327zz south of it), the
  standard 6-degree zone of the raster's centre longitude (the Norway and Svalbard exceptions
  are not applied), between 80 deg S and 84 deg N. :func:`rasterio.warp.reproject` resamples
  it bilinearly onto a north-up grid of the source's own pixel size in metres at the centre
  (``dx`` and ``dy`` each), over the largest axis-aligned rectangle inside the footprint of
  the source's pixel centres, so that every projected sample is interpolated, none
  extrapolated.
- A transform without a CRS is read in metres of a local grid; the world then has no CRS.
- Heights are metres (times the caller's vertical scale).

Nodata
------
The pixels the file flags as nodata (its nodata value or mask), and any NaN or infinite one,
are never used as heights. ``nodata="refuse"`` (the default) refuses the file, naming how many;
``nodata="fill"`` gives each the value of its nearest valid pixel (Euclidean, in pixels:
:func:`fill_nodata`), before any projection.

Aerial images
-------------
:func:`read_aerial` reads a 1, 3 or 4-band 8-bit GeoTIFF on the DEM's CRS (the CRS of the DEM
*file*, before any projection to UTM) and resamples it onto the world's extent, refusing one
that does not cover the world.
"""

from __future__ import annotations

import contextlib
import os
import re
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from learch.checks import MAX_PIXELS
from learch.errors import FormatError, InputError

__all__ = [
    "NODATA_POLICIES",
    "Raster",
    "crs_label",
    "crs_name",
    "fill_nodata",
    "is_geotiff",
    "project_geographic",
    "read_aerial",
    "read_dem",
    "utm_crs",
]

NODATA_POLICIES = ("refuse", "fill")
"""What :func:`read_dem` does with nodata pixels: refuse the file, or fill them."""
GEO_EXTRA = "needs the geo extra: pip install 'roughnav[geo]'"


@dataclass(frozen=True)
class Raster:
    """A DEM read by :func:`read_dem`."""

    values: np.ndarray
    """(H, W) float64, heights as stored (no vertical scale), row 0 south."""
    spacing: tuple[float, float] | None
    """``(dx, dy)`` metres, or None for a raster without georeference."""
    origin: tuple[float, float] | None
    """South-west corner ``(x0, y0)``, metres of :attr:`crs`, or None without georeference."""
    crs: str | None
    """The CRS of the world's coordinates (:func:`crs_name`), or None."""
    source_crs: object | None
    """The file's own CRS (a ``rasterio.crs.CRS``), before any projection, or None."""
    projected: bool = False
    """True when the raster was projected to UTM (its CRS was not metric)."""


def _rasterio(what: str = "reading a GeoTIFF"):
    """rasterio (and pyproj, which the CRS checks use), or the error naming the extra."""
    try:
        import pyproj  # noqa: F401
        import rasterio
    except ImportError:
        raise InputError(f"{what} {GEO_EXTRA}") from None
    return rasterio


@contextlib.contextmanager
def _opened(path: Path) -> Iterator[object]:
    """``rasterio.open(path)`` quietly, a failure to open or read becoming a FormatError."""
    rasterio = _rasterio()
    from rasterio.errors import NotGeoreferencedWarning, RasterioError

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotGeoreferencedWarning)
        try:
            with rasterio.Env(CPL_LOG="/dev/null"), rasterio.open(path) as dataset:
                yield dataset
        except RasterioError as exc:
            reason = " ".join(str(exc).split())
            raise FormatError(f"{path}: not a readable GeoTIFF ({reason})") from None


def is_geotiff(path: str | os.PathLike, header_geotiff: bool) -> bool:
    """Whether the TIFF ``path`` is read here: GeoTIFF/GDAL tags, or a georeferencing sidecar."""
    path = Path(path)
    sidecars = (path.with_suffix(".tfw"), path.with_suffix(".tifw"), Path(f"{path}.aux.xml"))
    return header_geotiff or any(p.is_file() for p in sidecars)


def crs_name(crs) -> str:
    """``"EPSG:nnnn"`` for a CRS with an EPSG code, else its WKT.

    Examples
    --------
    >>> from rasterio.crs import CRS
    >>> crs_name(CRS.from_epsg(32614))
    'EPSG:32614'
    """
    code = crs.to_epsg()
    return f"EPSG:{code}" if code is not None else crs.to_wkt()


def crs_label(crs: str) -> str:
    """A short name of a :attr:`World.crs`: the authority code, or the name of a WKT's CRS.

    Examples
    --------
    >>> crs_label("EPSG:32614")
    'EPSG:32614'
    >>> crs_label('PROJCRS["local grid",BASEGEOGCRS["WGS 84"]]')
    'local grid (WKT)'
    """
    match = re.match(r'\s*[A-Z_]+\[\s*"([^"]*)"', crs)
    return crs if match is None else f"{match.group(1)} (WKT)"


def utm_crs(lon: float, lat: float) -> str:
    """The WGS 84 / UTM zone of ``(lon, lat)`` (degrees), as ``"EPSG:326zz"`` or ``"327zz"``.

    Examples
    --------
    >>> utm_crs(-99.0, 35.0), utm_crs(151.2, -33.9), utm_crs(180.0, 0.0)
    ('EPSG:32614', 'EPSG:32756', 'EPSG:32660')
    """
    if not (-80.0 <= lat <= 84.0 and -180.0 <= lon <= 180.0):
        raise InputError(
            f"the map's centre ({lon:.6g}, {lat:.6g}) deg lies outside UTM's latitudes "
            "80 S to 84 N; reproject the file to a metric CRS first"
        )
    zone = min(int((lon + 180.0) // 6.0) + 1, 60)
    return f"EPSG:{(32600 if lat >= 0 else 32700) + zone}"


def _metric(crs) -> bool:
    """Whether the two horizontal axes of ``crs`` are in metres."""
    from pyproj import CRS

    axes = CRS.from_wkt(crs.to_wkt()).axis_info[:2]
    return len(axes) == 2 and all(
        a.unit_name in ("metre", "meter") and a.unit_conversion_factor == 1.0 for a in axes
    )


def _north_up(path: Path, transform) -> None:
    a, b, _, d, e, _ = transform[:6]
    if abs(b) > 1e-9 * abs(a) or abs(d) > 1e-9 * abs(e) or a == 0 or e == 0:
        raise InputError(
            f"{path}: field transform: a rotated or sheared georeference ({a:g}, {b:g}, {d:g}, "
            f"{e:g}); roughnav reads north-up rasters only (warp it first, e.g. with gdalwarp)"
        )


def fill_nodata(
    values: np.ndarray, invalid: np.ndarray, policy: str = "refuse", where: str = "raster"
) -> np.ndarray:
    """``values`` with its ``invalid`` pixels refused or filled from the nearest valid one.

    Parameters
    ----------
    values : (H, W) float64
    invalid : (H, W) bool
        The nodata pixels.
    policy : {"refuse", "fill"}
    where : str
        Names the file in the error.

    Raises
    ------
    InputError
        With ``"refuse"`` and any invalid pixel (naming how many), or when all are invalid.

    Examples
    --------
    >>> z = np.array([[1.0, np.nan, 3.0]])
    >>> fill_nodata(z, np.isnan(z), "fill").tolist()
    [[1.0, 1.0, 3.0]]
    """
    from scipy import ndimage

    if policy not in NODATA_POLICIES:
        raise InputError(f"nodata must be one of {', '.join(NODATA_POLICIES)}, got {policy!r}")
    bad = int(np.count_nonzero(invalid))
    if bad == 0:
        return values
    if bad == invalid.size:
        raise InputError(f"{where}: every one of its {bad} pixels is nodata")
    if policy == "refuse":
        raise InputError(
            f"{where}: {bad} nodata pixels (of {invalid.size}); fill them from the nearest "
            "valid pixels with --nodata fill, or fill the file first"
        )
    index = ndimage.distance_transform_edt(invalid, return_distances=False, return_indices=True)
    return values[tuple(index)]


def _grid_order(values: np.ndarray, transform) -> tuple[np.ndarray, tuple[float, float]]:
    """Raster ``values`` of a north-up ``transform`` in grid order, and its south-west corner."""
    a, _, c, _, e, f = transform[:6]
    rows, cols = values.shape[:2]
    if e < 0:  # rows run north to south, as they usually do
        values = values[::-1]
    if a < 0:
        values = values[:, ::-1]
    west = c + min(0.0, a * cols)
    south = f + min(0.0, e * rows)
    return np.ascontiguousarray(values), (float(west), float(south))


def read_dem(path: str | os.PathLike, nodata: str = "refuse") -> Raster:
    """Read the one band of the GeoTIFF ``path`` as a DEM (see the module docstring).

    Raises
    ------
    InputError, FormatError
        For a multi-band file, a rotated or sheared transform, nodata under ``"refuse"``, a
        non-real band, or more than :data:`learch.checks.MAX_PIXELS` pixels; each naming the
        file.
    """
    path = Path(path)
    if nodata not in NODATA_POLICIES:
        raise InputError(f"nodata must be one of {', '.join(NODATA_POLICIES)}, got {nodata!r}")
    with _opened(path) as ds:
        if ds.count != 1:
            raise FormatError(
                f"{path}: field bands: a DEM has one band, got {ds.count} (an aerial image "
                "goes in with --aerial)"
            )
        if np.dtype(ds.dtypes[0]).kind not in "iuf":
            raise FormatError(f"{path}: field dtype: a DEM holds real numbers, got {ds.dtypes[0]}")
        if ds.width * ds.height > MAX_PIXELS:
            raise InputError(
                f"{path}: {ds.width} x {ds.height} pixels, more than {MAX_PIXELS} (8192 x 8192)"
            )
        if min(ds.width, ds.height) < 2:
            raise FormatError(f"{path}: field elevation: expected at least 2 x 2 pixels")
        transform, crs = ds.transform, ds.crs
        georeferenced = crs is not None or not transform.is_identity
        if georeferenced:
            _north_up(path, transform)
        band = ds.read(1, masked=True)
    values = np.ma.getdata(band).astype(np.float64)
    invalid = np.ma.getmaskarray(band) | ~np.isfinite(values)
    values = fill_nodata(values, invalid, nodata, str(path))
    if not georeferenced:  # image order: rows north to south, whatever the identity says
        return Raster(np.ascontiguousarray(values[::-1]), None, None, None, None)
    if crs is None or _metric(crs):
        grid, origin = _grid_order(values, transform)
        name = None if crs is None else crs_name(crs)
        return Raster(grid, (abs(transform.a), abs(transform.e)), origin, name, crs)
    values, transform, utm = _to_utm(path, values, transform, crs)
    grid, origin = _grid_order(values, transform)
    return Raster(grid, (transform.a, -transform.e), origin, utm, crs, projected=True)


def project_geographic(
    values: np.ndarray,
    west: float,
    north: float,
    spacing: tuple[float, float],
    where: str = "raster",
) -> Raster:
    """Project a raster on longitude and latitude (EPSG:4326) to UTM, as a geographic GeoTIFF.

    The raster's transform is north-up, from its north-west corner ``(west, north)`` (degrees)
    and its pixel size ``spacing`` (degrees); it is projected by the same code as a geographic
    GeoTIFF (module docstring): to the UTM zone of its centre, onto the largest rectangle
    inside its footprint, at its pixel size in metres at the centre.

    Parameters
    ----------
    values : (H, W) float64
        Heights in raster order (row 0 north, column 0 west).
    west, north : float
        Longitude and latitude (degrees) of the raster's outer north-west corner.
    spacing : (float, float)
        ``(dlon, dlat)`` degrees per pixel, both positive.
    where : str
        Names the source in the errors.

    Returns
    -------
    Raster
        In grid order (row 0 south), ``projected`` True, ``crs`` the UTM zone (``"EPSG:326zz"``
        or ``"327zz"``), ``source_crs`` EPSG:4326.

    Raises
    ------
    InputError
        Without the geo extra, or for a raster UTM cannot take (outside 80 S to 84 N).

    Examples
    --------
    >>> r = project_geographic(np.zeros((6, 6)), -99.01, 35.01, (0.005, 0.005))
    >>> r.crs, r.values.shape, round(r.spacing[0]), round(r.spacing[1])
    ('EPSG:32614', (4, 4), 456, 554)
    """
    _rasterio("projecting a geographic raster to UTM")
    from rasterio.crs import CRS
    from rasterio.transform import Affine

    dlon, dlat = spacing
    transform = Affine(dlon, 0.0, west, 0.0, -dlat, north)
    crs = CRS.from_epsg(4326)
    projected, dst, utm = _to_utm(where, np.asarray(values, dtype=np.float64), transform, crs)
    grid, origin = _grid_order(projected, dst)
    return Raster(grid, (dst.a, -dst.e), origin, utm, crs, projected=True)


def _apply(transform, col, row):
    """Map coordinates ``(x, y)`` of pixel coordinates ``(col, row)`` under ``transform``."""
    a, b, c, d, e, f = transform[:6]
    return a * col + b * row + c, d * col + e * row + f


def _to_utm(path: Path | str, values: np.ndarray, transform, crs):
    """Project raster ``values`` on ``crs`` to the UTM zone of their centre (module doc)."""
    from pyproj import Transformer
    from pyproj.exceptions import ProjError
    from rasterio.transform import Affine
    from rasterio.warp import Resampling, reproject

    rows, cols = values.shape
    try:
        to_lonlat = Transformer.from_crs(crs.to_wkt(), "EPSG:4326", always_xy=True)
        lon, lat = to_lonlat.transform(*_apply(transform, cols / 2, rows / 2))
        try:
            utm = utm_crs(lon, lat)
        except InputError as exc:
            raise InputError(f"{path}: {exc}") from None
        to_utm = Transformer.from_crs(crs.to_wkt(), utm, always_xy=True)

        def at(c, r):
            return np.array(to_utm.transform(*_apply(transform, np.asarray(c), np.asarray(r))))

        # The footprint of the pixel centres, edge by edge, in UTM metres.
        along_c, along_r = np.linspace(0.5, cols - 0.5, 101), np.linspace(0.5, rows - 0.5, 101)
        first_col, last_col = at(np.full(101, 0.5), along_r), at(np.full(101, cols - 0.5), along_r)
        first_row, last_row = at(along_c, np.full(101, 0.5)), at(along_c, np.full(101, rows - 0.5))
        cc, cr = cols / 2, rows / 2
        centre = at(cc, cr)
        dx = float(np.hypot(*(at(cc + 1, cr) - centre)))
        dy = float(np.hypot(*(at(cc, cr + 1) - centre)))
    except ProjError as exc:
        raise InputError(f"{path}: cannot project its CRS to UTM ({exc})") from None
    if not (np.all(np.isfinite([dx, dy])) and dx > 0 and dy > 0):
        raise InputError(f"{path}: cannot project its CRS to UTM (non-finite coordinates)")
    west_edge, east_edge = sorted((first_col, last_col), key=lambda e: e[0].mean())
    south_edge, north_edge = sorted((first_row, last_row), key=lambda e: e[1].mean())
    west, east = west_edge[0].max(), east_edge[0].min()
    south, north = south_edge[1].max(), north_edge[1].min()
    if not np.all(np.isfinite([west, east, south, north])):
        raise InputError(f"{path}: cannot project its CRS to UTM (non-finite coordinates)")
    out_cols, out_rows = int((east - west) // dx), int((north - south) // dy)
    if out_cols < 2 or out_rows < 2:
        raise InputError(f"{path}: projected to {utm}, fewer than 2 x 2 pixels remain")
    if out_cols * out_rows > MAX_PIXELS:
        raise InputError(
            f"{path}: projected to {utm}, {out_cols} x {out_rows} pixels, more than {MAX_PIXELS}"
        )
    dst_transform = Affine(dx, 0.0, west, 0.0, -dy, north)
    out = np.full((out_rows, out_cols), np.nan)
    reproject(
        values,
        out,
        src_transform=transform,
        src_crs=crs,
        dst_transform=dst_transform,
        dst_crs=utm,
        resampling=Resampling.bilinear,
        dst_nodata=np.nan,
    )
    if not np.all(np.isfinite(out)):
        raise InputError(f"{path}: projected to {utm}, its footprint leaves samples empty")
    return out, dst_transform, utm


def read_aerial(
    path: str | os.PathLike,
    source_crs,
    world,
    pixels_per_sample: Callable[[float], int],
) -> np.ndarray:
    """Resample the 8-bit GeoTIFF ``path`` onto the extent of ``world``.

    Parameters
    ----------
    path : path-like
        A 1 (grey), 3 (RGB) or 4-band (RGBA: the alpha is dropped) ``uint8`` GeoTIFF.
    source_crs : rasterio CRS or None
        The DEM file's CRS; the image must be on the same one.
    world : World
        Its bounds, CRS (the DEM's, or the UTM zone it was projected to) and samples.
    pixels_per_sample : callable
        ``p`` for a source pixel of the given size (m): the result has ``p`` pixels per sample.

    Returns
    -------
    (H p, W p, 3) uint8, RGB, row 0 south (grid order)

    Raises
    ------
    InputError, FormatError
        An image on another CRS, or one that does not cover the world, or not 8-bit.
    """
    from rasterio.warp import Resampling, reproject, transform_bounds

    path = Path(path)
    with _opened(path) as ds:
        if ds.count not in (1, 3, 4) or any(t != "uint8" for t in ds.dtypes):
            raise FormatError(
                f"{path}: field bands: an aerial image has 1, 3 or 4 bands of uint8, got "
                f"{ds.count} of {', '.join(sorted(set(ds.dtypes)))}"
            )
        if ds.width * ds.height > MAX_PIXELS:
            raise InputError(
                f"{path}: {ds.width} x {ds.height} pixels, more than {MAX_PIXELS} (8192 x 8192)"
            )
        crs, transform = ds.crs, ds.transform
        if crs is None or source_crs is None or crs != source_crs:
            here = "no CRS" if crs is None else crs_name(crs)
            there = "no CRS" if source_crs is None else crs_name(source_crs)
            raise InputError(
                f"{path}: the aerial image is on {here}, the DEM on {there}; give one on the "
                "DEM's CRS"
            )
        _north_up(path, transform)
        left, bottom, right, top = ds.bounds
        bounds, world_crs = world.bounds, world.crs
        need = bounds if world_crs == crs_name(crs) else transform_bounds(world_crs, crs, *bounds)
        px = min(abs(transform.a), abs(transform.e))
        slack = 0.5 * px
        lo_x, hi_x = min(left, right), max(left, right)
        lo_y, hi_y = min(bottom, top), max(bottom, top)
        if (
            need[0] < lo_x - slack
            or need[2] > hi_x + slack
            or need[1] < lo_y - slack
            or need[3] > hi_y + slack
        ):
            raise InputError(
                f"{path}: the aerial image covers x [{lo_x:.10g}, {hi_x:.10g}], y [{lo_y:.10g}, "
                f"{hi_y:.10g}], not the whole world x [{need[0]:.10g}, {need[2]:.10g}], y "
                f"[{need[1]:.10g}, {need[3]:.10g}]"
            )
        bands = ds.read()
    from rasterio.transform import Affine

    across = (need[2] - need[0]) / abs(transform.a)  # source pixels across the world
    p = pixels_per_sample(world.size_m[0] / across)
    rows, cols = world.shape[0] * p, world.shape[1] * p
    west, south, east, north = bounds
    dst_transform = Affine((east - west) / cols, 0.0, west, 0.0, -(north - south) / rows, north)
    # Source pixels per target pixel: averaged when many, interpolated otherwise.
    coarser = across / cols > 1.5
    if bands.shape[0] == 1:
        bands = np.repeat(bands, 3, axis=0)
    out = np.zeros((3, rows, cols), dtype=np.uint8)
    for k in range(3):
        reproject(
            bands[k],
            out[k],
            src_transform=transform,
            src_crs=crs,
            dst_transform=dst_transform,
            dst_crs=world_crs,
            resampling=Resampling.average if coarser else Resampling.bilinear,
        )
    return np.ascontiguousarray(out.transpose(1, 2, 0)[::-1])
