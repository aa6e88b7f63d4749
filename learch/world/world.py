"""The physical ground truth of a map: elevation, rocks and vegetation, and its file format.

A :class:`World` holds elevation samples at a fine resolution (default 0.5 m) following the grid
convention of :mod:`learch.grid`, plus the rocks and plants standing on it. Everything else in the
project (annotations, features, the hidden true cost, MuJoCo scenes) is derived from a World.

File format (``.npz``, see ``docs/formats.md``): one array per field below (``aerial`` only when
the world has one), and a JSON metadata
entry with ``format`` (``"roughnav.world"``), ``version``, ``resolution``, ``origin``, ``world_id``
and ``units``.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field

import numpy as np

from learch.checks import (
    MAX_ELEVATION_M,
    MAX_PIXELS,
    MAX_SAMPLES,
    check_array,
    check_point,
    shown,
)
from learch.errors import FormatError, InputError
from learch.fileio import check_format, load_npz, save_npz
from learch.grid import check_cell_size

WORLD_FORMAT = "roughnav.world"
WORLD_VERSION = 1

_ROCK_FIELDS = ("rock_xy", "rock_radius", "rock_height", "rock_seed")
_PLANT_FIELDS = ("plant_xy", "plant_radius", "plant_height", "plant_density")


def _empty(n: int = 0, d: int | None = None) -> np.ndarray:
    return np.zeros((n,) if d is None else (n, d), dtype=np.float64)


def _elevation(value: object) -> np.ndarray:
    """The elevation checked: real, (H, W) of at least 2 x 2 and at most MAX_SAMPLES, bounded."""
    try:
        shape = np.shape(value)
    except (TypeError, ValueError):  # a ragged sequence
        shape = None
    if shape is None or len(shape) != 2 or min(shape) < 2:
        raise InputError(f"elevation must be a 2-D array of at least 2x2, got {shape}")
    if shape[0] * shape[1] > MAX_SAMPLES:
        raise InputError(f"elevation has {shape[0]} x {shape[1]} samples, more than {MAX_SAMPLES}")
    elevation = check_array(value, "elevation")
    peak = float(np.abs(elevation).max())
    if peak > MAX_ELEVATION_M:
        raise InputError(
            f"elevation reaches {peak:.4g} m in absolute value; at most {MAX_ELEVATION_M:g} m"
        )
    return elevation


def _aerial(value: object, shape: tuple[int, int]) -> np.ndarray:
    """The aerial image checked: ``(H p, W p, 3)`` uint8 for a whole ``p >= 1``."""
    image = np.asarray(value) if isinstance(value, np.ndarray) else None
    if image is None or image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        got = f"{image.shape} {image.dtype}" if image is not None else type(value).__name__
        raise InputError(f"aerial must be an (H p, W p, 3) uint8 RGB image, got {got}")
    rows, cols = shape
    p = image.shape[0] // rows
    if p < 1 or image.shape[:2] != (rows * p, cols * p):
        raise InputError(
            f"aerial must be (H p, W p, 3) for the {rows} x {cols} samples and a whole p >= 1, "
            f"got {image.shape}"
        )
    if image.shape[0] * image.shape[1] > MAX_PIXELS:
        rows, cols = image.shape[:2]
        raise InputError(f"aerial has {rows} x {cols} pixels, more than {MAX_PIXELS}")
    return np.array(image, copy=True)


@dataclass(frozen=True, eq=False)
class World:
    """Ground truth of one map. Arrays are read-only after construction.

    Rocks sit on the ground at ``rock_xy``; ``rock_radius`` is their horizontal half-extent and
    ``rock_height`` their height above the ground (both m, about 0.1-1.2 m). ``rock_seed`` seeds
    each rock's mesh. Plants are shrubs or trees with a canopy of ``plant_radius`` (m), a height
    of ``plant_height`` (m) and a foliage ``plant_density`` in [0, 1]. ``grass`` is a ground-cover
    density field in [0, 1] on the elevation grid.

    Every field is checked on construction, types first: the arrays must hold real numbers
    (``rock_seed`` integers) of the shapes below, all finite; ``resolution`` is a length
    (:func:`learch.grid.check_cell_size`), ``origin`` a point (:func:`learch.checks.check_point`)
    and ``world_id`` a string. The elevation has at most :data:`learch.checks.MAX_SAMPLES`
    samples, none beyond :data:`learch.checks.MAX_ELEVATION_M` in absolute value.
    """

    elevation: np.ndarray
    """(H, W) float64, metres; row 0 at the southern edge."""
    resolution: float = 0.5
    """Spacing of the elevation samples, metres."""
    origin: tuple[float, float] = (0.0, 0.0)
    """South-west corner (x0, y0) of the sample grid, metres."""
    rock_xy: np.ndarray = field(default_factory=lambda: _empty(0, 2))
    """(N, 2) float64, metres."""
    rock_radius: np.ndarray = field(default_factory=_empty)
    """(N,) float64, metres."""
    rock_height: np.ndarray = field(default_factory=_empty)
    """(N,) float64, metres."""
    rock_seed: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    """(N,) int64, seeds of the rock meshes."""
    plant_xy: np.ndarray = field(default_factory=lambda: _empty(0, 2))
    """(M, 2) float64, metres."""
    plant_radius: np.ndarray = field(default_factory=_empty)
    """(M,) float64, canopy radius, metres."""
    plant_height: np.ndarray = field(default_factory=_empty)
    """(M,) float64, metres."""
    plant_density: np.ndarray = field(default_factory=_empty)
    """(M,) float64 in [0, 1]."""
    grass: np.ndarray | None = None
    """(H, W) float64 in [0, 1], or None for no ground cover."""
    world_id: str = "world"
    """A name that demonstrations and models refer to."""
    crs: str | None = None
    """The coordinate reference system of ``origin`` and every x, y of the world (a metric,
    projected CRS as an authority code such as ``"EPSG:32614"`` or as WKT), or None for plain
    map metres (a generated world)."""
    aerial: np.ndarray | None = None
    """``(H p, W p, 3)`` uint8, an RGB aerial image of the map in grid order (row 0 at the
    southern edge, as the elevation), ``p >= 1`` whole pixels along each sample; or None, when
    figures render one (:func:`learch.world.aerial.aerial_image`)."""

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        elevation = _elevation(self.elevation)
        set_(self, "elevation", elevation)
        set_(self, "resolution", check_cell_size(self.resolution, "resolution"))
        set_(self, "origin", check_point(self.origin, "origin"))
        if not isinstance(self.world_id, str):
            raise InputError(f"world_id must be a string, got {shown(self.world_id)}")
        if self.crs is not None and (not isinstance(self.crs, str) or not self.crs.strip()):
            raise InputError(f"crs must be None or a non-empty string, got {shown(self.crs)}")
        grass = (
            np.zeros_like(elevation)
            if self.grass is None
            else check_array(self.grass, "grass", shape=elevation.shape)
        )
        set_(self, "grass", grass)
        if self.aerial is not None:
            set_(self, "aerial", _aerial(self.aerial, elevation.shape))
        self._set_group(_ROCK_FIELDS, ("rock_radius", "rock_height"))
        self._set_group(_PLANT_FIELDS, ("plant_radius", "plant_height"))
        for name in ("grass", "plant_density"):
            values = getattr(self, name)
            if values.size and (values.min() < 0 or values.max() > 1):
                raise InputError(f"{name} must lie in [0, 1], got [{values.min()}, {values.max()}]")
        for name in (f.name for f in dataclasses.fields(self)):
            value = getattr(self, name)
            if isinstance(value, np.ndarray):
                value.setflags(write=False)

    def _set_group(self, names: tuple[str, ...], positive: tuple[str, ...]) -> None:
        n = None
        for name in names:
            raw = getattr(self, name)
            if name.endswith("xy"):
                if np.size(raw) == 0:  # no items: any empty array (or list) will do
                    raw = np.zeros((0, 2))
                value = check_array(raw, name, shape=(None, 2))
            else:
                kind = "integer" if name.endswith("seed") else "real"
                value = check_array(raw, name, kind=kind, shape=(None,))
            if n is None:
                n = len(value)
            elif len(value) != n:
                raise InputError(f"{name} has {len(value)} entries, {names[0]} has {n}")
            if name in positive and value.size and value.min() <= 0:
                raise InputError(f"{name} must be > 0 m, got a minimum of {value.min()}")
            object.__setattr__(self, name, value)

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols) of the elevation grid."""
        return self.elevation.shape

    @property
    def size_m(self) -> tuple[float, float]:
        """Extent (width along x, height along y) in metres."""
        return (self.shape[1] * self.resolution, self.shape[0] * self.resolution)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the map, metres."""
        w, h = self.size_m
        return (self.origin[0], self.origin[1], self.origin[0] + w, self.origin[1] + h)

    @property
    def aerial_pixels_per_sample(self) -> int:
        """Pixels of :attr:`aerial` along each elevation sample (0 without an aerial image)."""
        return 0 if self.aerial is None else self.aerial.shape[0] // self.shape[0]

    def height_at(self, xy: np.ndarray) -> np.ndarray:
        """Bilinear ground height (m) at ``(..., 2)`` points ``xy`` (m), clamped to the map."""
        xy = np.asarray(xy, dtype=np.float64)
        fx = (xy[..., 0] - self.origin[0]) / self.resolution - 0.5
        fy = (xy[..., 1] - self.origin[1]) / self.resolution - 0.5
        rows, cols = self.shape
        fx = np.clip(fx, 0, cols - 1)
        fy = np.clip(fy, 0, rows - 1)
        c0 = np.minimum(np.floor(fx).astype(np.int64), cols - 2)
        r0 = np.minimum(np.floor(fy).astype(np.int64), rows - 2)
        tx, ty = fx - c0, fy - r0
        z = self.elevation
        return (
            z[r0, c0] * (1 - tx) * (1 - ty)
            + z[r0, c0 + 1] * tx * (1 - ty)
            + z[r0 + 1, c0] * (1 - tx) * ty
            + z[r0 + 1, c0 + 1] * tx * ty
        )

    def replace(self, **changes) -> World:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def crop(self, xmin: float, ymin: float, xmax: float, ymax: float) -> World:
        """The part of the world over the box ``[xmin, xmax] × [ymin, ymax]`` (m).

        The box is widened to whole samples and clipped to the map. Rocks and plants whose
        footprint (disc of their radius) reaches into the kept samples come along whole, so a
        drive inside the box meets the same ground and the same obstacles. The crop's
        ``world_id`` is the world's, with the kept sample window appended. The aerial image,
        whole pixels per sample, is cut to the same window exactly.

        >>> w = World(elevation=np.arange(16.0).reshape(4, 4), resolution=1.0, world_id="w")
        >>> c = w.crop(1.2, 0.0, 2.5, 1.5)
        >>> c.shape, c.origin, c.world_id
        ((2, 2), (1.0, 0.0), 'w@r0:2,c1:3')
        """
        box = [float(v) for v in (xmin, ymin, xmax, ymax)]
        if not all(math.isfinite(v) for v in box) or box[0] >= box[2] or box[1] >= box[3]:
            raise InputError(f"crop box must be finite with xmin < xmax and ymin < ymax, got {box}")
        rows, cols = self.shape
        x0, y0 = self.origin
        res = self.resolution
        c0 = max(0, math.floor((box[0] - x0) / res))
        r0 = max(0, math.floor((box[1] - y0) / res))
        c1 = min(cols, math.ceil((box[2] - x0) / res))
        r1 = min(rows, math.ceil((box[3] - y0) / res))
        if c1 - c0 < 2 or r1 - r0 < 2:
            raise InputError(
                f"crop box {box} keeps fewer than 2 x 2 samples of the map {self.bounds}"
            )
        lo = np.array([x0 + c0 * res, y0 + r0 * res])
        hi = np.array([x0 + c1 * res, y0 + r1 * res])

        def reaching(xy: np.ndarray, radius: np.ndarray) -> np.ndarray:
            nearest = np.clip(xy, lo, hi)
            return np.hypot(*(xy - nearest).T) <= radius

        rocks = reaching(self.rock_xy, self.rock_radius)
        plants = reaching(self.plant_xy, self.plant_radius)
        window = (slice(r0, r1), slice(c0, c1))
        aerial = None
        if self.aerial is not None:
            p = self.aerial_pixels_per_sample
            aerial = self.aerial[r0 * p : r1 * p, c0 * p : c1 * p]
        return World(
            elevation=self.elevation[window],
            resolution=res,
            origin=(float(lo[0]), float(lo[1])),
            rock_xy=self.rock_xy[rocks],
            rock_radius=self.rock_radius[rocks],
            rock_height=self.rock_height[rocks],
            rock_seed=self.rock_seed[rocks],
            plant_xy=self.plant_xy[plants],
            plant_radius=self.plant_radius[plants],
            plant_height=self.plant_height[plants],
            plant_density=self.plant_density[plants],
            grass=self.grass[window],
            world_id=f"{self.world_id}@r{r0}:{r1},c{c0}:{c1}",
            crs=self.crs,
            aerial=aerial,
        )


def save_world(world: World, path: str | os.PathLike) -> None:
    """Atomically write ``world`` to an ``.npz`` file (format ``roughnav.world`` v1)."""
    arrays = {
        f.name: getattr(world, f.name)
        for f in dataclasses.fields(world)
        if isinstance(getattr(world, f.name), np.ndarray)
    }
    meta = {
        "format": WORLD_FORMAT,
        "version": WORLD_VERSION,
        "resolution": world.resolution,
        "origin": list(world.origin),
        "world_id": world.world_id,
        "crs": world.crs,
        "units": {"length": "m", "density": "1"},
    }
    save_npz(path, arrays, meta)


def load_world(path: str | os.PathLike) -> World:
    """Read a world written by :func:`save_world`; every error names the file and the field."""
    arrays, meta = load_npz(path)
    check_format(meta, WORLD_FORMAT, WORLD_VERSION, path, "world format")
    if "elevation" not in arrays:
        raise FormatError(f"{path}: field elevation: missing")
    names = {f.name for f in dataclasses.fields(World)} - {
        "resolution",
        "origin",
        "world_id",
        "crs",
    }
    kwargs = {k: v for k, v in arrays.items() if k in names}
    try:
        return World(
            resolution=meta.get("resolution", 0.5),
            origin=meta.get("origin", (0.0, 0.0)),
            world_id=meta.get("world_id", "world"),
            crs=meta.get("crs"),
            **kwargs,
        )
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
