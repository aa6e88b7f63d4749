"""The CLI's bad-input contract, driven as a subprocess.

Every case must exit with status 2, print exactly one line that names the problem, show no
traceback, and leave nothing behind in the output folder.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from learch.fileio import save_npz
from learch.world.world import load_world, save_world

ENV = {**os.environ, "MUJOCO_GL": "egl"}


def roughnav(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sim.cli", *args],
        cwd=cwd,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=300,
    )


def assert_bad_input(result: subprocess.CompletedProcess, *words: str) -> None:
    assert result.returncode == 2, (result.returncode, result.stderr)
    assert "Traceback" not in result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    for word in words:
        assert word.lower() in lines[0].lower(), (word, lines[0])


def assert_only(folder: Path, names: set[str]) -> None:
    assert {p.name for p in folder.iterdir()} == names


@pytest.fixture(scope="module")
def world_file(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("worlds")
    out = folder / "w.npz"
    done = roughnav(
        "world", "generate", "--seed", "3", "--size", "48", "--out", str(out), cwd=folder
    )
    assert done.returncode == 0, done.stderr
    return out


def test_missing_file(tmp_path):
    result = roughnav("world", "show", "nope.npz", "--out", "x.png", cwd=tmp_path)
    assert_bad_input(result, "nope.npz", "does not exist")
    assert_only(tmp_path, set())


def test_truncated_npz(tmp_path, world_file):
    (tmp_path / "cut.npz").write_bytes(world_file.read_bytes()[:200])
    result = roughnav("world", "show", "cut.npz", "--out", "x.png", cwd=tmp_path)
    assert_bad_input(result, "cut.npz")
    assert_only(tmp_path, {"cut.npz"})


def test_corrupt_npz(tmp_path):
    (tmp_path / "junk.npz").write_bytes(b"this is not a zip archive at all" * 10)
    result = roughnav("world", "show", "junk.npz", "--out", "x.png", cwd=tmp_path)
    assert_bad_input(result, "junk.npz")
    assert_only(tmp_path, {"junk.npz"})


def test_wrong_format_version(tmp_path):
    save_npz(
        tmp_path / "v9.npz",
        {"elevation": np.zeros((8, 8))},
        {"format": "roughnav.world", "version": 9, "resolution": 0.5},
    )
    result = roughnav("world", "show", "v9.npz", "--out", "x.png", cwd=tmp_path)
    assert_bad_input(result, "v9.npz", "version")
    assert_only(tmp_path, {"v9.npz"})


def test_nan_in_elevation(tmp_path, world_file):
    arrays_world = load_world(world_file)
    elevation = arrays_world.elevation.copy()
    elevation[3, 4] = np.nan
    save_npz(
        tmp_path / "nan.npz",
        {"elevation": elevation},
        {"format": "roughnav.world", "version": 1, "resolution": 0.5},
    )
    result = roughnav("world", "show", "nan.npz", "--out", "x.png", cwd=tmp_path)
    assert_bad_input(result, "nan.npz", "elevation")
    assert_only(tmp_path, {"nan.npz"})


def test_unwritable_output_folder(tmp_path, world_file):
    (tmp_path / "afile").write_text("not a folder")
    result = roughnav("world", "show", str(world_file), "--out", "afile/sub/x.png", cwd=tmp_path)
    assert_bad_input(result, "afile")
    assert_only(tmp_path, {"afile"})


def test_empty_demonstration_file(tmp_path, world_file):
    (tmp_path / "empty.geojson").write_text("")
    result = roughnav(
        "simulate",
        "--world",
        str(world_file),
        "--path",
        "empty.geojson",
        "--out",
        "run",
        cwd=tmp_path,
    )
    assert_bad_input(result, "empty.geojson")
    assert_only(tmp_path, {"empty.geojson"})


def test_demonstrations_outside_the_map(tmp_path, world_file):
    world = load_world(world_file)
    x1, y1 = world.bounds[2:]
    track = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {"world_id": world.world_id},
                "geometry": {
                    "type": "LineString",
                    "coordinates": [[5.0, 5.0], [x1 + 30.0, y1 + 30.0]],
                },
            }
        ],
    }
    (tmp_path / "out.geojson").write_text(json.dumps(track))
    result = roughnav(
        "simulate",
        "--world",
        str(world_file),
        "--path",
        "out.geojson",
        "--out",
        "run",
        cwd=tmp_path,
    )
    assert_bad_input(result, "out.geojson")
    assert_only(tmp_path, {"out.geojson"})


def test_world_file_is_never_overwritten_by_a_failed_run(tmp_path, world_file):
    target = tmp_path / "w.npz"
    save_world(load_world(world_file), target)
    before = target.read_bytes()
    # --force: an existing file without it is refused before any work; with it, a run that
    # fails must still leave the file as it was.
    result = roughnav(
        "world", "generate", "--seed", "1", "--size", "-5", "--out", str(target), "--force",
        cwd=tmp_path,
    )  # fmt: skip
    assert_bad_input(result, "size")
    assert target.read_bytes() == before
    assert_only(tmp_path, {"w.npz"})


@pytest.fixture(scope="module")
def trained(tmp_path_factory, world_file):
    """A tiny hybrid model trained through the CLI on the fixture world, and its demos."""
    folder = tmp_path_factory.mktemp("model")
    demos = folder / "d.geojson"
    done = roughnav(
        "demos", "generate", "--world", str(world_file), "--n", "4", "--min-separation", "20",
        "--out", str(demos), cwd=folder,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    done = roughnav(
        "train", "--world", str(world_file), "--demos", str(demos), "--features", "hybrid",
        "--rule", "exponentiated", "--regressor", "linear", "--iterations", "2",
        "--out", str(folder / "M"), cwd=folder,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return folder / "M", demos


def test_model_for_another_feature_space(tmp_path, world_file, trained):
    model, demos = trained
    result = roughnav(
        "evaluate", "--model", str(model), "--world", str(world_file), "--demos", str(demos),
        "--features", "geometric", "--out", "E", cwd=tmp_path,
    )  # fmt: skip
    assert_bad_input(result, "hybrid", "geometric")
    assert_only(tmp_path, set())


def test_start_or_goal_inside_an_impassable_area(tmp_path, world_file, trained):
    from learch.terrain.truecost import true_cost

    model, _ = trained
    world = load_world(world_file)
    elevation = world.elevation.copy()
    elevation[:8, :8] += 30.0 * np.arange(8)[None, :]  # a cliff in the south-west cell
    world = world.replace(elevation=elevation)
    world_file = tmp_path / "cliff.npz"
    save_world(world, world_file)
    cost = true_cost(world, 4.0)
    blocked = np.argwhere(~np.isfinite(cost))
    free = np.argwhere(np.isfinite(cost))
    assert blocked[0].tolist() == [0, 0]
    (r, c), (fr, fc) = blocked[0], free[-1]
    start = f"{world.origin[0] + (c + 0.5) * 4.0},{world.origin[1] + (r + 0.5) * 4.0}"
    goal = f"{world.origin[0] + (fc + 0.5) * 4.0},{world.origin[1] + (fr + 0.5) * 4.0}"
    names = {p.name for p in tmp_path.iterdir()}
    result = roughnav(
        "plan", "--model", str(model), "--world", str(world_file), f"--start={start}",
        f"--goal={goal}", "--out", "p.geojson", cwd=tmp_path,
    )  # fmt: skip
    assert_bad_input(result, "--start", "impassable")
    assert_only(tmp_path, names)


def _calibration_file(folder: Path, change) -> Path:
    from learch.terrain.calibration import DEFAULT_CALIBRATION

    data = json.loads(DEFAULT_CALIBRATION.read_text())
    change(data)
    path = folder / "calibration.json"
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize(
    ("change", "words"),
    [
        (lambda d: d.update(robot="jackal"), ("jackal", "husky")),
        (lambda d: d.update(version=7), ("version", "7")),
        (lambda d: d["limits"]["climb_deg"].update(passed=95.0, value=95.0), ("climb_deg",)),
        (lambda d: d["limits"]["vegetation_n"].update(failed=-1.0), ("vegetation_n",)),
    ],
    ids=["other-robot", "other-version", "climb-out-of-range", "vegetation-out-of-range"],
)
def test_a_bad_calibration_is_refused_before_any_work(world_file, tmp_path, change, words):
    calibration = _calibration_file(tmp_path, change)
    out = tmp_path / "d.geojson"
    result = roughnav(
        "demos",
        "generate",
        "--world",
        str(world_file),
        "--n",
        "2",
        "--min-separation",
        "10",
        "--calibration",
        str(calibration),
        "--out",
        str(out),
        cwd=tmp_path,
    )
    assert_bad_input(result, "calibration.json", *words)
    assert not out.exists()


# --- roughnav calibrate ---------------------------------------------------------------------
@pytest.mark.parametrize("workers", ["0", "-3", "two"])
def test_calibrate_bad_workers(tmp_path, workers):
    result = roughnav("calibrate", "--out", "c.json", "--workers", workers, cwd=tmp_path)
    assert_bad_input(result, "--workers")
    assert not any(tmp_path.iterdir())


def test_calibrate_out_in_a_missing_folder(tmp_path):
    result = roughnav("calibrate", "--out", "nope/c.json", cwd=tmp_path)
    assert_bad_input(result, "nope")
    assert not any(tmp_path.iterdir())


def test_calibrate_refuses_an_existing_file_without_force(tmp_path):
    (tmp_path / "c.json").write_text("{}")
    result = roughnav("calibrate", "--out", "c.json", cwd=tmp_path)
    assert_bad_input(result, "c.json", "--force")
    assert (tmp_path / "c.json").read_text() == "{}"


def test_calibrate_figure_must_be_png(tmp_path):
    result = roughnav("calibrate", "--out", "c.json", "--figure", "f.jpg", cwd=tmp_path)
    assert_bad_input(result, "--figure", ".png")
