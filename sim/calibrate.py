"""Measure what the robot can drive: its limits and time/energy curves, in MuJoCo.

:func:`calibrate` drives the robot straight (``DriveConfig(local=None)``) over controlled test
terrains and returns a :class:`learch.terrain.calibration.RobotCalibration`, which
``roughnav calibrate`` writes to ``assets/husky_calibration.json``.

**Test terrains.** Every terrain is a :class:`TestTerrain` built by one function that tests
reuse: a straight path along +x at the middle of the map, over a flat run-up, a smooth
transition one robot length long (:data:`TRANSITION`), the test section, a transition back and
a flat run-out, where the goal lies.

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

**Pass criterion.** A drive passes when its verdict is ``reached`` and the robot's largest
distance across the straight path stays within ``slide_tolerance`` (0.5 m); a drive that reached
its goal but strayed farther failed as ``slid``.

**Limits.** Each of :data:`learch.terrain.calibration.LIMITS` is scanned coarsely, then bisected
between the largest value passed below the first failure and that failure until the gap is at
most the limit's tolerance. A coarse value that passes above the first failure makes the limit
non-monotone: it is reported in the provenance (``monotone``), not hidden.

**Curves.** Time and energy per horizontal metre of path, measured on the steady part of the
test section only: between the moments the robot's centre crosses two stations along the path
(:data:`STEADY`), read from the trace. They are relative to the same measure on the same layout
with a flat, open test section (factor 1 at 0). The slope curve spans ``-descend`` to ``+climb``
(negative downhill), the roughness curve ``0`` to ``max(roughness)`` and the vegetation curve
``0`` to the vegetation limit, each stopped at the first value that fails.

The six limits and the curve points run concurrently over a process pool; the bisection steps
of one limit are sequential. The physics is deterministic, so the same code gives the same
calibration (apart from ``provenance["timing"]``).
"""

from __future__ import annotations

import itertools
import logging
import math
import time
from collections.abc import Callable, Generator, Iterable
from concurrent.futures import Executor
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from learch.errors import InputError
from learch.terrain.calibration import LIMITS, Curve, Limit, RobotCalibration, file_sha256
from learch.world.world import World
from sim import constants as C
from sim.configs import DriveConfig

__all__ = [
    "CalibrationConfig",
    "DriveResult",
    "TestTerrain",
    "calibrate",
    "calibration_figure",
    "drive_test",
    "rock_world",
    "rough_world",
    "slope_world",
    "step_world",
    "terrain",
    "vegetation_world",
]

logger = logging.getLogger(__name__)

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


# --- one drive ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class DriveResult:
    """The outcome of one test drive, reduced to what the calibration keeps."""

    verdict: str
    """The rollout's verdict, or ``slid`` if it reached the goal off the path."""
    passed: bool
    offset_m: float
    """Largest distance across the path, metres."""
    time_s: float
    """Time between the steady stations, seconds (NaN unless it passed)."""
    energy_j: float
    """Actuator work between the steady stations, joules (NaN unless it passed)."""
    end_m: float = math.nan
    """x of the robot's centre when the verdict was given, metres (where a failure happened)."""
    top_speed: float = math.nan
    """Highest horizontal speed of the drive, m/s (above cruise speed: sliding downhill)."""

    def to_json(self) -> dict:
        return {
            "verdict": self.verdict,
            "passed": self.passed,
            "offset_m": round(self.offset_m, 4),
            "end_m": round(self.end_m, 3),
            "top_speed_mps": round(self.top_speed, 3),
        }


def _crossing(x: np.ndarray, values: np.ndarray, station: float) -> float:
    """``values`` interpolated at the first moment ``x`` reaches ``station``."""
    if not np.any(x >= station):
        return math.nan
    i = int(np.argmax(x >= station))
    if i == 0:
        return float(values[0])
    f = (station - x[i - 1]) / (x[i] - x[i - 1])
    return float(values[i - 1] + f * (values[i] - values[i - 1]))


