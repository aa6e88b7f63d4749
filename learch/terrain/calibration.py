"""What the robot can drive, as measured in physics: the calibration file and its checks.

``roughnav calibrate`` (:mod:`sim.calibrate`) drives the robot over controlled test terrains in
MuJoCo and writes a :class:`RobotCalibration` as JSON (``assets/<robot>_calibration.json``). The
calibrated true cost (:mod:`learch.terrain.truecost`) reads it; it needs no physics itself.

A calibration holds

- six **limits** (:data:`LIMITS`), each a :class:`Limit`: the largest value the robot passed and
  the smallest it failed at, with the verdict of that failure. The limit's ``value`` is the
  largest passed, so the gap ``failed - passed`` is the margin at which it was seen;
- three **curves** (:data:`CURVES`), each a :class:`Curve`: time and energy per metre, relative
  to flat open ground, against the along-track slope (degrees, negative downhill), the
  roughness of the ground (RMS height about its plane, metres) and the vegetation resistance
  (newtons, :func:`learch.terrain.vegetation.vegetation_resistance`);
- the **flat** reference: speed, seconds and joules per metre on flat open ground.

File format (JSON): ``format`` (``"roughnav.calibration"``), ``version``, ``robot`` (the robot's
name), ``robot_sha256`` (the SHA-256 of its MJCF file, so that a calibration of an edited robot
is refused), ``limits``, ``curves``, ``flat`` and ``provenance`` (free-form: versions, settings
and timings of the run). See ``docs/formats.md``.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from learch.checks import check_finite, shown
from learch.errors import FormatError, InputError
from learch.fileio import check_format, read_json, write_json

__all__ = [
    "CALIBRATION_FORMAT",
    "CALIBRATION_VERSION",
    "CURVES",
    "DEFAULT_CALIBRATION",
    "LIMITS",
    "Curve",
    "Limit",
    "RobotCalibration",
    "file_sha256",
    "load_calibration",
]

CALIBRATION_FORMAT = "roughnav.calibration"
CALIBRATION_VERSION = 1

ASSETS = Path(__file__).resolve().parent.parent.parent / "assets"
DEFAULT_ROBOT = "husky"
DEFAULT_CALIBRATION = ASSETS / f"{DEFAULT_ROBOT}_calibration.json"
"""The bundled calibration of the bundled robot (``assets/husky.xml``)."""

LIMITS: dict[str, tuple[str, float, float]] = {
    "climb_deg": ("steepest slope driven straight up", 0.0, 80.0),
    "descend_deg": ("steepest slope driven straight down", 0.0, 80.0),
    "cross_deg": ("steepest slope driven across, along its contour", 0.0, 80.0),
    "step_m": ("highest step in the ground driven up", 0.0, 2.0),
    "rock_m": ("tallest rock driven over", 0.0, 2.0),
    "vegetation_n": ("strongest vegetation resistance pushed through", 0.0, 1e5),
}
"""Each limit's meaning and its physical range ``(low, high)``, exclusive of ``low``."""

CURVES: dict[str, tuple[str, float, float]] = {
    "slope": ("along-track slope, degrees, negative downhill", -80.0, 80.0),
    "roughness": ("RMS height of the ground about its plane, metres", 0.0, 2.0),
    "vegetation": ("vegetation resistance, newtons", 0.0, 1e5),
}
"""Each curve's abscissa and its physical range ``[low, high]``."""

MAX_FACTOR = 1000.0
"""Largest time or energy factor a curve may hold (relative to flat open ground)."""
MAX_CURVE_POINTS = 1000


@dataclass(frozen=True)
class Limit:
    """One measured limit: passed at ``passed``, failed at ``failed`` with verdict ``failure``."""

    passed: float
    """Largest value the robot passed."""
    failed: float
    """Smallest value the robot failed at, > ``passed``."""
    failure: str
    """Verdict of the drive at ``failed`` (``stuck``, ``flipped``, ...)."""

    @property
    def value(self) -> float:
        """The limit: the largest value passed."""
        return self.passed

    @property
    def margin(self) -> float:
        """``failed - passed``: how finely the limit is placed."""
        return self.failed - self.passed


