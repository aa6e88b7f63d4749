"""The test terrains of the calibration (:mod:`sim.calibrate`): controlled worlds and straight
paths over them.

Every terrain is a :class:`TestTerrain`: a straight path along +x at the middle of the map, over
a flat run-up, a smooth transition one robot length long (:data:`TRANSITION`), the test section
(:data:`TEST`), a transition back and a flat run-out, where the goal lies.

- :func:`slope_world`: a constant slope of ``deg`` driven straight up (``climb``), straight down
  (``descend``) or along its contour (``cross``), at 0.25 m resolution;
- :func:`step_world`: a step up of ``height`` between two samples 0.05 m apart (a real step);
- :func:`rock_world`: one fixed rock of ``height`` whose radius is the generator's typical radius
  for that height (:data:`ROCK_RADIUS_PER_HEIGHT` times it), driven over its centre;
- :func:`vegetation_world`: plants whose resistance field
  (:func:`learch.terrain.vegetation.vegetation_resistance`) equals ``resistance_n`` over the
  test section, on flat ground at 0.5 m resolution;
- :func:`rough_world`: a seeded random smooth ground at 0.5 m resolution (correlation length
  :data:`ROUGH_CORRELATION`) scaled to an RMS height of ``rms_m`` about its plane.

:func:`terrain` picks one by the name of a limit or curve. They need no MuJoCo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from learch.errors import InputError
from learch.world.world import World

__all__ = [
    "STEADY",
    "TEST",
    "TestTerrain",
    "rock_world",
    "rough_world",
    "slope_world",
    "step_world",
    "terrain",
    "vegetation_world",
]

# --- layout along the path (x, metres) -------------------------------------------------------
START = 1.5
"""x of the path's start (the robot's centre)."""
TRANSITION = 1.0
"""Length of the smooth transitions into and out of the test section, about a robot length."""
TEST = (7.0, 17.0)
"""x range of the test section (after a 4.5 m flat run-up and one transition)."""
GOAL = 20.5
"""x of the goal, on the flat run-out."""
LENGTH = 22.0
"""Length of the map along x."""
STEADY = (9.0, 16.0)
"""Stations between which the curves are measured: the robot is wholly on the test section and
has had 2 m of it to reach a steady state."""
SLOPE_WIDTH = 8.0
"""Width of the slope terrains across the path, metres (room to slide on a cross slope)."""
WIDTH = 4.0
"""Width of the other terrains."""

STEP_RESOLUTION = 0.05
STEP_X = 8.0
"""x of the step (the front wheels meet it 6 m after the start)."""
STEP_LENGTH = 13.0
ROCK_X = 8.0
"""x of the rock's centre."""
ROCK_RADIUS_PER_HEIGHT = 1.2
"""Radius over height of the test rock: the mean of the generator's factor U(0.8, 1.6)
(:mod:`learch.world.generate`), clipped like it to [0.1, 1.2] m."""
ROCK_SEED = 7
"""Seed of the test rock's mesh."""
SLOPE_RESOLUTION = 0.25
RESOLUTION = 0.5
"""Resolution of the vegetation and roughness terrains (the generated worlds')."""
ROUGH_CORRELATION = 1.0
"""Standard deviation of the Gaussian filter that smooths the random ground, metres."""
MODES = ("climb", "descend", "cross")


@dataclass(frozen=True, eq=False)
class TestTerrain:
    """A test terrain: the world, the straight path to drive and the steady stations."""

    world: World
    path: np.ndarray
    """(2, 2) float64, metres: start and goal."""
    steady: tuple[float, float] = STEADY
    """x of the stations between which curves are measured."""

    __test__ = False  # not a pytest class


def _ramp(x: np.ndarray) -> np.ndarray:
    """0 on the run-up, rising smoothly to 1 over the first transition, 1 on the test section,
    falling to 0 over the second transition."""
    a, b = TEST
    up = np.clip((x - (a - TRANSITION)) / TRANSITION, 0.0, 1.0)
    down = np.clip(((b + TRANSITION) - x) / TRANSITION, 0.0, 1.0)
    t = np.minimum(up, down)
    return t * t * (3.0 - 2.0 * t)


