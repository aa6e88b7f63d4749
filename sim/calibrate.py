"""Measure what the robot can drive: its limits and time/energy curves, in MuJoCo.

:func:`calibrate` drives the robot straight (``DriveConfig.reference(local=None)``: the
reference physics settings, whatever the rollouts' default) over controlled test terrains and
returns a :class:`learch.terrain.calibration.RobotCalibration`, which ``roughnav calibrate``
writes to ``assets/husky_calibration.json``.

**Test terrains** (:mod:`sim.calibration_terrains`): straight paths over a flat run-up, a
smooth transition, a test section of one slope (up, down or across), step, rock, vegetation
resistance or roughness, and a flat run-out.

**Pass criterion.** A drive passes when its verdict is ``reached`` and the robot's largest
distance across the straight path stays within ``slide_tolerance`` (0.5 m); a drive that reached
its goal but strayed farther failed as ``slid``.

**Limits.** Each of :data:`learch.terrain.calibration.LIMITS` is scanned coarsely, then bisected
between the largest value passed below the first failure and that failure until the gap is at
most the limit's tolerance. A coarse value that passes above the first failure makes the limit
non-monotone: it is reported in the provenance (``monotone``), not hidden.

**Curves.** Time and energy per horizontal metre of path, measured on the steady part of the
test section only: between the moments the robot's centre crosses two stations along the path
(:data:`sim.calibration_terrains.STEADY`), read from the trace. They are relative to the same
measure on the same layout with a flat, open test section (factor 1 at 0). The slope curve
spans ``-descend`` to ``+climb`` (negative downhill), the roughness curve ``0`` to
``max(roughness)`` and the vegetation curve ``0`` to the vegetation limit, each stopped at the
first value that fails.

The six limits and the curve points run concurrently over a process pool; the bisection steps
of one limit are sequential. The physics is deterministic, so the same code gives the same
calibration (apart from ``provenance["timing"]``).
"""

from __future__ import annotations

import itertools
import math
import os
import time
from collections.abc import Callable, Generator, Iterable
from concurrent.futures import Executor
from dataclasses import dataclass, field

import numpy as np

from learch.errors import InputError
from learch.terrain.calibration import LIMITS, Curve, Limit, RobotCalibration, file_sha256
from sim import constants as C
from sim.calibration_terrains import (
    ROCK_RADIUS_PER_HEIGHT,
    ROUGH_CORRELATION,
    STEADY,
    TRANSITION,
    TestTerrain,
    terrain,
)
from sim.configs import DriveConfig

__all__ = ["CalibrationConfig", "DriveResult", "calibrate", "drive_test"]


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

    config = DriveConfig.reference(local=None) if config is None else config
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
    drive: DriveConfig = field(default_factory=lambda: DriveConfig.reference(local=None))
    """How the robot drives (no local planner: the path is driven as given), with the
    reference physics settings (:meth:`sim.configs.DriveConfig.reference`)."""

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
                "control_period_s": self.drive.control_period,
                "physics": dict(vars(self.drive.physics)),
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


def _canonical(kind: str, value: float) -> Request:
    """The one name of a drive: a curve point on a limit's terrain is that limit's drive."""
    if kind == "slope":
        return ("climb_deg", value) if value >= 0 else ("descend_deg", -value)
    if kind == "vegetation":
        return ("vegetation_n", value)
    return (kind, value)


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
        ``provenance["timing"]`` holds the wall time, the CPU count and the machine's load (1-min
        average at the start and the end); everything else is deterministic.
    """
    import mujoco

    import learch

    config = CalibrationConfig() if config is None else config
    started = time.perf_counter()
    load_before = os.getloadavg()[0]
    cache: dict[tuple, DriveResult] = {}

    def run(requests: list[Request]) -> dict[Request, DriveResult]:
        todo = sorted({_canonical(*r) for r in requests} - cache.keys())
        specs = [
            (k, v, config.roughness_seed, config.drive, config.slide_tolerance) for k, v in todo
        ]
        outcomes = map(_run_one, specs) if executor is None else executor.map(_run_one, specs)
        for request, outcome in zip(todo, outcomes, strict=True):
            cache[request] = outcome
        if progress is not None and todo:
            progress(len(todo))
        return {r: cache[_canonical(*r)] for r in requests}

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

    def drove(kind: str, value: float) -> DriveResult:
        return cache[_canonical(kind, value)]

    curves, dropped, points = {}, {}, {}
    for name, values, reference in (
        ("slope", slopes, ("slope", 0.0)),
        ("roughness", list(config.roughness), ("roughness", 0.0)),
        ("vegetation", vegetation, ("vegetation", 0.0)),
    ):
        if 0.0 not in values:
            raise InputError(f"the {name} curve must include 0")
        ref = drove(*reference)
        # Outwards from 0 on each side, up to the first value that fails: the curve spans
        # passable values only.
        kept, fails = [0.0], []
        for side in (sorted(v for v in values if v < 0)[::-1], sorted(v for v in values if v > 0)):
            for v in side:
                if not drove(name, v).passed:
                    fails.append(v)
                    break
                kept.append(v)
        kept.sort()
        if len(kept) < 2:
            raise InputError(f"the {name} curve has fewer than 2 passable points: {kept}")
        times, energies = _factors([drove(name, v) for v in kept], ref)
        curves[name] = Curve(np.array(kept), np.array(times), np.array(energies))
        points[name] = [{"value": v, **drove(name, v).to_json()} for v in sorted(values)]
        if fails:
            dropped[name] = [{"first_failure": v, "verdict": drove(name, v).verdict} for v in fails]

    flat = drove("slope", 0.0)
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
                "points": points[name],
                **({"stopped_at": dropped[name]} if name in dropped else {}),
            }
            for name in ("slope", "roughness", "vegetation")
        },
        "timing": {
            "wall_s": round(wall, 1),
            "cpus": os.cpu_count(),
            "load_1min": [round(load_before, 2), round(os.getloadavg()[0], 2)],
        },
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