@dataclass(frozen=True, eq=False)
class Curve:
    """Time and energy per metre relative to flat open ground, sampled at increasing ``x``.

    Between samples the factors are interpolated linearly, beyond them held at the end values.
    """

    x: np.ndarray
    """(N,) float64, strictly increasing abscissae (units: see :data:`CURVES`)."""
    time_factor: np.ndarray
    """(N,) float64 > 0, seconds per metre over those on flat open ground."""
    energy_factor: np.ndarray
    """(N,) float64 > 0, joules per metre over those on flat open ground."""

    def time_at(self, x: np.ndarray) -> np.ndarray:
        """The time factor at ``x``, interpolated."""
        return np.interp(x, self.x, self.time_factor)

    def energy_at(self, x: np.ndarray) -> np.ndarray:
        """The energy factor at ``x``, interpolated."""
        return np.interp(x, self.x, self.energy_factor)

    def to_json(self) -> dict:
        return {
            "x": self.x.tolist(),
            "time_factor": self.time_factor.tolist(),
            "energy_factor": self.energy_factor.tolist(),
        }


@dataclass(frozen=True, eq=False)
class RobotCalibration:
    """A robot's measured limits and time/energy curves (see the module docstring)."""

    robot: str
    """The robot's name (``husky``)."""
    robot_sha256: str
    """SHA-256 of the robot's MJCF file when it was calibrated (64 hex digits)."""
    limits: dict[str, Limit]
    """One :class:`Limit` per name of :data:`LIMITS`."""
    curves: dict[str, Curve]
    """One :class:`Curve` per name of :data:`CURVES`."""
    flat_speed: float
    """Mean speed on flat open ground, m/s."""
    flat_energy: float
    """Actuator work per metre on flat open ground, J/m."""
    provenance: dict[str, Any] = field(default_factory=dict)
    """How the calibration was made (versions, settings, timings); not checked."""

    def __post_init__(self) -> None:
        if not isinstance(self.robot, str) or not self.robot.isidentifier():
            raise InputError(f"robot must be a name (letters, digits, _), got {shown(self.robot)}")
        digest = self.robot_sha256
        if not (
            isinstance(digest, str)
            and len(digest) == 64
            and all(c in "0123456789abcdef" for c in digest)
        ):
            raise InputError(f"robot_sha256 must be 64 lowercase hex digits, got {shown(digest)}")
        check_finite(self.flat_speed, "flat.speed_mps", 1e-3, 100.0)
        check_finite(self.flat_energy, "flat.energy_j_per_m", 0.0, 1e6)
        for name in LIMITS:
            if not isinstance(self.limits.get(name), Limit):
                raise InputError(f"limits.{name} is missing")

    def limit(self, name: str) -> float:
        """The value of limit ``name`` (see :data:`LIMITS`)."""
        return self.limits[name].value

    @property
    def slope_limit_deg(self) -> float:
        """The steepest slope passable at every heading: the least of climb, descent, cross."""
        return min(self.limit("climb_deg"), self.limit("descend_deg"), self.limit("cross_deg"))

    def to_json(self) -> dict:
        return {
            "format": CALIBRATION_FORMAT,
            "version": CALIBRATION_VERSION,
            "robot": self.robot,
            "robot_sha256": self.robot_sha256,
            "limits": {
                name: {
                    "value": lim.value,
                    "passed": lim.passed,
                    "failed": lim.failed,
                    "failure": lim.failure,
                }
                for name, lim in self.limits.items()
            },
            "curves": {name: curve.to_json() for name, curve in self.curves.items()},
            "flat": {"speed_mps": self.flat_speed, "energy_j_per_m": self.flat_energy},
            "provenance": self.provenance,
        }

    def save(self, path: str | Path) -> None:
        """Write the calibration atomically as JSON."""
        write_json(path, self.to_json())

    @classmethod
    def from_json(cls, data: Any, where: str = "calibration") -> RobotCalibration:
        """Check and build a calibration from its JSON form; errors name ``where`` and the field."""
        if not isinstance(data, dict):
            raise FormatError(f"{where}: expected a JSON object, got {type(data).__name__}")
        check_format(data, CALIBRATION_FORMAT, CALIBRATION_VERSION, where, "calibration")
        try:
            limits = {name: _limit(data, name) for name in LIMITS}
            curves = {name: _curve(data, name) for name in CURVES}
            flat = _object(data, "flat")
            return cls(
                robot=data.get("robot"),
                robot_sha256=data.get("robot_sha256"),
                limits=limits,
                curves=curves,
                flat_speed=flat.get("speed_mps"),
                flat_energy=flat.get("energy_j_per_m"),
                provenance=data.get("provenance")
                if isinstance(data.get("provenance"), dict)
                else {},
            )
        except InputError as exc:
            raise InputError(f"{where}: {exc}") from None


