"""``roughnav navigate`` as a subprocess: a small world end to end, and the refusals (exit 2,
one line, nothing written)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from learch.learning.costmodel import CostModel
from learch.learning.regressors import LinearRegressor
from learch.terrain.features import Normalizer
from learch.world.generate import generate_world
from learch.world.world import save_world
from sim.configs import NavConfig


def _run(folder, *args):
    cmd = [sys.executable, "-m", "sim.cli", "navigate", *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=folder)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("navigate")
    save_world(generate_world(4, size_m=48.0, kind="mixed"), folder / "w.npz")
    lin = LinearRegressor(3)
    lin.weight[:] = [1.0, 1.0, 1.0]
    CostModel("hybrid", Normalizer((0.0,) * 3, (1.0,) * 3), "paper", 1.0, [1.0], [lin], 4.0).save(
        folder / "M"
    )
    return folder


BASE = ("--world", "w.npz", "--model", "M", "--start", "6,6", "--goal", "40,38")


def test_navigate_writes_the_run_folder(folder):
    done = _run(folder, *BASE, "--scan-period", "2", "--range", "20", "--record", "--out", "RUN")
    assert done.returncode == 0, done.stderr
    run = folder / "RUN"
    summary = json.loads((run / "navigate.json").read_text())
    nav, full = summary["navigation"], summary["full_map"]
    assert nav["verdict"] == "reached" and full["verdict"] == "reached"
    assert summary["distance_ratio"] == pytest.approx(nav["distance_m"] / full["distance_m"])
    assert nav["replans"] >= 1 and 0 < nav["seen"] <= 1
    assert summary["config"]["sensor_range_m"] == 20.0
    assert summary["config"]["free_space"] == "carve"
    assert summary["config"]["lethal_slope_deg"] == NavConfig().lethal_slope
    with np.load(run / "history.npz") as h:
        assert len(h["t"]) == len(h["known"]) == len(h["route_start"])
        assert np.all(h["known"][1:] >= h["known"][:-1])
    for name in ("trace.npz", "full_map_trace.npz", "run.rrd"):
        assert (run / name).stat().st_size > 0
    assert "navigation: reached" in done.stdout


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--start=-5,6",), "--start -5,6 lies outside the map"),
        (("--goal", "40,480"), "--goal 40,480 lies outside the map"),
        (("--range", "0"), "--range must be a finite number > 0"),
        (("--replan-period", "0.01"), "faster than the control rate"),
        (("--scan-period", "nan"), "--scan-period must be a finite number > 0"),
        (("--free-space", "fill"), "argument --free-space: invalid choice: 'fill'"),
        (("--lethal-slope", "95"), "--lethal-slope must be degrees in (0, 90) or none, got 95"),
        (("--lethal-slope", "steep"), "argument --lethal-slope: expected degrees or none"),
    ],
)
def test_refusals_exit_2_with_one_line_and_write_nothing(folder, args, message):
    before = sorted(p.name for p in folder.iterdir())
    done = _run(folder, *BASE, *args, "--out", "BAD")
    assert done.returncode == 2
    assert message in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert sorted(p.name for p in folder.iterdir()) == before