def _grid(resolution: float, length: float, width: float) -> tuple[np.ndarray, np.ndarray]:
    cols, rows = round(length / resolution), round(width / resolution)
    return (np.arange(cols) + 0.5) * resolution, (np.arange(rows) + 0.5) * resolution


def _path(width: float, goal: float = GOAL) -> np.ndarray:
    return np.array([[START, width / 2], [goal, width / 2]])


def slope_world(deg: float, mode: str = "climb") -> TestTerrain:
    """A slope of ``deg`` degrees, driven up (``climb``), down (``descend``) or across it.

    >>> t = slope_world(20.0, "climb")
    >>> t.world.shape, round(float(t.world.height_at(np.array([12.0, 4.0]))
    ...                            - t.world.height_at(np.array([11.0, 4.0]))), 3)
    ((32, 88), 0.364)
    """
    if mode not in MODES:
        raise InputError(f"slope mode must be one of {', '.join(MODES)}, got {mode!r}")
    if not (isinstance(deg, int | float) and 0.0 <= deg < 80.0):
        raise InputError(f"slope must be a number of degrees in [0, 80), got {deg!r}")
    xs, ys = _grid(SLOPE_RESOLUTION, LENGTH, SLOPE_WIDTH)
    grade = math.tan(math.radians(deg))
    if mode == "cross":
        z = grade * (ys[:, None] - SLOPE_WIDTH / 2) * _ramp(xs)[None, :]
    else:
        # Height: the integral of the grade, sampled finely along x.
        fine = np.linspace(0.0, LENGTH, 20 * len(xs) + 1)
        g = grade * _ramp(fine)
        profile = np.concatenate([[0.0], np.cumsum(0.5 * (g[1:] + g[:-1]) * np.diff(fine))])
        z1 = np.interp(xs, fine, profile) * (1.0 if mode == "climb" else -1.0)
        z = np.repeat(z1[None, :], len(ys), axis=0)
    world = World(z, SLOPE_RESOLUTION, world_id=f"slope_{mode}_{deg:g}")
    return TestTerrain(world, _path(SLOPE_WIDTH))


def step_world(height: float) -> TestTerrain:
    """A step up of ``height`` metres at x = 8 m, at 0.05 m resolution, on flat ground."""
    if not (isinstance(height, int | float) and 0.0 <= height <= 2.0):
        raise InputError(f"step height must be in [0, 2] m, got {height!r}")
    xs, ys = _grid(STEP_RESOLUTION, STEP_LENGTH, WIDTH)
    z = np.repeat(np.where(xs >= STEP_X, float(height), 0.0)[None, :], len(ys), axis=0)
    world = World(z, STEP_RESOLUTION, world_id=f"step_{height:g}")
    return TestTerrain(world, _path(WIDTH, STEP_LENGTH - 1.5), steady=(STEP_X, STEP_X))


def rock_world(height: float) -> TestTerrain:
    """One fixed rock ``height`` metres tall at x = 8 m on the path, on flat ground."""
    if not (isinstance(height, int | float) and 0.0 < height <= 2.0):
        raise InputError(f"rock height must be in (0, 2] m, got {height!r}")
    xs, ys = _grid(SLOPE_RESOLUTION, STEP_LENGTH, WIDTH)
    radius = float(np.clip(ROCK_RADIUS_PER_HEIGHT * height, 0.1, 1.2))
    world = World(
        np.zeros((len(ys), len(xs))),
        SLOPE_RESOLUTION,
        rock_xy=[[ROCK_X, WIDTH / 2]],
        rock_radius=[radius],
        rock_height=[float(height)],
        rock_seed=np.array([ROCK_SEED]),
        world_id=f"rock_{height:g}",
    )
    return TestTerrain(world, _path(WIDTH, STEP_LENGTH - 1.5), steady=(ROCK_X, ROCK_X))


PLANT_HEIGHT = 1.2
"""Height of the test plants (the drag law's height cap), metres."""


