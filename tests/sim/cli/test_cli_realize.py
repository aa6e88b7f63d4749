"""``roughnav world annotate`` and ``world realize`` as a subprocess: round trips and refusals."""

import json
import subprocess
import sys

import cv2
import matplotlib.cbook
import mujoco
import numpy as np
import pytest

from learch.fileio import save_npz
from learch.terrain.annotate import annotate, load_annotations
from learch.world.world import World, load_world, save_world

JACKSBORO = matplotlib.cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False)


def _cli(*argv) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "sim.cli", *map(str, argv)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def _refused(done: subprocess.CompletedProcess, *words: str) -> None:
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    for word in words:
        assert word in lines[0], lines[0]


@pytest.fixture
def bare(tmp_path):
    # 32 x 24 m at 0.5 m, a gentle slope: 8 x 6 cells of 4 m
    y = (np.arange(48) + 0.5) * 0.5
    path = tmp_path / "bare.npz"
    save_world(World(elevation=np.repeat(0.1 * y[:, None], 64, axis=1), world_id="b"), path)
    return path


def _polygon(ring, **props):
    return {
        "type": "Feature",
        "properties": props,
        "geometry": {"type": "Polygon", "coordinates": [ring]},
    }


def test_annotate_then_realize_gives_the_annotations_back(tmp_path):
    world = tmp_path / "w.npz"
    assert _cli("world", "generate", "--seed", "4", "--size", "48", "--out", world).returncode == 0
    ann = tmp_path / "a.npz"
    done = _cli("world", "annotate", world, "--out", ann)
    assert done.returncode == 0, done.stderr
    truth = load_annotations(ann)
    assert (
        truth.shape == (12, 12) and truth.slope_scale == "robot" and "12 x 12 cells" in done.stdout
    )
    # the world's own rocks and plants are replaced by realised ones
    out = tmp_path / "r.npz"
    done = _cli(
        "world", "realize", "--world", world, "--annotations", ann, "--seed", "1", "--out", out
    )
    assert done.returncode == 0, done.stderr
    again = annotate(load_world(out), truth.cell_size)
    np.testing.assert_array_equal(again.rubble, truth.rubble)
    assert np.abs(again.vegetation - truth.vegetation).max() <= 0.05
    np.testing.assert_array_equal(again.slope, truth.slope)
    # the cell size comes from the annotations file
    coarse = tmp_path / "a8.npz"
    assert _cli("world", "annotate", world, "--cell-size", "8", "--out", coarse).returncode == 0
    out8 = tmp_path / "r8.npz"
    done = _cli(
        "world", "realize", "--world", world, "--annotations", coarse, "--seed", "1", "--out", out8
    )
    assert done.returncode == 0, done.stderr
    np.testing.assert_array_equal(
        annotate(load_world(out8), 8.0).rubble, load_annotations(coarse).rubble
    )


