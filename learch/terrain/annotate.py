"""The annotator: a world becomes the per-cell map a person would code from its aerial image.

The paper's maps were coded by hand, cell by cell, with vegetation density, rubble present or
not, and slope steepness. :func:`annotate` codes them from the ground truth instead, through
:func:`learch.terrain.cells.cell_stats`, and adds the entity parameters of each cell (ground plane,
vegetation sphere, rubble sphere, all in the cell-local frame) that the geometric feature
spaces are built from. :class:`AnnotatorNoise` optionally imitates a person: seeded errors, then
quantisation to the coarse steps a person would use.

Coding rules (noise-free):

- ``vegetation`` is the cell's mean vegetation density (grass and canopies), in [0, 1];
- ``rubble`` is 1 where rocks cover at least :data:`RUBBLE_MIN_COVER` of the cell or stand at
  least :data:`RUBBLE_MIN_HEIGHT` tall in it, else 0. Where ``rubble`` is 0 the rubble sphere is
  the point at the local origin (radius 0), so the two codings agree;
- ``slope`` is the cell's slope steepness, rad, coded at one of two scales
  (:data:`learch.names.SLOPE_SCALES`, argument ``slope_scale``):

  - ``"robot"`` (the default): ``slope_max``, the steepest sample-scale slope in the cell, what
    the robot meets. The ground plane is the best-fit plane tilted to that angle about a
    horizontal axis, keeping the fitted plane's downhill azimuth (+x, east, where the fitted
    plane is level: its horizontal gradient below :data:`LEVEL_GRADIENT`), still through the
    centroid (``plane_d`` unchanged). A cell holding a ravine wall codes as steep, however level
    the cell's mean ground;
  - ``"cell"``: the angle of the cell's best-fit ground plane, and that plane itself (the coding
    of earlier results). Across a V-shaped ravine that plane is nearly level.

  On a planar cell the two agree. :class:`AnnotatorNoise` acts on either coding the same way.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from learch.checks import check_array, check_point
from learch.errors import FormatError, InputError
from learch.fileio import check_format, load_npz, save_npz
from learch.grid import check_cell_size
from learch.names import SLOPE_SCALE, SLOPE_SCALES
from learch.terrain.cells import CellStats, cell_stats
from learch.world.world import World

RUBBLE_MIN_COVER = 0.03
"""Rock cover (fraction of the cell) from which a cell is coded as rubble."""
RUBBLE_MIN_HEIGHT = 0.3
"""Rock height (m) from which a cell is coded as rubble, whatever its cover."""
LEVEL_GRADIENT = 1e-12
"""Horizontal gradient (m/m) below which a fitted plane counts as level: under the ``robot``
coding its tilted plane then leans towards +x."""
ANNOTATIONS_FORMAT = "roughnav.annotations"
ANNOTATIONS_VERSION = 1
LEGACY_SLOPE_SCALE = "cell"
"""The slope coding of an annotation file that does not record one (files written before the
coding was recorded)."""

ARRAY_FIELDS = (
    "vegetation",
    "rubble",
    "slope",
    "plane_normal",
    "plane_d",
    "veg_center",
    "veg_radius",
    "rubble_center",
    "rubble_radius",
)
"""The per-cell array fields of :class:`Annotations`, in the order of the annotations file."""


@dataclass(frozen=True)
class AnnotatorNoise:
    """Errors of a human annotator; each is applied independently per cell, then quantised."""

    vegetation_std: float = 0.1
    """Standard deviation of the vegetation density error (density units)."""
    vegetation_step: float = 0.1
    """Quantisation step of the coded density (0 for none)."""
    rubble_flip: float = 0.05
    """Probability that a cell's rubble flag is coded wrongly."""
    slope_std: float = 0.05
    """Standard deviation of the slope error, rad (about 3 degrees)."""
    slope_step: float = float(np.radians(5.0))
    """Quantisation step of the coded slope, rad (0 for none)."""
    position_std: float = 0.2
    """Standard deviation of each coordinate of the sphere centres, m."""
    radius_rel_std: float = 0.1
    """Relative standard deviation of the sphere radii."""

    def __post_init__(self) -> None:
        for name in (
            "vegetation_std",
            "vegetation_step",
            "slope_std",
            "slope_step",
            "position_std",
            "radius_rel_std",
        ):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise InputError(f"AnnotatorNoise.{name} must be a finite number >= 0, got {value}")
        if not 0.0 <= self.rubble_flip <= 1.0:
            raise InputError(
                f"AnnotatorNoise.rubble_flip must lie in [0, 1], got {self.rubble_flip}"
            )