def drive_test(
    test: TestTerrain, config: DriveConfig | None = None, slide_tolerance: float = 0.5
) -> DriveResult:
    """Drive ``test``'s path straight and judge it by the pass criterion of the module."""
    from sim.rollout import drive

    config = DriveConfig(local=None) if config is None else config
    rollout = drive(test.world, test.path, config)
    pos = rollout.trace["pos"]
    offset = float(np.abs(pos[:, 1] - test.path[0, 1]).max()) if len(pos) else 0.0
    verdict = rollout.verdict
    if verdict == "reached" and offset > slide_tolerance:
        verdict = "slid"
    passed = verdict == "reached"
    t = e = math.nan
    if passed and test.steady[1] > test.steady[0]:
        x, s0, s1 = pos[:, 0], *test.steady
        t = _crossing(x, rollout.trace["t"], s1) - _crossing(x, rollout.trace["t"], s0)
        e = _crossing(x, rollout.trace["energy"], s1) - _crossing(x, rollout.trace["energy"], s0)
    end = float(pos[-1, 0]) if len(pos) else math.nan
    top = float(rollout.trace["speed"].max()) if len(pos) else math.nan
    return DriveResult(verdict, passed, offset, t, e, end, top)


def _run_one(spec: tuple) -> DriveResult:
    kind, value, seed, config, slide = spec
    return drive_test(terrain(kind, value, seed), config, slide)


# --- the calibration ---------------------------------------------------------------------------
def _range(start: float, stop: float, step: float) -> tuple[float, ...]:
    n = round((stop - start) / step)
    return tuple(round(start + i * step, 6) for i in range(n + 1))


@dataclass(frozen=True)
class CalibrationConfig:
    """What :func:`calibrate` drives: coarse scans, tolerances, curve points."""

    scans: dict[str, tuple[float, ...]] = field(
        default_factory=lambda: {
            "climb_deg": _range(10.0, 50.0, 5.0),
            "descend_deg": _range(10.0, 50.0, 5.0),
            "cross_deg": _range(10.0, 50.0, 5.0),
            "step_m": _range(0.05, 0.40, 0.05),
            "rock_m": _range(0.05, 0.60, 0.05),
            "vegetation_n": _range(100.0, 1500.0, 100.0),
        }
    )
    """Coarse scan values of each limit, increasing (degrees, metres, newtons)."""
    tolerances: dict[str, float] = field(
        default_factory=lambda: {
            "climb_deg": 0.5,
            "descend_deg": 0.5,
            "cross_deg": 0.5,
            "step_m": 0.01,
            "rock_m": 0.01,
            "vegetation_n": 10.0,
        }
    )
    """Largest ``failed - passed`` each bisection stops at."""
    slope_step: float = 2.5
    """Spacing of the slope curve's points, degrees (plus the two limits)."""
    roughness: tuple[float, ...] = _range(0.0, 0.2, 0.025)
    """RMS heights of the roughness curve, metres."""
    roughness_seed: int = 0
    vegetation_points: int = 11
    """Points of the vegetation curve, from 0 to the vegetation limit."""
    slide_tolerance: float = 0.5
    """Largest distance across the path of a drive that passes, metres."""
    drive: DriveConfig = field(default_factory=lambda: DriveConfig(local=None))
    """How the robot drives (no local planner: the path is driven as given)."""

    def __post_init__(self) -> None:
        for name in LIMITS:
            scan = self.scans.get(name)
            if not scan or any(b <= a for a, b in itertools.pairwise(scan)):
                raise InputError(f"CalibrationConfig.scans[{name!r}] must be increasing values")
            if not self.tolerances.get(name, 0) > 0:
                raise InputError(f"CalibrationConfig.tolerances[{name!r}] must be > 0")
        if not self.slope_step > 0 or self.vegetation_points < 2 or len(self.roughness) < 2:
            raise InputError("CalibrationConfig: slope_step > 0 and curves of >= 2 points")
        if not self.slide_tolerance > 0:
            raise InputError(f"slide_tolerance must be > 0 m, got {self.slide_tolerance!r}")

    @property
    def expected_drives(self) -> int:
        """About how many drives :func:`calibrate` makes (for a progress bar)."""
        n = 0
        for name, scan in self.scans.items():
            gap = (scan[1] - scan[0]) if len(scan) > 1 else scan[0]
            n += len(scan) + max(math.ceil(math.log2(gap / self.tolerances[name])), 0)
        slopes = math.ceil(70.0 / self.slope_step) + 3  # about -35 to +35 degrees
        return n + len(self.roughness) + self.vegetation_points + slopes

    def to_json(self) -> dict:
        return {
            "scans": {k: list(v) for k, v in self.scans.items()},
            "tolerances": dict(self.tolerances),
            "slope_step_deg": self.slope_step,
            "roughness_m": list(self.roughness),
            "roughness_seed": self.roughness_seed,
            "roughness_correlation_m": ROUGH_CORRELATION,
            "vegetation_points": self.vegetation_points,
            "slide_tolerance_m": self.slide_tolerance,
            "steady_stations_m": list(STEADY),
            "transition_m": TRANSITION,
            "rock_radius_per_height": ROCK_RADIUS_PER_HEIGHT,
            "drive": {
                "local": None,
                "time_limit": self.drive.time_limit,
                "goal_tolerance": self.drive.goal_tolerance,
                "stuck_time": self.drive.stuck_time,
                "tilt_limit_deg": round(math.degrees(self.drive.tilt_limit), 6),
                "cruise_speed": self.drive.control.cruise_speed,
            },
        }