def test_painted_layers_and_polygons_realise_and_drive(tmp_path, bare):
    veg = np.zeros((6, 8), np.uint8)
    veg[:, 4:] = 153  # the east half 0.6
    rubble = np.zeros((12, 16), np.uint8)  # twice the cell grid
    rubble[:2, :4] = 255  # north-up: the top rows are the northern cell row
    cv2.imwrite(str(tmp_path / "veg.png"), veg)
    cv2.imwrite(str(tmp_path / "rub.png"), rubble)
    out = tmp_path / "painted.npz"
    done = _cli(
        "world", "realize", "--world", bare, "--layer", f"vegetation={tmp_path / 'veg.png'}",
        "--layer", f"rubble={tmp_path / 'rub.png'}", "--seed", "3", "--out", out,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    coded = annotate(load_world(out), 4.0)
    want = np.zeros((6, 8))
    want[5, :2] = 1
    np.testing.assert_array_equal(coded.rubble, want)
    np.testing.assert_allclose(coded.vegetation[:, 4:], 0.6, atol=1e-9)
    assert not coded.vegetation[:, :4].any()

    doc = {
        "type": "FeatureCollection",
        "features": [
            _polygon([[0, 0], [32, 0], [32, 8], [0, 8], [0, 0]], vegetation=0.5, plant_height=2.0),
            _polygon(
                [[20, 12], [28, 12], [28, 20], [20, 20], [20, 12]], rubble=True, rock_size=1.0
            ),
        ],
    }
    (tmp_path / "a.geojson").write_text(json.dumps(doc))
    out = tmp_path / "poly.npz"
    done = _cli(
        "world", "realize", "--world", bare, "--annotations", tmp_path / "a.geojson",
        "--seed", "3", "--out", out,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    realised = load_world(out)
    coded = annotate(realised, 4.0)
    want = np.zeros((6, 8))
    want[3:5, 5:7] = 1
    np.testing.assert_array_equal(coded.rubble, want)
    np.testing.assert_allclose(coded.vegetation[:2], 0.5, atol=1e-9)
    assert not coded.vegetation[2:].any() and len(realised.plant_xy) == 16

    # the physics drives a realised world: along the southern vegetated strip, past the rubble
    features = [
        {
            "type": "Feature",
            "properties": {},
            "geometry": {"type": "LineString", "coordinates": [[3.0, 4.0], [14.0, 4.0]]},
        }
    ]
    (tmp_path / "p.geojson").write_text(
        json.dumps({"type": "FeatureCollection", "features": features})
    )
    run = tmp_path / "run"
    done = _cli("simulate", "--world", out, "--path", tmp_path / "p.geojson", "--out", run)
    assert done.returncode == 0, done.stderr
    record = json.loads((run / "rollouts" / "000.json").read_text())
    assert record["verdict"] == "reached", record
    model = mujoco.MjModel.from_xml_path(str(run / "scene" / "scene.xml"))
    rocks = [
        model.geom(i).name for i in range(model.ngeom) if model.geom(i).name.startswith("rock")
    ]
    assert len(rocks) == len(realised.rock_xy) > 0


def test_refusals_are_one_line_and_leave_no_file(tmp_path, bare):
    out = tmp_path / "out.npz"
    base = ["world", "realize", "--world", bare, "--seed", "0", "--out", out]
    cv2.imwrite(str(tmp_path / "odd.png"), np.zeros((7, 9), np.uint8))
    _refused(
        _cli(*base, "--layer", f"rubble={tmp_path / 'odd.png'}"), "9 x 7 pixels", "8 x 6 cells"
    )
    _refused(_cli(*base, "--layer", f"slope={tmp_path / 'odd.png'}"), "'slope' is not one of")
    _refused(_cli(*base, "--layer", "rubble"), "CODE=FILE")

    doc = {
        "type": "FeatureCollection",
        "features": [_polygon([[0, 0], [4, 0], [4, 4], [0, 4], [0, 0]])],
    }
    doc["features"].append(_polygon([[0, 0], [4, 0], [4, 4], [0, 4]], rubble=1))
    (tmp_path / "open.geojson").write_text(json.dumps(doc))
    _refused(_cli(*base, "--annotations", tmp_path / "open.geojson"), "feature 1", "does not close")

    doc = {
        "type": "FeatureCollection",
        "features": [_polygon([[0, 0], [8, 0], [8, 8], [0, 8], [0, 0]], rubble=1, rock_size=5.0)],
    }
    (tmp_path / "big.geojson").write_text(json.dumps(doc))
    _refused(_cli(*base, "--annotations", tmp_path / "big.geojson"), "rock_size 5 m", "4 m cell")
    _refused(
        _cli(*base, "--annotations", tmp_path / "big.geojson", "--rock-size", "0"), "rock_size"
    )

    save_npz(
        tmp_path / "grid.npz", {"vegetation": np.zeros((5, 8)), "rubble": np.zeros((5, 8))}, {}
    )
    _refused(_cli(*base, "--annotations", tmp_path / "grid.npz"), "5 x 8 cells", "6 x 8")
    _refused(
        _cli(*base, "--annotations", tmp_path / "grid.npz", "--cell-size", "3"), "does not divide"
    )
    (tmp_path / "a.csv").write_text("x\n")
    _refused(_cli(*base, "--annotations", tmp_path / "a.csv"), ".csv")
    _refused(_cli(*base, "--annotations", tmp_path / "none.npz"), "does not exist")
    _refused(_cli("world", "annotate", bare, "--cell-size", "3", "--out", out), "does not divide")
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir() if p.suffix == ".npz") == [
        "bare.npz",
        "grid.npz",
    ]