@dataclass(frozen=True, eq=False)
class Annotations:
    """Per-cell coded map; ``(R, C)`` float64 arrays unless stated, entities in cell-local frames.

    A cell-local frame has its origin at the cell centre, at the mean ground height of the
    cell, and the world's axes (x east, y north, z up).
    """

    vegetation: np.ndarray
    """Vegetation density in [0, 1]."""
    rubble: np.ndarray
    """Rubble present: 0.0 or 1.0."""
    slope: np.ndarray
    """Slope steepness, rad, coded at :attr:`slope_scale`."""
    plane_normal: np.ndarray
    """(R, C, 3) unit normal of the ground plane, n_z > 0, at ``slope`` from +z."""
    plane_d: np.ndarray
    """Distance of the ground plane from the local origin, m."""
    veg_center: np.ndarray
    """(R, C, 3) centre of the vegetation sphere, m."""
    veg_radius: np.ndarray
    """Radius of the vegetation sphere, m (0: no vegetation)."""
    rubble_center: np.ndarray
    """(R, C, 3) centre of the rubble sphere, m."""
    rubble_radius: np.ndarray
    """Radius of the rubble sphere, m (0: no rubble)."""
    cell_size: float = 4.0
    """Cell edge, metres."""
    origin: tuple[float, float] = (0.0, 0.0)
    """South-west corner of the grid, metres."""
    world_id: str = "world"
    """Id of the annotated world."""
    slope_scale: str = SLOPE_SCALE
    """How ``slope`` and the ground plane were coded, one of :data:`learch.names.SLOPE_SCALES`."""

    def __post_init__(self) -> None:
        slope = check_array(self.slope, "Annotations.slope", shape=(None, None))
        for name in ARRAY_FIELDS:
            want = (*slope.shape, 3) if name.endswith(("center", "normal")) else slope.shape
            value = check_array(getattr(self, name), f"Annotations.{name}", shape=want)
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        if self.vegetation.size and (self.vegetation.min() < 0 or self.vegetation.max() > 1):
            raise InputError("Annotations.vegetation must lie in [0, 1]")
        if not np.all((self.rubble == 0) | (self.rubble == 1)):
            raise InputError("Annotations.rubble must be 0 or 1")
        for name in ("veg_radius", "rubble_radius"):
            if np.any(getattr(self, name) < 0):
                raise InputError(f"Annotations.{name} must be >= 0 m")
        object.__setattr__(self, "cell_size", check_cell_size(self.cell_size))
        object.__setattr__(self, "origin", check_point(self.origin, "origin"))
        if not isinstance(self.world_id, str):
            raise InputError(f"Annotations.world_id must be a string, got {self.world_id!r}")
        check_slope_scale(self.slope_scale, "Annotations.slope_scale")

    @property
    def shape(self) -> tuple[int, int]:
        """(R, C), the number of cell rows and columns."""
        return self.slope.shape


def check_slope_scale(value: object, name: str = "slope_scale") -> str:
    """Return ``value`` if it is one of :data:`learch.names.SLOPE_SCALES`, else raise.

    Raises
    ------
    InputError
        Naming ``name`` and the allowed values.
    """
    if not isinstance(value, str) or value not in SLOPE_SCALES:
        raise InputError(f"{name} must be one of {', '.join(SLOPE_SCALES)}, got {value!r}")
    return value


