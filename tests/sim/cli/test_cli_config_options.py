"""The options generated from config fields: angles in degrees at the CLI, radians inside."""

import math
import subprocess
import sys

import pytest

from sim.cli import build_parser
from sim.cli._options import config_from_args
from sim.configs import DriveConfig

BASE = ["simulate", "--world", "w.npz", "--path", "p.geojson", "--out", "OUT"]


def _drive_config(*args: str) -> DriveConfig:
    return config_from_args(build_parser().parse_args([*BASE, *args]), DriveConfig)


def test_an_optional_angle_is_read_in_degrees_or_as_none():
    assert _drive_config().local.traction_angle == pytest.approx(math.radians(35.0))
    assert _drive_config("--local-traction-angle", "30").local.traction_angle == pytest.approx(
        math.radians(30.0)
    )
    assert _drive_config("--local-traction-angle", "none").local.traction_angle is None
    assert _drive_config("--local-max-slope", "25").local.max_slope == pytest.approx(
        math.radians(25.0)
    )


def test_angle_help_names_degrees_as_its_own_word():
    cmd = [sys.executable, "-m", "sim.cli", "simulate", "--help"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=True)
    flat = " ".join(done.stdout.split())
    assert "is an obstacle, degrees (default: 30 deg)" in flat
    assert "traction is used up, degrees; None keeps" in flat and "(default: 35 deg)" in flat
    assert "obstacledegrees" not in flat


def test_an_angle_out_of_range_exits_2_with_one_line(tmp_path):
    cmd = [sys.executable, "-m", "sim.cli", *BASE, "--local-traction-angle", "95"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "traction_angle" in lines[0] and "95 degrees" in lines[0]
    assert list(tmp_path.iterdir()) == []