Request = tuple[str, float]
Search = Generator[list[Request], dict[Request, DriveResult], dict]


def _limit_search(name: str, scan: tuple[float, ...], tolerance: float) -> Search:
    """Coarse scan, then bisection; returns the limit's record (for provenance and the Limit)."""
    results = yield [(name, v) for v in scan]
    points = {v: results[(name, v)] for v in scan}
    fails = [v for v in scan if not points[v].passed]
    if not fails:
        raise InputError(f"{name}: every scan value passed up to {scan[-1]:g}; widen the scan")
    first_fail = fails[0]
    below = [v for v in scan if v < first_fail]
    if not below:
        raise InputError(f"{name}: the smallest scan value {scan[0]:g} failed; lower the scan")
    above_passed = [v for v in scan if v > first_fail and points[v].passed]
    lo, hi = below[-1], first_fail
    while hi - lo > tolerance:
        mid = round(0.5 * (lo + hi), 6)
        result = (yield [(name, mid)])[(name, mid)]
        points[mid] = result
        lo, hi = (mid, hi) if result.passed else (lo, mid)
    return {
        "limit": Limit(lo, hi, points[hi].verdict),
        "points": points,
        "monotone": not above_passed,
        "passed_above_failure": above_passed,
    }


def _run_searches(
    searches: dict[str, Search],
    run: Callable[[list[Request]], dict[Request, DriveResult]],
) -> dict[str, dict]:
    """Step every search in lockstep: gather their requests, drive them together, feed back."""
    done: dict[str, dict] = {}
    pending = {name: next(s) for name, s in searches.items()}
    while pending:
        results = run([r for reqs in pending.values() for r in reqs])
        after = {}
        for name, reqs in pending.items():
            try:
                after[name] = searches[name].send({r: results[r] for r in reqs})
            except StopIteration as stop:
                done[name] = stop.value
        pending = after
    return done


def _factors(results: Iterable[DriveResult], reference: DriveResult) -> tuple[list, list]:
    times, energies = [], []
    for r in results:
        times.append(round(r.time_s / reference.time_s, 6))
        energies.append(round(r.energy_j / reference.energy_j, 6))
    return times, energies


