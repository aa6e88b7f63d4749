"""Seeded procedural terrain: hills and ravines, rubble fields and vegetation patches.

:func:`generate_world` builds a :class:`learch.world.world.World` from a seed and a preset
(:data:`WORLD_KINDS`). The elevation is fractal (spectrally synthesised, power-law) noise for
the hills, plus ravines carved along the zero contour of a second, smoother noise field. Each
component is scaled to a target *slope* rather than a target height, so that every seed of a
preset shows the slopes the preset promises:

- the hills are scaled so that the median sample-scale slope equals ``hill_slope_deg``;
- the ravines get walls whose steepest part reaches about ``ravine_wall_deg``.

Rubble comes in fields (clusters of rocks whose typical size varies per field) on gentle
ground, plus scattered single rocks. Vegetation comes in patches whose density and height are
drawn independently, over a smooth grass field. Everything is a smooth function of position at
the default 0.5 m resolution: there are no single-sample spikes.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from learch.checks import MAX_SAMPLES_PER_SIDE
from learch.errors import InputError
from learch.grid import check_cell_size
from learch.names import WORLD_KINDS
from learch.world.world import World

_REFERENCE_AREA = 200.0 * 200.0
"""Counts of fields, patches and rocks in a :class:`TerrainConfig` are per this area (m²)."""


@dataclass(frozen=True)
class TerrainConfig:
    """Parameters of the procedural terrain; the presets are in :data:`PRESETS`."""

    hill_slope_deg: float = 7.0
    """Median slope of the hills at the sample scale, degrees."""
    hill_wavelengths: tuple[float, float] = (6.0, 160.0)
    """Shortest and longest wavelength of the hill noise, metres."""
    hill_beta: float = 3.6
    """Power-law exponent of the hill spectrum (|k|^-beta); larger is smoother."""
    ravine_depth: float = 5.0
    """Depth of the ravines, metres (0 for none)."""
    ravine_wall_deg: float = 60.0
    """Target slope of the steepest part of a ravine wall, degrees."""
    ravine_fraction: float = 0.5
    """Fraction of the map in which ravines may run, in [0, 1]."""
    rubble_fields: float = 6.0
    """Expected number of rubble fields per 200 m x 200 m (Poisson, at least half of it)."""
    scattered_rocks: float = 60.0
    """Expected number of isolated rocks per 200 m x 200 m."""
    vegetation_patches: float = 8.0
    """Expected number of vegetation patches per 200 m x 200 m (Poisson, at least half)."""
    grass_level: float = 0.15
    """Mean grass density in [0, 1] (0 for bare ground)."""
    gentle_slope_deg: float = 20.0
    """Rubble fields and vegetation patches are centred where the ground is below this slope."""

    def __post_init__(self) -> None:
        for name in (
            "hill_slope_deg",
            "ravine_depth",
            "rubble_fields",
            "scattered_rocks",
            "vegetation_patches",
            "gentle_slope_deg",
            "hill_beta",
        ):
            if not np.isfinite(getattr(self, name)) or getattr(self, name) < 0:
                raise InputError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        for name in ("ravine_fraction", "grass_level"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise InputError(f"{name} must lie in [0, 1], got {getattr(self, name)!r}")
        if not 0.0 < self.ravine_wall_deg < 85.0:
            raise InputError(f"ravine_wall_deg must lie in (0, 85), got {self.ravine_wall_deg!r}")
        lo, hi = self.hill_wavelengths
        if not 0 < lo < hi:
            raise InputError(f"hill_wavelengths must be 0 < min < max m, got {(lo, hi)!r}")


PRESETS: dict[str, TerrainConfig] = {
    "flat": TerrainConfig(
        hill_slope_deg=0.3,
        ravine_depth=0.0,
        rubble_fields=0.0,
        scattered_rocks=0.0,
        vegetation_patches=0.0,
        grass_level=0.0,
    ),
    "slopes": TerrainConfig(
        hill_slope_deg=14.0,
        ravine_depth=9.0,
        ravine_wall_deg=65.0,
        ravine_fraction=0.8,
        rubble_fields=0.0,
        scattered_rocks=0.0,
        vegetation_patches=0.0,
        grass_level=0.05,
    ),
    "rubble": TerrainConfig(
        hill_slope_deg=4.0,
        ravine_depth=0.0,
        rubble_fields=14.0,
        scattered_rocks=150.0,
        vegetation_patches=0.0,
        grass_level=0.05,
    ),
    "vegetation": TerrainConfig(
        hill_slope_deg=4.0,
        ravine_depth=0.0,
        rubble_fields=0.0,
        scattered_rocks=0.0,
        vegetation_patches=16.0,
        grass_level=0.3,
    ),
    "mixed": TerrainConfig(),
}
"""The configuration behind each of :data:`WORLD_KINDS`."""


def generate_world(
    seed: int,
    size_m: float = 200.0,
    kind: str = "mixed",
    resolution: float = 0.5,
    config: TerrainConfig | None = None,
) -> World:
    """Generate a square procedural world.

    Parameters
    ----------
    seed : int
        Seed of every random choice; the same seed, size, kind and resolution give the same world.
    size_m : float
        Edge of the square map, metres; a whole multiple of ``resolution``.
    kind : str
        One of :data:`WORLD_KINDS`; selects the preset in :data:`PRESETS`.
    resolution : float
        Elevation sample spacing, metres.
    config : TerrainConfig, optional
        Overrides the preset of ``kind`` (the world id still names ``kind``).

    Returns
    -------
    World
        Origin (0, 0), ``world_id`` ``f"{kind}-{seed}"``.

    Examples
    --------
    >>> w = generate_world(3, size_m=20.0, kind="flat")
    >>> w.shape, w.world_id
    ((40, 40), 'flat-3')
    """
    if kind not in WORLD_KINDS:
        raise InputError(f"kind must be one of {', '.join(WORLD_KINDS)}, got {kind!r}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")
    resolution = check_cell_size(resolution, "resolution")
    size_m = check_cell_size(size_m, "size_m")
    samples = size_m / resolution  # a float: inf for a subnormal resolution, checked first
    if not samples <= MAX_SAMPLES_PER_SIDE + 0.5:
        raise InputError(
            f"size_m / resolution is {samples:.4g} samples per side (size_m {size_m:g} m, "
            f"resolution {resolution:g} m); at most {MAX_SAMPLES_PER_SIDE}"
        )
    n = round(samples)
    if abs(n * resolution - size_m) > 1e-9 * size_m or n < 4:
        raise InputError(
            f"size_m must be a whole multiple (>= 4) of resolution {resolution} m, got {size_m}"
        )
    cfg = PRESETS[kind] if config is None else config
    streams = np.random.SeedSequence([int(seed), 0x52474E56]).spawn(4)
    rng_hill, rng_ravine, rng_rock, rng_plant = (np.random.default_rng(s) for s in streams)

    elevation = _hills(rng_hill, n, resolution, cfg) + _ravines(rng_ravine, n, resolution, cfg)
    slope = _slope(elevation, resolution)
    area_factor = size_m * size_m / _REFERENCE_AREA
    rocks = _rocks(rng_rock, slope, resolution, cfg, area_factor)
    plants, grass = _vegetation(rng_plant, slope, resolution, cfg, area_factor)
    return World(
        elevation=elevation,
        resolution=resolution,
        origin=(0.0, 0.0),
        grass=grass,
        world_id=f"{kind}-{int(seed)}",
        **rocks,
        **plants,
    )


def fractal_noise(
    rng: np.random.Generator,
    n: int,
    spacing: float,
    wavelengths: tuple[float, float],
    beta: float,
) -> np.ndarray:
    """Zero-mean, unit-variance power-law noise on an ``(n, n)`` grid.

    The spectrum is |k|^-beta between the two ``wavelengths`` (metres) and falls off smoothly
    outside them. It is synthesised on a grid padded by half, then cropped, so the result does
    not tile.

    Returns
    -------
    (n, n) float64
    """
    m = int(np.ceil(1.5 * n))
    k = np.hypot(
        *np.meshgrid(np.fft.fftfreq(m, spacing), np.fft.rfftfreq(m, spacing), indexing="ij")
    )
    k_lo, k_hi = 1.0 / wavelengths[1], 1.0 / wavelengths[0]
    k_safe = np.maximum(k, k_lo)
    amplitude = k_safe ** (-beta / 2.0) * np.exp(-((k / k_hi) ** 2))
    amplitude[0, 0] = 0.0
    white = rng.standard_normal((m, m // 2 + 1)) + 1j * rng.standard_normal((m, m // 2 + 1))
    field = np.fft.irfft2(white * amplitude, s=(m, m))[:n, :n]
    field -= field.mean()
    return field / max(float(field.std()), 1e-300)


def _slope(elevation: np.ndarray, spacing: float) -> np.ndarray:
    gy, gx = np.gradient(elevation, spacing)
    return np.arctan(np.hypot(gx, gy))


def _hills(rng: np.random.Generator, n: int, res: float, cfg: TerrainConfig) -> np.ndarray:
    field = fractal_noise(rng, n, res, cfg.hill_wavelengths, cfg.hill_beta)
    gy, gx = np.gradient(field, res)
    median_gradient = float(np.median(np.hypot(gx, gy)))
    return field * np.tan(np.radians(cfg.hill_slope_deg)) / median_gradient


def _smoothstep(t: np.ndarray) -> np.ndarray:
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _ravines(rng: np.random.Generator, n: int, res: float, cfg: TerrainConfig) -> np.ndarray:
    """Ravines of depth ``ravine_depth`` along the zero contour of a smooth noise field."""
    path = fractal_noise(rng, n, res, (40.0, 250.0), 4.0)
    region = fractal_noise(rng, n, res, (60.0, 300.0), 4.0)
    if cfg.ravine_depth == 0.0 or cfg.ravine_fraction == 0.0:
        return np.zeros((n, n))
    # |path| / |grad path| approximates the distance (m) to the ravine's centre line, so the
    # walls get the same profile, and the same slope, everywhere along it.
    gy, gx = np.gradient(path, res)
    gradient = np.hypot(gx, gy)
    distance = np.abs(path) / np.maximum(gradient, 0.2 * np.median(gradient))
    # The slope of depth * (1 - smoothstep(distance / width)) peaks at 1.5 depth / width.
    width = 1.5 * cfg.ravine_depth / np.tan(np.radians(cfg.ravine_wall_deg))
    profile = 1.0 - _smoothstep(distance / width)
    threshold = np.quantile(region, 1.0 - cfg.ravine_fraction)
    mask = _smoothstep((region - threshold) / 0.5 + 0.5)
    return -cfg.ravine_depth * profile * mask


def _gentle_centres(
    rng: np.random.Generator, slope: np.ndarray, res: float, count: int, limit_deg: float
) -> np.ndarray:
    """``(count, 2)`` points (m) drawn uniformly over the samples gentler than ``limit_deg``."""
    n = slope.shape[0]
    candidates = np.flatnonzero(slope.ravel() < np.radians(limit_deg))
    if candidates.size == 0:
        candidates = np.arange(slope.size)
    pick = rng.choice(candidates, size=count)
    rows, cols = np.divmod(pick, n)
    jitter = rng.uniform(0.0, res, size=(count, 2))
    return np.stack([cols * res, rows * res], axis=1) + jitter


def _count(rng: np.random.Generator, expected: float) -> int:
    """A Poisson count of mean ``expected``, but at least half of it (a map has *several*)."""
    return max(int(rng.poisson(expected)), int(expected // 2))


def _inside(xy: np.ndarray, size: float) -> np.ndarray:
    return np.all((xy >= 0.0) & (xy < size), axis=1)


def _rocks(
    rng: np.random.Generator, slope: np.ndarray, res: float, cfg: TerrainConfig, area: float
) -> dict[str, np.ndarray]:
    size = slope.shape[0] * res
    n_fields = _count(rng, cfg.rubble_fields * area)
    centres = _gentle_centres(rng, slope, res, n_fields, cfg.gentle_slope_deg)
    field_radius = rng.uniform(5.0, 14.0, n_fields)
    rocks_per_m2 = rng.uniform(0.08, 0.35, n_fields)
    typical_height = rng.uniform(0.15, 0.7, n_fields)
    counts = rng.poisson(rocks_per_m2 * np.pi * field_radius**2)
    field = np.repeat(np.arange(n_fields), counts)
    offset = rng.standard_normal((field.size, 2)) * (0.5 * field_radius[field])[:, None]
    xy = centres[field] + offset
    height = typical_height[field] * rng.lognormal(0.0, 0.45, field.size)
    n_single = rng.poisson(cfg.scattered_rocks * area)
    xy = np.concatenate([xy, rng.uniform(0.0, size, (n_single, 2))])
    height = np.concatenate([height, rng.uniform(0.1, 0.6, n_single)])
    height = np.clip(height, 0.1, 1.2)
    radius = np.clip(height * rng.uniform(0.8, 1.6, height.size), 0.1, 1.2)
    keep = _inside(xy, size)
    seeds = rng.integers(0, 2**31 - 1, height.size)
    return {
        "rock_xy": xy[keep],
        "rock_radius": radius[keep],
        "rock_height": height[keep],
        "rock_seed": seeds[keep],
    }


def _vegetation(
    rng: np.random.Generator, slope: np.ndarray, res: float, cfg: TerrainConfig, area: float
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    n = slope.shape[0]
    size = n * res
    n_patches = _count(rng, cfg.vegetation_patches * area)
    centres = _gentle_centres(rng, slope, res, n_patches, cfg.gentle_slope_deg)
    patch_radius = rng.uniform(7.0, 22.0, n_patches)
    # Density and height of a patch are drawn independently of each other.
    patch_density = rng.uniform(0.15, 1.0, n_patches)
    patch_height = np.exp(rng.uniform(np.log(0.4), np.log(5.0), n_patches))
    canopy = np.clip(0.45 * patch_height**0.6, 0.6, 2.5)
    cover = rng.uniform(0.4, 1.0, n_patches)
    # A Gaussian patch of sigma R/2 spans about pi R^2 / 2: cover * R^2 / (2 c^2) canopies fill it.
    counts = rng.poisson(cover * patch_radius**2 / (2.0 * canopy**2))
    patch = np.repeat(np.arange(n_patches), counts)
    xy = (
        centres[patch] + rng.standard_normal((patch.size, 2)) * (0.5 * patch_radius[patch])[:, None]
    )
    radius = canopy[patch] * rng.uniform(0.7, 1.3, patch.size)
    height = patch_height[patch] * rng.uniform(0.75, 1.25, patch.size)
    density = np.clip(patch_density[patch] * rng.uniform(0.85, 1.1, patch.size), 0.05, 1.0)
    keep = _inside(xy, size)
    noise = fractal_noise(rng, n, res, (15.0, 120.0), 3.5)
    grass = np.clip(cfg.grass_level * (1.0 + 0.8 * noise), 0.0, 1.0) if cfg.grass_level else None
    plants = {
        "plant_xy": xy[keep],
        "plant_radius": radius[keep],
        "plant_height": height[keep],
        "plant_density": density[keep],
    }
    return plants, grass


def preset(kind: str, **changes) -> TerrainConfig:
    """The preset of ``kind`` with some fields changed, e.g. ``preset("mixed", ravine_depth=0)``."""
    if kind not in WORLD_KINDS:
        raise InputError(f"kind must be one of {', '.join(WORLD_KINDS)}, got {kind!r}")
    return dataclasses.replace(PRESETS[kind], **changes)
