"""A synthetic aerial image of a world: the stand-in for the paper's satellite maps.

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

import os

import numpy as np

from learch.errors import InputError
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