def calibrate(
    config: CalibrationConfig | None = None,
    *,
    executor: Executor | None = None,
    progress: Callable[[int], None] | None = None,
) -> RobotCalibration:
    """Measure the robot's limits and curves (see the module docstring).

    Parameters
    ----------
    config : CalibrationConfig, optional
    executor : concurrent.futures.Executor, optional
        Where the drives run (a :func:`sim.workers.worker_pool`); in this process when None.
    progress : callable, optional
        Called with the number of drives just finished, after every batch.

    Returns
    -------
    RobotCalibration
        ``provenance["timing"]`` holds the wall times; everything else is deterministic.
    """
    import mujoco

    import learch

    config = CalibrationConfig() if config is None else config
    started = time.perf_counter()
    cache: dict[tuple, DriveResult] = {}

    def run(requests: list[Request]) -> dict[Request, DriveResult]:
        todo = sorted({r for r in requests if r not in cache})
        specs = [
            (k, v, config.roughness_seed, config.drive, config.slide_tolerance) for k, v in todo
        ]
        outcomes = map(_run_one, specs) if executor is None else executor.map(_run_one, specs)
        for request, outcome in zip(todo, outcomes, strict=True):
            cache[request] = outcome
        if progress is not None and todo:
            progress(len(todo))
        return {r: cache[r] for r in requests}

    def curve(points: list[Request]) -> Search:
        yield points
        return {}

    # Phase 1: the six limits, with the flat reference and the roughness curve alongside.
    searches: dict[str, Search] = {
        name: _limit_search(name, config.scans[name], config.tolerances[name]) for name in LIMITS
    }
    searches["roughness"] = curve([("roughness", v) for v in config.roughness])
    searches["flat"] = curve([("slope", 0.0), ("vegetation", 0.0)])
    found = _run_searches(searches, run)
    limits = {name: found[name]["limit"] for name in LIMITS}

    # Phase 2: the slope and vegetation curves, within the limits.
    climb, descend = limits["climb_deg"].passed, limits["descend_deg"].passed
    step = config.slope_step
    slopes = sorted(
        {-descend, climb, 0.0}
        | {round(-k * step, 6) for k in range(1, math.ceil(descend / step)) if k * step < descend}
        | {round(k * step, 6) for k in range(1, math.ceil(climb / step)) if k * step < climb}
    )
    veg_limit = limits["vegetation_n"].passed
    n = config.vegetation_points
    vegetation = [round(veg_limit * i / (n - 1), 3) for i in range(n)]
    run([("slope", v) for v in slopes] + [("vegetation", v) for v in vegetation])

    curves, dropped = {}, {}
    for name, values, reference in (
        ("slope", slopes, ("slope", 0.0)),
        ("roughness", list(config.roughness), ("roughness", 0.0)),
        ("vegetation", vegetation, ("vegetation", 0.0)),
    ):
        if reference not in cache:
            raise InputError(f"the {name} curve must start at 0")
        ref = cache[reference]
        kept, fails = [], []
        for v in values:
            result = cache[(name, v)]
            if not result.passed:
                fails.append(v)
                break  # the curve spans passable values only
            kept.append(v)
        if len(kept) < 2:
            raise InputError(f"the {name} curve has fewer than 2 passable points: {kept}")
        times, energies = _factors([cache[(name, v)] for v in kept], ref)
        curves[name] = Curve(np.array(kept), np.array(times), np.array(energies))
        if fails:
            dropped[name] = {"first_failure": fails[0], "verdict": cache[(name, fails[0])].verdict}

    flat = cache[("slope", 0.0)]
    span = STEADY[1] - STEADY[0]
    wall = time.perf_counter() - started
    provenance = {
        "versions": {
            "roughnav": getattr(learch, "__version__", _version()),
            "mujoco": mujoco.__version__,
            "numpy": np.__version__,
        },
        "config": config.to_json(),
        "drives": len(cache),
        "scans": {
            name: {
                "points": [
                    {"value": v, **r.to_json()} for v, r in sorted(found[name]["points"].items())
                ],
                "monotone": found[name]["monotone"],
                "passed_above_failure": found[name]["passed_above_failure"],
            }
            for name in LIMITS
        },
        "curves": {
            name: {
                "points": [
                    {"value": v, **r.to_json()} for (k, v), r in sorted(cache.items()) if k == name
                ],
                **({"stopped_at": dropped[name]} if name in dropped else {}),
            }
            for name in ("slope", "roughness", "vegetation")
        },
        "timing": {"wall_s": round(wall, 1)},
    }
    return RobotCalibration(
        robot="husky",
        robot_sha256=file_sha256(C.ROBOT_XML),
        limits=limits,
        curves=curves,
        flat_speed=round(span / flat.time_s, 6),
        flat_energy=round(flat.energy_j / span, 6),
        provenance=provenance,
    )


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("roughnav")
    except PackageNotFoundError:
        return "unknown"


