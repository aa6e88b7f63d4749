"""``sim.calibrate`` and ``roughnav calibrate``: the bundled limits hold in physics, the test
terrains are what they claim, the calibration is deterministic, and bad arguments are refused."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from learch.terrain.calibration import LIMITS, load_calibration
from learch.terrain.vegetation import vegetation_resistance
from sim.calibrate import (
    CalibrationConfig,
    DriveResult,
    _limit_search,
    _run_searches,
    calibrate,
    drive_test,
)
from sim.calibration_terrains import (
    STEADY,
    TEST,
    rock_world,
    rough_world,
    slope_world,
    step_world,
    terrain,
    vegetation_world,
)

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def bundled():
    return load_calibration()


@pytest.mark.parametrize("name", list(LIMITS))
def test_bundled_limit_holds(bundled, name):
    """At 90 % of each limit the robot reaches the goal on the path; at 110 % it fails."""
    value = bundled.limit(name)
    below = drive_test(terrain(name, 0.9 * value))
    assert below.passed, (name, 0.9 * value, below)
    above = drive_test(terrain(name, 1.1 * value))
    assert not above.passed, (name, 1.1 * value, above)


def test_slope_world_grade():
    for mode, sign in (("climb", 1.0), ("descend", -1.0)):
        world = slope_world(30.0, mode).world
        x = np.array([[10.0, 4.0], [14.0, 4.0]])
        z = world.height_at(x)
        assert (z[1] - z[0]) / 4.0 == pytest.approx(sign * np.tan(np.radians(30.0)), rel=1e-3)
    cross = slope_world(30.0, "cross").world
    a, b = cross.height_at(np.array([[12.0, 3.0], [12.0, 5.0]]))
    assert (b - a) / 2.0 == pytest.approx(np.tan(np.radians(30.0)), rel=1e-3)
    assert cross.height_at(np.array([12.0, 4.0])) == pytest.approx(0.0, abs=1e-9)
    assert np.all(slope_world(0.0).world.elevation == 0.0)


def test_step_world_is_a_step():
    world = step_world(0.12).world
    assert world.resolution == 0.05
    jumps = np.diff(world.elevation[0])
    assert jumps.max() == pytest.approx(0.12) and np.count_nonzero(jumps) == 1


def test_rock_world_has_one_typical_rock():
    world = rock_world(0.3).world
    assert world.rock_height.tolist() == [0.3]
    assert world.rock_radius[0] == pytest.approx(0.36)
    assert world.rock_xy[0, 1] == pytest.approx(terrain("rock_m", 0.3).path[0, 1])


def test_vegetation_world_field():
    test = vegetation_world(1700.0)
    field = vegetation_resistance(test.world)
    xs = (np.arange(field.shape[1]) + 0.5) * test.world.resolution
    inner = (xs > TEST[0] + 0.5) & (xs < TEST[1] - 0.5)
    assert np.allclose(field[:, inner], 1700.0, rtol=1e-12)
    assert np.all(field[:, xs < TEST[0] - 1.0] == 0.0)
    assert np.all(vegetation_resistance(vegetation_world(0.0).world) == 0.0)


def test_rough_world_rms_and_seed():
    a, b = rough_world(0.1, seed=1).world, rough_world(0.2, seed=1).world
    xs = (np.arange(a.shape[1]) + 0.5) * a.resolution
    inside = (xs > TEST[0]) & (xs < TEST[1])
    assert np.sqrt(np.mean(a.elevation[:, inside] ** 2)) == pytest.approx(0.1)
    assert np.allclose(2.0 * a.elevation, b.elevation)  # one shape, scaled
    assert not np.allclose(a.elevation, rough_world(0.1, seed=2).world.elevation)
    assert np.all(a.elevation[:, xs < TEST[0] - 1.0] == 0.0)  # flat run-up
    assert STEADY[0] > TEST[0] and STEADY[1] < TEST[1]


TINY = CalibrationConfig(
    scans={
        "climb_deg": (30.0, 40.0),
        "descend_deg": (30.0, 40.0),
        "cross_deg": (30.0, 40.0),
        "step_m": (0.1, 0.2),
        "rock_m": (0.1, 0.2),
        "vegetation_n": (500.0, 800.0),
    },
    tolerances={
        "climb_deg": 10.0,
        "descend_deg": 10.0,
        "cross_deg": 10.0,
        "step_m": 0.1,
        "rock_m": 0.1,
        "vegetation_n": 300.0,
    },
    slope_step=30.0,
    roughness=(0.0, 0.05),
    vegetation_points=2,
)


def _without_timing(data: dict) -> dict:
    data = json.loads(json.dumps(data))
    data["provenance"].pop("timing")
    return data


def test_tiny_calibration_is_deterministic(tmp_path):
    from sim.workers import worker_pool

    first = calibrate(TINY)
    with worker_pool(max_workers=2) as pool:
        second = calibrate(TINY, executor=pool)
    assert _without_timing(first.to_json()) == _without_timing(second.to_json())
    first.save(tmp_path / "c.json")
    loaded = load_calibration(tmp_path / "c.json")
    assert loaded.limits == first.limits
    assert loaded.limits["climb_deg"].passed == 30.0 and loaded.limits["climb_deg"].failed == 40.0
    slope = loaded.curves["slope"]
    assert slope.x.tolist() == [-30.0, 0.0, 30.0]
    assert slope.time_factor[1] == 1.0 and slope.energy_factor[1] == 1.0
    assert loaded.provenance["drives"] > 0 and "wall_s" in loaded.provenance["timing"]


def _fake(passes) -> callable:
    """A drive runner for the searches: a value passes when ``passes(value)``."""

    def run(requests):
        return {
            (k, v): DriveResult("reached" if passes(v) else "stuck", passes(v), 0.0, 1.0, 1.0)
            for k, v in requests
        }

    return run


def test_bisection_brackets_the_limit_within_its_tolerance():
    searches = {"step_m": _limit_search("step_m", (0.1, 0.2, 0.3), 0.01)}
    found = _run_searches(searches, _fake(lambda v: v <= 0.137))["step_m"]
    lim = found["limit"]
    assert lim.passed <= 0.137 < lim.failed and lim.margin <= 0.01
    assert lim.failure == "stuck" and found["monotone"]
    assert len(found["points"]) == 3 + 4  # 0.1 -> 0.0125 in four halvings


def test_a_non_monotone_scan_is_reported():
    searches = {"rock_m": _limit_search("rock_m", (0.1, 0.2, 0.3, 0.4), 0.05)}
    found = _run_searches(searches, _fake(lambda v: v < 0.15 or v > 0.35))["rock_m"]
    assert not found["monotone"] and found["passed_above_failure"] == [0.4]
    assert found["limit"].passed == 0.1 and found["limit"].failed == 0.15


@pytest.mark.parametrize(
    ("passes", "words"), [(lambda v: True, "widen"), (lambda v: False, "lower")]
)
def test_a_scan_without_a_bracket_is_refused(passes, words):
    searches = {"climb_deg": _limit_search("climb_deg", (10.0, 20.0), 1.0)}
    with pytest.raises(ValueError, match=words):
        _run_searches(searches, _fake(passes))


def test_summary_lists_every_limit(bundled):
    from sim.cli.calibrate import summary

    text = summary(bundled)
    for name in LIMITS:
        assert name in text
    assert len(text.splitlines()) <= 24


def test_figure(bundled, tmp_path):
    from sim.cli.calibrate import calibration_figure

    calibration_figure(bundled, tmp_path / "c.png")
    assert (tmp_path / "c.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_config_refuses_a_bad_scan():
    with pytest.raises(ValueError, match="climb_deg"):
        dataclasses.replace(TINY, scans={**TINY.scans, "climb_deg": (40.0, 30.0)})
