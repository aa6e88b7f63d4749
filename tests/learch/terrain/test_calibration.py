"""The calibration file: the bundled one loads, and every malformed one is refused in one line."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from learch.errors import FormatError, InputError
from learch.terrain.calibration import (
    CURVES,
    DEFAULT_CALIBRATION,
    LIMITS,
    RobotCalibration,
    load_calibration,
)


@pytest.fixture(scope="module")
def bundled() -> dict:
    return json.loads(DEFAULT_CALIBRATION.read_text())


def test_bundled_calibration_loads():
    calibration = load_calibration()
    assert calibration.robot == "husky"
    assert set(calibration.limits) == set(LIMITS)
    assert set(calibration.curves) == set(CURVES)
    for lim in calibration.limits.values():
        assert 0 < lim.passed < lim.failed
    for curve in calibration.curves.values():
        assert np.all(np.diff(curve.x) > 0)
        assert np.all(curve.time_factor > 0) and np.all(curve.energy_factor > 0)
    assert calibration.slope_limit_deg == min(
        calibration.limit(n) for n in ("climb_deg", "descend_deg", "cross_deg")
    )


def test_round_trip(bundled, tmp_path):
    calibration = RobotCalibration.from_json(bundled)
    calibration.save(tmp_path / "c.json")
    assert json.loads((tmp_path / "c.json").read_text()) == bundled


def _refused(tmp_path, data: dict, error: type, *words: str, **kwargs) -> None:
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(error) as info:
        load_calibration(path, **kwargs)
    message = str(info.value)
    assert "\n" not in message
    assert str(path) in message
    for word in words:
        assert word in message, (word, message)


def _edit(bundled: dict, *keys, value) -> dict:
    data = copy.deepcopy(bundled)
    where = data
    for key in keys[:-1]:
        where = where[key]
    where[keys[-1]] = value
    return data


def test_another_robot(bundled, tmp_path):
    _refused(tmp_path, _edit(bundled, "robot", value="jackal"), InputError, "jackal", "husky")


def test_another_robot_asked_for(bundled, tmp_path):
    _refused(tmp_path, bundled, InputError, "husky", "jackal", robot="jackal")


def test_another_format_version(bundled, tmp_path):
    _refused(tmp_path, _edit(bundled, "version", value=2), FormatError, "version")


def test_not_a_calibration(bundled, tmp_path):
    _refused(tmp_path, _edit(bundled, "format", value="roughnav.world"), FormatError, "format")


def test_limit_outside_its_physical_range(bundled, tmp_path):
    data = _edit(bundled, "limits", "climb_deg", "passed", value=95.0)
    data["limits"]["climb_deg"]["value"] = 95.0
    _refused(tmp_path, data, InputError, "limits.climb_deg.passed", "95")


def test_failed_not_above_passed(bundled, tmp_path):
    lim = bundled["limits"]["step_m"]
    data = _edit(bundled, "limits", "step_m", "failed", value=lim["passed"])
    _refused(tmp_path, data, InputError, "limits.step_m", "failed", "passed")


def test_value_differs_from_passed(bundled, tmp_path):
    data = _edit(bundled, "limits", "rock_m", "value", value=0.5)
    _refused(tmp_path, data, InputError, "limits.rock_m.value")


def test_missing_limit(bundled, tmp_path):
    data = copy.deepcopy(bundled)
    del data["limits"]["vegetation_n"]
    _refused(tmp_path, data, InputError, "limits.vegetation_n", "missing")


def test_curve_not_increasing(bundled, tmp_path):
    x = list(bundled["curves"]["slope"]["x"])
    x[1], x[2] = x[2], x[1]
    _refused(
        tmp_path,
        _edit(bundled, "curves", "slope", "x", value=x),
        InputError,
        "curves.slope.x",
        "increasing",
    )


def test_curve_factor_not_positive(bundled, tmp_path):
    factors = list(bundled["curves"]["roughness"]["time_factor"])
    factors[-1] = 0.0
    data = _edit(bundled, "curves", "roughness", "time_factor", value=factors)
    _refused(tmp_path, data, InputError, "curves.roughness.time_factor")


def test_curve_lengths_differ(bundled, tmp_path):
    factors = list(bundled["curves"]["vegetation"]["energy_factor"])[:-1]
    data = _edit(bundled, "curves", "vegetation", "energy_factor", value=factors)
    _refused(tmp_path, data, InputError, "curves.vegetation", "length")


def test_non_finite_flat_speed(bundled, tmp_path):
    path = tmp_path / "bad.json"
    text = json.dumps(_edit(bundled, "flat", "speed_mps", value=1.0))
    path.write_text(text.replace('"speed_mps": 1.0', '"speed_mps": NaN'))
    with pytest.raises(InputError) as info:
        load_calibration(path)
    assert "flat.speed_mps" in str(info.value) or "NaN" in str(info.value)


def test_edited_robot_is_refused(bundled, tmp_path):
    xml = tmp_path / "husky.xml"
    xml.write_text("<mujoco/>")
    _refused(tmp_path, bundled, InputError, "SHA-256", "calibrate", robot_xml=xml)
