"""``roughnav scan`` and ``world annotate --cloud`` as subprocesses: a small world end to end,
and the refusals (exit 2, one line, nothing written)."""

import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("laspy")

from learch.demonstrations.tracks import Demo, save_geojson
from learch.terrain.annotate import load_annotations
from learch.terrain.pointcloud import PointCloud, load_las, save_las
from learch.world.world import World, save_world


def _run(folder, *args):
    cmd = [sys.executable, "-m", "sim.cli", *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=180, cwd=folder)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("scan")
    world = World(
        np.zeros((32, 32)),
        resolution=0.5,
        rock_xy=np.array([[6.0, 6.0]]),
        rock_radius=np.array([1.0]),
        rock_height=np.array([0.8]),
        rock_seed=np.array([2]),
        world_id="small",
    )
    save_world(world, folder / "w.npz")
    save_geojson([Demo("small", np.array([[2.0, 2.0], [12.0, 12.0]]))], folder / "p.geojson")
    save_las(PointCloud(np.array([[100.0, 100.0, 0.0]] * 20)), folder / "away.las")
    save_las(PointCloud(np.array([[1.0, 1.0, 0.0]] * 5)), folder / "few.las")
    return folder


def test_survey_then_annotate_from_the_cloud(folder, tmp_path):
    done = _run(folder, "scan", "--world", "w.npz", "--survey", "--out", tmp_path / "c.las")
    assert done.returncode == 0, done.stderr
    cloud = load_las(tmp_path / "c.las")
    assert len(cloud) == pytest.approx(20 * 16 * 16, rel=0.15)
    out = tmp_path / "a.npz"
    done = _run(folder, "world", "annotate", "w.npz", "--cloud", tmp_path / "c.las", "--out", out)
    assert done.returncode == 0, done.stderr
    assert "1 with rubble" in done.stdout and "0 sparse" in done.stdout
    ann = load_annotations(out)
    assert np.argwhere(ann.rubble).tolist() == [[1, 1]]  # the rock at (6, 6) m


def test_scan_along_a_path(folder, tmp_path):
    out = tmp_path / "m.las"
    done = _run(folder, "scan", "--world", "w.npz", "--along", "p.geojson", "--out", out)
    assert done.returncode == 0, done.stderr
    assert len(load_las(out)) > 1000


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("scan", "--world", "w.npz", "--survey", "--density", "0"), "density must be > 0"),
        (("scan", "--world", "w.npz", "--survey", "--dropout", "1"), "dropout must lie in"),
        (("world", "annotate", "w.npz", "--cloud", "away.las"), "lies over the map"),
        (("world", "annotate", "w.npz", "--cloud", "few.las"), "fewer than"),
        (("world", "annotate", "w.npz", "--cloud", "none.las"), "none.las: no such file"),
    ],
)
def test_refusals_exit_2_with_one_line_and_write_nothing(folder, args, message):
    done = _run(folder, *args, "--out", "out.file")
    assert done.returncode == 2
    assert message in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert not (folder / "out.file").exists()