def vegetation_world(resistance_n: float) -> TestTerrain:
    """A test section of uniform vegetation resistance ``resistance_n`` (N), on flat ground.

    One plant (more where one of density 1 is not enough) stands on every sample of the test
    section, with a canopy that covers that sample only, so the field is ``resistance_n``
    wherever the robot's footprint lies wholly in the section.

    >>> from learch.terrain.vegetation import vegetation_resistance
    >>> t = vegetation_world(500.0)
    >>> field = vegetation_resistance(t.world)
    >>> float(field[4, 24]), float(field[4, 2])
    (500.0, 0.0)
    """
    if not (isinstance(resistance_n, int | float) and 0.0 <= resistance_n <= 1e4):
        raise InputError(f"vegetation resistance must be in [0, 1e4] N, got {resistance_n!r}")
    xs, ys = _grid(RESOLUTION, LENGTH, WIDTH)
    per_plant = 1000.0 * PLANT_HEIGHT  # VegetationDrag.force_per_m at density 1
    stack = max(math.ceil(resistance_n / per_plant), 1) if resistance_n > 0 else 0
    cx = xs[(xs > TEST[0]) & (xs < TEST[1])]
    gx, gy = np.meshgrid(cx, ys)
    centres = np.repeat(np.stack([gx.ravel(), gy.ravel()], axis=1), stack, axis=0)
    n = len(centres)
    world = World(
        np.zeros((len(ys), len(xs))),
        RESOLUTION,
        plant_xy=centres,
        plant_radius=np.full(n, 0.3 * RESOLUTION),
        plant_height=np.full(n, PLANT_HEIGHT),
        plant_density=np.full(n, resistance_n / (stack * per_plant) if stack else 0.0),
        world_id=f"vegetation_{resistance_n:g}",
    )
    return TestTerrain(world, _path(WIDTH))


def rough_world(rms_m: float, seed: int = 0) -> TestTerrain:
    """Random smooth ground with an RMS height of ``rms_m`` about its plane over the test section.

    The same seed gives the same ground shape at every ``rms_m`` (it is scaled), so the curve
    over ``rms_m`` compares like with like.

    >>> t = rough_world(0.1, seed=3)
    >>> z = t.world.elevation[:, 14:34]  # the samples of the test section, x in (7, 17) m
    >>> round(float(np.sqrt(np.mean(z**2))), 3)
    0.1
    """
    if not (isinstance(rms_m, int | float) and 0.0 <= rms_m <= 2.0):
        raise InputError(f"roughness must be an RMS height in [0, 2] m, got {rms_m!r}")
    xs, ys = _grid(RESOLUTION, LENGTH, WIDTH)
    rng = np.random.default_rng(seed)
    noise = ndimage.gaussian_filter(
        rng.standard_normal((len(ys), len(xs))), ROUGH_CORRELATION / RESOLUTION, mode="wrap"
    )
    inside = (xs > TEST[0]) & (xs < TEST[1])
    gx, gy = np.meshgrid(xs[inside], ys)
    patch = noise[:, inside]
    design = np.stack([np.ones(gx.size), gx.ravel(), gy.ravel()], axis=1)
    coef, *_ = np.linalg.lstsq(design, patch.ravel(), rcond=None)
    gx_all, gy_all = np.meshgrid(xs, ys)
    ground = noise - (coef[0] + coef[1] * gx_all + coef[2] * gy_all)
    ground *= rms_m / math.sqrt(float(np.mean(ground[:, inside] ** 2)))
    world = World(ground * _ramp(xs)[None, :], RESOLUTION, world_id=f"rough_{rms_m:g}_{seed}")
    return TestTerrain(world, _path(WIDTH))


def terrain(kind: str, value: float, seed: int = 0) -> TestTerrain:
    """The test terrain of a limit or curve ``kind`` (a name of ``LIMITS``, or ``slope``,
    ``roughness``, ``vegetation``) at ``value`` (its units; a signed slope for ``slope``)."""
    if kind == "climb_deg" or (kind == "slope" and value >= 0):
        return slope_world(abs(value), "climb")
    if kind == "descend_deg" or kind == "slope":
        return slope_world(abs(value), "descend")
    if kind == "cross_deg":
        return slope_world(value, "cross")
    if kind == "step_m":
        return step_world(value)
    if kind == "rock_m":
        return rock_world(value)
    if kind in ("vegetation_n", "vegetation"):
        return vegetation_world(value)
    if kind == "roughness":
        return rough_world(value, seed)
    raise InputError(f"unknown test terrain kind {kind!r}")
