"""A world's aerial image: a real one imported with its DEM, or a synthetic render.

:func:`aerial_image` is what figures, ``roughnav world show`` and recordings draw: the world's
stored :attr:`~learch.world.world.World.aerial` when it has one (imported by
:func:`import_aerial`), else :func:`render_aerial`, the stand-in for the paper's satellite maps.

Imported images
---------------
:func:`import_aerial` stores an image of ``p`` whole pixels per elevation sample (so that
:meth:`World.crop` cuts it exactly), ``p`` the ratio of the world's resolution to the image's
pixel size, rounded, at least 1 and at most what keeps it within :data:`MAX_STORED_PIXELS`.

- A GeoTIFF on the DEM file's CRS is resampled onto the world's extent (rasterio: averaged
  where it is finer than the stored pixels, bilinear otherwise); one on another CRS, or one
  that does not cover the world, is refused (:func:`learch.world.geotiff.read_aerial`).
- A plain image (PNG, JPEG, TIFF without georeference) is taken to cover the DEM *source*'s
  extent exactly, its rows north to south; its aspect ratio must match that extent's within
  1 % (or a pixel). The part over the world is resampled (area-averaged when shrunk, bilinear)
  with OpenCV.

Synthetic render
----------------

:func:`render_aerial` paints, per pixel and without loops over pixels or items:

- bare ground in soil tones, greying on steep slopes where rock is exposed;
- vegetation in greens, from the light green of grass to the dark green of tall canopies, its
  opacity following density;
- rocks in greys, each a slightly different grey;
- shaded relief over all of it: a hillshade of the ground plus rocks and canopies, lit from the
  north-west at 45 degrees.

Rocks and plants are rasterised by :func:`learch.terrain.cells.surface_layers` at the pixel size, so
the image shows exactly what the annotator codes. The image is RGB, ``uint8``, with north up
(row 0 is the northern edge), as images are displayed; pass ``north_up=False`` for the grid
order of :mod:`learch.grid`.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from learch.errors import FormatError, InputError
from learch.fileio import atomic_write
from learch.terrain.cells import surface_layers
from learch.world.world import World

SOIL = np.array([181.0, 154.0, 112.0])
"""RGB of bare soil."""
EXPOSED_ROCK = np.array([150.0, 140.0, 128.0])
"""RGB of steep, bare ground."""
GRASS = np.array([128.0, 160.0, 72.0])
"""RGB of short vegetation."""
CANOPY = np.array([36.0, 92.0, 40.0])
"""RGB of tall canopies (4 m and more)."""
ROCK = np.array([158.0, 158.0, 154.0])
"""Mean RGB of rocks."""
LIGHT_AZIMUTH = np.radians(315.0)
"""Direction the light comes from, clockwise from north, rad."""
LIGHT_ALTITUDE = np.radians(45.0)
"""Elevation of the light above the horizon, rad."""
MAX_PIXELS = 8192 * 8192
"""Most pixels of a rendered aerial image (an output; the limit on images read is
:data:`learch.checks.MAX_PIXELS`)."""
MAX_STORED_PIXELS = 4096 * 4096
"""Most pixels of an aerial image stored in a world by :func:`import_aerial` (48 MiB of RGB)."""


def hillshade(surface: np.ndarray, pixel: float) -> np.ndarray:
    """Lambertian shading in [0, 1] of an ``(H, W)`` height field (m, row 0 south) of ``pixel`` m.

    Examples
    --------
    >>> float(hillshade(np.zeros((3, 3)), 1.0)[1, 1]) == float(np.sin(LIGHT_ALTITUDE))
    True
    """
    gy, gx = np.gradient(surface, pixel)
    light = np.array(
        [
            np.sin(LIGHT_AZIMUTH) * np.cos(LIGHT_ALTITUDE),
            np.cos(LIGHT_AZIMUTH) * np.cos(LIGHT_ALTITUDE),
            np.sin(LIGHT_ALTITUDE),
        ]
    )
    shade = (-gx * light[0] - gy * light[1] + light[2]) / np.sqrt(1.0 + gx * gx + gy * gy)
    return np.clip(shade, 0.0, 1.0)


def render_aerial(world: World, pixels_per_sample: int = 1, north_up: bool = True) -> np.ndarray:
    """Render ``world`` as an aerial RGB image.

    Parameters
    ----------
    world : World
    pixels_per_sample : int
        Pixels along each elevation sample (1: one pixel per sample, 0.5 m by default).
    north_up : bool
        Row 0 at the north (image order) when True, at the south (grid order) when False.

    Returns
    -------
    (H * p, W * p, 3) uint8
        RGB image, ``p = pixels_per_sample``.

    Examples
    --------
    >>> img = render_aerial(World(elevation=np.zeros((4, 6))))
    >>> img.shape, img.dtype.name
    ((4, 6, 3), 'uint8')
    """
    import cv2

    p = int(pixels_per_sample)
    if p != pixels_per_sample or p < 1:
        raise InputError(f"pixels_per_sample must be an integer >= 1, got {pixels_per_sample!r}")
    rows, cols = world.shape[0] * p, world.shape[1] * p
    if rows * cols > MAX_PIXELS:
        raise InputError(f"pixels_per_sample {p} makes {rows} x {cols} pixels, over {MAX_PIXELS}")
    pixel = world.resolution / p
    layers = surface_layers(world, pixel_size=pixel)
    ground = world.elevation.astype(np.float32)
    if p > 1:
        ground = cv2.resize(ground, (cols, rows), interpolation=cv2.INTER_LINEAR)
    ground = ground.astype(np.float64)

    gy, gx = np.gradient(ground, pixel)
    steep = np.clip((np.degrees(np.arctan(np.hypot(gx, gy))) - 25.0) / 20.0, 0.0, 1.0)
    colour = SOIL + steep[..., None] * (EXPOSED_ROCK - SOIL)
    tall = np.clip(layers.veg_height / 4.0, 0.0, 1.0)[..., None]
    green = GRASS + tall * (CANOPY - GRASS)
    cover = (layers.veg_density**0.7)[..., None]
    colour += cover * (green - colour)
    # Soft canopy edges, as foliage looks from above.
    colour = cv2.GaussianBlur(colour.astype(np.float32), (0, 0), sigmaX=0.6 * p).astype(float)
    rock = layers.rock_height > 0
    tone = 1.0 + 0.12 * np.sin(layers.rock_id * 12.9898) * rock
    colour = np.where(rock[..., None], ROCK * tone[..., None], colour)

    canopy = layers.veg_height * layers.veg_density * (layers.veg_height > 0.5)
    shade = hillshade(ground + layers.rock_height + canopy, pixel)
    image = colour * (0.35 + 0.65 * shade / np.sin(LIGHT_ALTITUDE))[..., None]
    image = np.clip(image, 0, 255).astype(np.uint8)
    return np.ascontiguousarray(image[::-1] if north_up else image)


def save_png(path: str | os.PathLike, image: np.ndarray) -> None:
    """Atomically write an ``(H, W, 3)`` RGB or ``(H, W)`` grey ``uint8`` image as PNG."""
    import cv2

    image = np.asarray(image)
    if image.dtype != np.uint8 or image.ndim not in (2, 3):
        raise InputError(
            f"image must be (H, W) or (H, W, 3) uint8, got {image.shape} {image.dtype}"
        )
    bgr = image[..., ::-1] if image.ndim == 3 else image
    ok, data = cv2.imencode(".png", np.ascontiguousarray(bgr))
    if not ok:
        raise InputError(f"{path}: PNG encoding failed")
    with atomic_write(path, "wb") as handle:
        handle.write(data.tobytes())


def aerial_image(world: World, north_up: bool = True) -> np.ndarray:
    """The aerial image of ``world``: its stored one, else :func:`render_aerial` of it.

    Parameters
    ----------
    world : World
    north_up : bool
        Row 0 at the north (image order) when True, at the south (grid order) when False.

    Returns
    -------
    (H p, W p, 3) uint8
        RGB; ``p`` is the stored image's pixels per sample, 1 for a render.

    Examples
    --------
    >>> w = World(elevation=np.zeros((2, 3)))
    >>> aerial_image(w).shape
    (2, 3, 3)
    >>> photo = np.zeros((4, 6, 3), np.uint8); photo[0] = 255   # the southern row is white
    >>> aerial_image(w.replace(aerial=photo))[-1, 0].tolist()
    [255, 255, 255]
    """
    if world.aerial is None:
        return render_aerial(world, north_up=north_up)
    return np.ascontiguousarray(world.aerial[::-1] if north_up else world.aerial)


def stored_pixels_per_sample(world: World, pixel: float) -> int:
    """``p`` for an image of ``pixel`` metres stored in ``world`` (see the module docstring).

    >>> stored_pixels_per_sample(World(elevation=np.zeros((4, 4)), resolution=1.0), 0.3)
    3
    """
    rows, cols = world.shape
    most = max(1, math.isqrt(MAX_STORED_PIXELS // (rows * cols)))
    if not (math.isfinite(pixel) and pixel > 0):
        return 1
    return int(min(max(1, round(world.resolution / pixel)), most))


def import_aerial(
    world: World,
    path: str | os.PathLike,
    extent: tuple[float, float, float, float],
    source_crs=None,
) -> World:
    """``world`` with the aerial image ``path`` stored in it (see the module docstring).

    Parameters
    ----------
    world : World
        Imported from a DEM whose pixels covered ``extent``.
    path : path-like
        A GeoTIFF on ``source_crs``, or a plain image of ``extent``.
    extent : (xmin, ymin, xmax, ymax)
        The DEM source's extent, metres of the world's coordinates.
    source_crs : rasterio CRS, optional
        The DEM file's own CRS.

    Raises
    ------
    InputError, FormatError
        Naming ``path``: not an image, another CRS, another extent.
    """
    from learch.world.geotiff import is_geotiff, read_aerial
    from learch.world.images import check_header, decode

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file does not exist")
    header = check_header(path, lossy=True)
    if header.kind == "tiff" and is_geotiff(path, header.geotiff):
        image = read_aerial(path, source_crs, world, lambda m: stored_pixels_per_sample(world, m))
        return world.replace(aerial=image)
    return world.replace(aerial=_plain(path, decode(path, lossy=True), world, extent))


def _plain(path: Path, image: np.ndarray, world: World, extent) -> np.ndarray:
    """A plain image of ``extent`` (north up, BGR) resampled onto ``world``, in grid order."""
    import cv2

    if image.dtype != np.uint8:
        raise FormatError(f"{path}: field dtype: an aerial image is 8-bit, got {image.dtype}")
    if image.ndim == 2:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2RGB)
    elif image.shape[2] in (3, 4):
        code = cv2.COLOR_BGR2RGB if image.shape[2] == 3 else cv2.COLOR_BGRA2RGB
        image = cv2.cvtColor(image, code)
    else:
        raise FormatError(f"{path}: field channels: 1, 3 or 4, got {image.shape[2]}")
    h, w = image.shape[:2]
    X0, Y0, X1, Y1 = extent
    expected = w * (Y1 - Y0) / (X1 - X0)
    if abs(h - expected) > max(1.0, 0.01 * h):
        raise InputError(
            f"{path}: a {w} x {h} image cannot cover the DEM's {X1 - X0:.6g} x {Y1 - Y0:.6g} m "
            f"(it would be {w} x {expected:.0f}); give an image of the DEM's extent"
        )
    px, py = (X1 - X0) / w, (Y1 - Y0) / h
    p = stored_pixels_per_sample(world, min(px, py))
    q = world.resolution / p
    if q > 1.5 * min(px, py):  # shrinking: average first, to q exactly
        image = cv2.resize(image, None, fx=px / q, fy=py / q, interpolation=cv2.INTER_AREA)
        px = py = q
    x0, _, _, y1 = world.bounds
    rows, cols = world.shape[0] * p, world.shape[1] * p
    # Destination pixel (k, j), north up, to source pixel coordinates (inverse map).
    m = np.array(
        [
            [q / px, 0.0, ((x0 - X0) + 0.5 * q) / px - 0.5],
            [0.0, q / py, ((Y1 - y1) + 0.5 * q) / py - 0.5],
        ]
    )
    out = cv2.warpAffine(
        image,
        m,
        (cols, rows),
        flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_REPLICATE,
    )
    return np.ascontiguousarray(out[::-1])