def annotate(
    world: World,
    cell_size: float = 4.0,
    noise: AnnotatorNoise | None = None,
    seed: int | None = None,
    slope_scale: str = SLOPE_SCALE,
) -> Annotations:
    """Code ``world`` into per-cell annotations.

    Parameters
    ----------
    world : World
    cell_size : float
        Cell edge, metres; a whole multiple of the resolution that divides the map.
    noise : AnnotatorNoise, optional
        Imitate a person; None codes the ground truth exactly.
    seed : int, optional
        Seed of the noise (0 when ``noise`` is given without one); unused without noise.
    slope_scale : {"robot", "cell"}
        How the slope and the ground plane are coded (see the module docstring).

    Returns
    -------
    Annotations

    Examples
    --------
    >>> y = (np.arange(8) + 0.5) * 0.5
    >>> w = World(elevation=np.repeat(0.5 * y[:, None], 8, axis=1), resolution=0.5)
    >>> a = annotate(w, cell_size=2.0)
    >>> a.shape, round(float(np.degrees(a.slope[0, 0])), 4), float(a.rubble.max())
    ((2, 2), 26.5651, 0.0)

    Across a V-shaped ravine (walls of 45 degrees meeting in the cell's middle) the cell's
    best-fit plane is level, its steepest samples are not:

    >>> x = (np.arange(8) + 0.5) * 0.5
    >>> v = World(elevation=np.repeat(np.abs(x - 2.0)[None, :], 8, axis=0), resolution=0.5)
    >>> [round(float(np.degrees(annotate(v, 4.0, slope_scale=s).slope[0, 0])), 4)
    ...  for s in ("cell", "robot")]
    [0.0, 45.0]
    """
    stats = cell_stats(world, cell_size)
    return annotate_stats(stats, world.world_id, noise=noise, seed=seed, slope_scale=slope_scale)


def robot_plane(stats: CellStats) -> tuple[np.ndarray, np.ndarray]:
    """The ``robot`` coding's slope and ground-plane normals of every cell.

    Returns
    -------
    slope : (R, C) float64
        ``stats.slope_max``, rad.
    normal : (R, C, 3) float64
        Unit normals at ``slope`` from +z (n_z > 0), leaning the way the fitted plane's normal
        leans (its downhill azimuth), towards +x where the fitted plane is level.
    """
    slope = np.asarray(stats.slope_max, dtype=np.float64).copy()
    return slope, tilted_normal(slope, stats.plane_normal)