SLID_COLOUR = (0, 150, 210)
"""RGB colour of ``slid`` in the figure (a verdict of the calibration only)."""


def calibration_figure(calibration: RobotCalibration, path) -> None:
    """Draw the limits with their scan points and the time/energy curves to a PNG at ``path``.

    Top row: each limit's scan and bisection points, coloured by verdict, and the bracket
    ``[passed, failed]``. Bottom row: each curve's time factor (left axis) and energy factor
    (right axis, logarithmic).
    """
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    from learch.evaluation.figures import _save
    from sim.outcomes import VERDICT_COLOURS

    def colour(verdict: str) -> tuple[float, float, float]:
        rgb = SLID_COLOUR if verdict == "slid" else VERDICT_COLOURS.get(verdict, (128, 128, 128))
        return tuple(c / 255 for c in rgb)

    fig = Figure(figsize=(15.0, 7.0), layout="constrained")
    grid = fig.add_gridspec(2, 6, height_ratios=(1.0, 2.2))
    scans = calibration.provenance.get("scans", {})
    seen: set[str] = set()
    units = {
        "climb_deg": "slope up (deg)",
        "descend_deg": "slope down (deg)",
        "cross_deg": "slope across (deg)",
        "step_m": "step up (m)",
        "rock_m": "rock height (m)",
        "vegetation_n": "resistance (N)",
    }
    for i, name in enumerate(LIMITS):
        ax = fig.add_subplot(grid[0, i])
        lim = calibration.limits[name]
        for p in scans.get(name, {}).get("points", []):
            seen.add(p["verdict"])
            ax.plot(p["value"], 0.0, "o" if p["passed"] else "X", color=colour(p["verdict"]))
        ax.axvspan(lim.passed, lim.failed, color="0.6", alpha=0.5, lw=0)
        ax.axvline(lim.passed, color="k", lw=0.8)
        ax.set_yticks([])
        ax.set_ylim(-1.0, 1.0)
        ax.set_title(f"{name} = {lim.passed:g}\n({lim.failure} at {lim.failed:g})", fontsize=9)
        ax.set_xlabel(units.get(name, name), fontsize=8)
        ax.tick_params(labelsize=7)
    order = ["reached", "slid", *(v for v in VERDICT_COLOURS if v != "reached")]
    handles = [
        Line2D([], [], ls="", marker="o" if v == "reached" else "X", color=colour(v), label=v)
        for v in order
        if v in seen
    ]
    fig.legend(handles=handles, loc="outside upper right", ncols=len(handles), fontsize=8)
    labels = {
        "slope": "along-track slope (deg, < 0 downhill)",
        "roughness": "RMS height about the plane (m)",
        "vegetation": "vegetation resistance (N)",
    }
    for j, (name, c) in enumerate(calibration.curves.items()):
        ax = fig.add_subplot(grid[1, 2 * j : 2 * j + 2])
        ax.plot(c.x, c.time_factor, "o-", color="tab:blue")
        ax.axhline(1.0, color="0.7", lw=0.6)
        ax.set_xlabel(labels.get(name, name))
        ax.set_ylabel("time per metre / flat", color="tab:blue")
        ax.set_ylim(bottom=0.0)
        energy = ax.twinx()
        energy.semilogy(c.x, c.energy_factor, "s--", color="tab:red")
        energy.set_ylabel("energy per metre / flat (log)", color="tab:red")
    fig.suptitle(
        f"{calibration.robot}: measured limits and curves (flat ground: "
        f"{calibration.flat_speed:.2f} m/s, {calibration.flat_energy:.1f} J/m)",
        x=0.02,
        ha="left",
    )
    _save(fig, path)