def _object(data: dict, key: str) -> dict:
    value = data.get(key)
    if not isinstance(value, dict):
        raise InputError(f"field {key} must be a JSON object, got {shown(value)}")
    return value


def _limit(data: dict, name: str) -> Limit:
    what, low, high = LIMITS[name]
    raw = _object(data, "limits").get(name)
    if not isinstance(raw, dict):
        raise InputError(f"limits.{name} ({what}) is missing")
    passed = check_finite(raw.get("passed"), f"limits.{name}.passed", low, high)
    failed = check_finite(raw.get("failed"), f"limits.{name}.failed", low, high)
    if not passed > low:
        raise InputError(f"limits.{name}.passed must be > {low:g} ({what}), got {passed:g}")
    if not failed > passed:
        raise InputError(
            f"limits.{name}: failed ({failed:g}) must be greater than passed ({passed:g})"
        )
    if "value" in raw and raw["value"] != passed:
        raise InputError(
            f"limits.{name}.value ({shown(raw['value'])}) must equal passed ({passed:g})"
        )
    failure = raw.get("failure")
    if not isinstance(failure, str) or not failure.isidentifier():
        raise InputError(f"limits.{name}.failure must be a verdict name, got {shown(failure)}")
    return Limit(passed, failed, failure)


def _curve(data: dict, name: str) -> Curve:
    what, low, high = CURVES[name]
    raw = _object(data, "curves").get(name)
    if not isinstance(raw, dict):
        raise InputError(f"curves.{name} ({what}) is missing")
    arrays = {}
    for key, lo, hi in (
        ("x", low, high),
        ("time_factor", 0.0, MAX_FACTOR),
        ("energy_factor", 0.0, MAX_FACTOR),
    ):
        values = raw.get(key)
        if not isinstance(values, list) or not 2 <= len(values) <= MAX_CURVE_POINTS:
            raise InputError(
                f"curves.{name}.{key} must be a list of 2 to {MAX_CURVE_POINTS} numbers"
            )
        arrays[key] = np.array(
            [check_finite(v, f"curves.{name}.{key}[{i}]", lo, hi) for i, v in enumerate(values)]
        )
    if not len(arrays["x"]) == len(arrays["time_factor"]) == len(arrays["energy_factor"]):
        raise InputError(f"curves.{name}: x, time_factor and energy_factor differ in length")
    if not np.all(np.diff(arrays["x"]) > 0):
        raise InputError(f"curves.{name}.x must be strictly increasing")
    for key in ("time_factor", "energy_factor"):
        if not np.all(arrays[key] > 0):
            raise InputError(f"curves.{name}.{key} must be > 0 everywhere")
    return Curve(arrays["x"], arrays["time_factor"], arrays["energy_factor"])


def file_sha256(path: str | Path) -> str:
    """The SHA-256 of a file's bytes, as 64 lowercase hex digits."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def load_calibration(
    path: str | Path | None = None,
    *,
    robot: str = DEFAULT_ROBOT,
    robot_xml: str | Path | None = None,
) -> RobotCalibration:
    """Read and check a calibration file made for ``robot``.

    Parameters
    ----------
    path : path, optional
        The JSON file; :data:`DEFAULT_CALIBRATION` when None.
    robot : str
        The robot the caller drives; a calibration of another robot is refused.
    robot_xml : path, optional
        The robot's MJCF file; when given (the default robot's is checked by default), a
        calibration made from a different file is refused, so an edited robot must be
        recalibrated.

    Raises
    ------
    FormatError
        If the file is not a calibration or of another format version.
    InputError
        If it is for another robot, a limit or curve lies outside its physical range, or the
        robot's MJCF changed since it was made.
    """
    path = DEFAULT_CALIBRATION if path is None else Path(path)
    calibration = RobotCalibration.from_json(read_json(path), str(path))
    if calibration.robot != robot:
        raise InputError(f"{path}: a calibration of robot {calibration.robot!r}, not of {robot!r}")
    if robot_xml is None and robot == DEFAULT_ROBOT:
        robot_xml = ASSETS / f"{DEFAULT_ROBOT}.xml"
    if (
        robot_xml is not None
        and Path(robot_xml).is_file()
        and file_sha256(robot_xml) != calibration.robot_sha256
    ):
        raise InputError(
            f"{path}: made for another version of {Path(robot_xml).name} (its SHA-256 "
            "differs); rerun roughnav calibrate"
        )
    return calibration