def tilted_normal(slope: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Unit normals ``(R, C, 3)`` at ``slope`` (R, C) rad from +z, leaning the way the fitted
    plane's normals ``n`` (R, C, 3) lean, towards +x where they are level (:func:`robot_plane`)."""
    horizontal = np.hypot(n[..., 0], n[..., 1])
    level = horizontal <= LEVEL_GRADIENT * n[..., 2]
    safe = np.where(level, 1.0, horizontal)
    # The unit downhill direction, scaled (not rebuilt from an angle), so an azimuth on an
    # axis stays exactly on it.
    east = np.where(level, 1.0, n[..., 0] / safe)
    north = np.where(level, 0.0, n[..., 1] / safe)
    lean = np.sin(slope)
    return np.stack([lean * east, lean * north, np.cos(slope)], axis=-1)


def annotate_stats(
    stats: CellStats,
    world_id: str = "world",
    noise: AnnotatorNoise | None = None,
    seed: int | None = None,
    slope_scale: str = SLOPE_SCALE,
) -> Annotations:
    """:func:`annotate` from already computed :class:`learch.terrain.cells.CellStats`."""
    check_slope_scale(slope_scale)
    rubble = (stats.rock_cover >= RUBBLE_MIN_COVER) | (stats.rock_height_max >= RUBBLE_MIN_HEIGHT)
    if slope_scale == "robot":
        slope, normal = robot_plane(stats)
    else:
        slope, normal = stats.slope.copy(), stats.plane_normal.copy()
    coded = {
        "vegetation": stats.veg_density.copy(),
        "rubble": rubble.astype(np.float64),
        "slope": slope,
        "plane_normal": normal,
        "plane_d": stats.plane_d.copy(),
        "veg_center": stats.veg_center.copy(),
        "veg_radius": stats.veg_radius.copy(),
        "rubble_center": np.where(rubble[..., None], stats.rubble_center, 0.0),
        "rubble_radius": np.where(rubble, stats.rubble_radius, 0.0),
    }
    if noise is not None:
        _add_noise(coded, stats, noise, np.random.default_rng(0 if seed is None else seed))
    return Annotations(
        **coded,
        cell_size=stats.cell_size,
        origin=stats.origin,
        world_id=str(world_id),
        slope_scale=slope_scale,
    )


def _quantise(x: np.ndarray, step: float) -> np.ndarray:
    return np.round(np.round(x / step) * step, 12) if step > 0 else x


def _add_noise(
    coded: dict[str, np.ndarray], stats: CellStats, noise: AnnotatorNoise, rng: np.random.Generator
) -> None:
    shape = stats.shape
    veg = coded["vegetation"] + noise.vegetation_std * rng.standard_normal(shape)
    coded["vegetation"] = np.clip(_quantise(np.clip(veg, 0, 1), noise.vegetation_step), 0, 1)

    true_rubble = coded["rubble"] > 0
    rubble = true_rubble ^ (rng.random(shape) < noise.rubble_flip)
    # A cell wrongly coded as rubble gets the mass sphere of one small rock at its centre: a
    # hemisphere of RUBBLE_MIN_HEIGHT, volume (2/3) pi h^3, so radius h / cbrt(2), at h / 2.
    invented = rubble & ~true_rubble
    small = RUBBLE_MIN_HEIGHT / np.cbrt(2.0)
    radius = np.where(invented, small, np.where(rubble, coded["rubble_radius"], 0.0))
    centre = np.where(invented[..., None], [0.0, 0.0, RUBBLE_MIN_HEIGHT / 2], 0.0)
    centre = np.where((rubble & true_rubble)[..., None], coded["rubble_center"], centre)
    coded["rubble"] = rubble.astype(np.float64)

    slope = coded["slope"] + noise.slope_std * rng.standard_normal(shape)
    slope = np.clip(_quantise(np.abs(slope), noise.slope_step), 0.0, np.radians(89.0))
    n = coded["plane_normal"]
    azimuth = np.arctan2(n[..., 1], n[..., 0])
    coded["slope"] = slope
    coded["plane_normal"] = np.stack(
        [np.sin(slope) * np.cos(azimuth), np.sin(slope) * np.sin(azimuth), np.cos(slope)], axis=-1
    )

    for name, c, r in (
        ("veg", coded["veg_center"], coded["veg_radius"]),
        ("rubble", centre, radius),
    ):
        present = r > 0
        jitter = noise.position_std * rng.standard_normal((*shape, 3))
        scale = np.maximum(1.0 + noise.radius_rel_std * rng.standard_normal(shape), 0.0)
        coded[f"{name}_center"] = np.where(present[..., None], c + jitter, c)
        coded[f"{name}_radius"] = r * scale


def save_annotations(annotations: Annotations, path: str | os.PathLike) -> None:
    """Atomically write ``annotations`` to an ``.npz`` (format ``roughnav.annotations`` v1),
    their slope coding in the metadata."""
    meta = {
        "format": ANNOTATIONS_FORMAT,
        "version": ANNOTATIONS_VERSION,
        "cell_size": annotations.cell_size,
        "origin": list(annotations.origin),
        "world_id": annotations.world_id,
        "slope_scale": annotations.slope_scale,
        "units": {"length": "m", "angle": "rad", "density": "1"},
    }
    save_npz(path, {name: getattr(annotations, name) for name in ARRAY_FIELDS}, meta)


def load_annotations(path: str | os.PathLike) -> Annotations:
    """Read annotations written by :func:`save_annotations`; errors name the file and field.

    A file that records no ``slope_scale`` was written before the coding was recorded and loads
    as :data:`LEGACY_SLOPE_SCALE` (``cell``).
    """
    arrays, meta = load_npz(path)
    check_format(meta, ANNOTATIONS_FORMAT, ANNOTATIONS_VERSION, path, "annotations format")
    missing = [name for name in ARRAY_FIELDS if name not in arrays]
    if missing:
        raise FormatError(f"{path}: field {missing[0]}: missing")
    scale = meta.get("slope_scale", LEGACY_SLOPE_SCALE)
    if not isinstance(scale, str) or scale not in SLOPE_SCALES:
        raise FormatError(
            f"{path}: field slope_scale: must be one of {', '.join(SLOPE_SCALES)}, got {scale!r}"
        )
    try:
        return Annotations(
            **{name: arrays[name] for name in ARRAY_FIELDS},
            cell_size=meta.get("cell_size", 4.0),
            origin=meta.get("origin", (0.0, 0.0)),
            world_id=meta.get("world_id", "world"),
            slope_scale=scale,
        )
    except InputError as exc:
        raise FormatError(f"{path}: {exc}") from None
