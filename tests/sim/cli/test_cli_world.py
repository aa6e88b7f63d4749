import subprocess
import sys

import cv2
import matplotlib.cbook
import numpy as np
import pytest

from learch.fileio import load_npz, save_npz
from learch.world.world import World, load_world, save_world
from sim.cli import main

JACKSBORO = matplotlib.cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False)


def _cli(*argv: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "sim.cli", "world", *map(str, argv)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def _run(*argv) -> int:
    """The CLI in-process (the same ``main`` as the console script)."""
    return main(["world", *map(str, argv)])


def test_generate_then_show(tmp_path):
    out = tmp_path / "w.npz"
    done = _cli("generate", "--seed", "3", "--size", "64", "--kind", "mixed", "--out", out)
    assert done.returncode == 0, done.stderr
    assert "mixed-3" in done.stdout
    world = load_world(out)
    assert world.world_id == "mixed-3" and world.shape == (128, 128)
    again = tmp_path / "again.npz"
    assert _run("generate", "--seed", "3", "--size", "64", "--out", again) == 0
    np.testing.assert_array_equal(load_world(again).elevation, world.elevation)

    png = tmp_path / "w.png"
    done = _cli("show", out, "--out", png)
    assert done.returncode == 0, done.stderr
    image = cv2.imread(str(png))
    assert image is not None and image.shape[1] > 2.5 * image.shape[0]  # four panels side by side
    cell = tmp_path / "cell.png"
    assert _run("show", out, "--slope-scale", "cell", "--out", cell) == 0
    assert cv2.imread(str(cell)).shape == image.shape
    assert cell.read_bytes() != png.read_bytes()  # the slope panel differs


def test_import_dem_and_image(tmp_path):
    out = tmp_path / "j.npz"
    done = _cli("import", JACKSBORO, "--resolution", "100", "--crop-to", "400", "--out", out)
    assert done.returncode == 0, done.stderr
    world = load_world(out)
    assert world.shape == (308, 288) and world.crs == "EPSG:32616"  # projected to UTM
    assert "crs EPSG:32616" in done.stdout
    assert _run("show", out, "--cell-size", "400", "--out", tmp_path / "j.png") == 0

    heights = (np.arange(16, dtype=np.uint16)[None, :] * 50).repeat(8, axis=0)
    cv2.imwrite(str(tmp_path / "h.png"), heights)
    args = ["--resolution", "0.5", "--vertical-scale", "0.01", "--origin", "10,20"]
    # an image carries no scale: refused without --pixel-size, never guessed
    assert _run("import", tmp_path / "h.png", *args, "--out", tmp_path / "h.npz") == 2
    assert not (tmp_path / "h.npz").exists()
    args += ["--pixel-size", "0.5"]
    assert _run("import", tmp_path / "h.png", *args, "--out", tmp_path / "h.npz") == 0
    world = load_world(tmp_path / "h.npz")
    assert world.origin == (10.0, 20.0) and world.shape == (8, 16)
    np.testing.assert_allclose(world.elevation, heights[::-1] * 0.01)
    args = ["--pixel-size", "1.0", "--resolution", "1.0", "--out", tmp_path / "h1.npz"]
    assert _run("import", tmp_path / "h.png", *args) == 0
    assert load_world(tmp_path / "h1.npz").size_m == (16.0, 8.0)


def test_import_a_window(tmp_path):
    out = tmp_path / "piece.npz"
    window = "752000,4066000,752300,4066200"
    done = _cli("import", JACKSBORO, "--resolution", "0.5", f"--window={window}", "--out", out)
    assert done.returncode == 0, done.stderr
    world = load_world(out)
    assert world.shape == (400, 600) and world.origin == (752000.0, 4066000.0)
    assert world.crs == "EPSG:32616"
    for bad, words in (
        ("0,0,300,300", "is not inside the map x [731831.7504, 760850.8107]"),
        ("752300,4066000,752000,4066200", "is empty"),
        ("752000,4066000,752300", "--window must be XMIN,YMIN,XMAX,YMAX in metres"),
        ("a,b,c,d", "--window must be XMIN,YMIN,XMAX,YMAX"),
    ):
        done = _cli("import", JACKSBORO, f"--window={bad}", "--out", tmp_path / "bad.npz")
        assert done.returncode == 2 and words in done.stderr, done.stderr
        assert len(done.stderr.strip().splitlines()) == 1 and not (tmp_path / "bad.npz").exists()


def _world_file(tmp_path, name: str, **changes) -> str:
    base = World(
        elevation=np.zeros((16, 16)),
        rock_xy=[[2.0, 2.0]],
        rock_radius=[0.5],
        rock_height=[0.4],
        rock_seed=[1],
        plant_xy=[[5.0, 5.0]],
        plant_radius=[1.0],
        plant_height=[1.0],
        plant_density=[0.5],
    )
    path = tmp_path / "good.npz"
    save_world(base, path)
    arrays, meta = load_npz(path)
    for key, value in changes.items():
        if key in ("version", "format"):
            meta[key] = value
        else:
            arrays[key] = np.asarray(value)
    target = tmp_path / name
    save_npz(target, arrays, meta)
    return str(target)


@pytest.mark.parametrize(
    ("name", "changes", "field"),
    [
        ("shape.npz", {"grass": np.zeros((4, 4))}, "grass"),
        ("nan.npz", {"elevation": np.full((16, 16), np.nan)}, "elevation"),
        ("neg.npz", {"rock_radius": [-0.5]}, "rock_radius"),
        ("dens.npz", {"plant_density": [1.5]}, "plant_density"),
        ("ver.npz", {"version": 99}, "version"),
    ],
)
def test_show_rejects_bad_world_files(tmp_path, capsys, name, changes, field):
    # In-process, through the same entry point as the console script.
    path = _world_file(tmp_path, name, **changes)
    png = tmp_path / "out.png"
    assert _run("show", path, "--out", png) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and name in lines[0] and field in lines[0], lines
    assert not png.exists()


def test_bad_input_subprocess_smoke(tmp_path):
    path = _world_file(tmp_path, "nan.npz", elevation=np.full((16, 16), np.nan))
    done = _cli("show", path, "--out", tmp_path / "out.png")
    assert done.returncode == 2 and "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "nan.npz" in lines[0] and "elevation" in lines[0]
    assert not (tmp_path / "out.png").exists()


def test_bad_files_and_cell_sizes(tmp_path, capsys):
    good = _world_file(tmp_path, "w.npz")
    (tmp_path / "text.npz").write_text("not an npz")
    png = tmp_path / "out.png"
    cases = [
        (["show", tmp_path / "missing.npz", "--out", png], ["missing.npz", "does not exist"]),
        (["show", tmp_path / "text.npz", "--out", png], ["text.npz", "not a readable .npz"]),
        (["show", good, "--cell-size", "3", "--out", png], ["w.npz", "cell_size", "divide"]),
        (["show", good, "--cell-size", "0.25", "--out", png], ["w.npz", "cell_size", "smaller"]),
        (
            ["show", good, "--slope-scale", "plane", "--out", png],
            ["--slope-scale", "'robot', 'cell'"],
        ),
        (["import", tmp_path / "text.npz", "--out", tmp_path / "i.npz"], ["text.npz"]),
        (["import", tmp_path / "nope.png", "--out", tmp_path / "i.npz"], ["does not exist"]),
        (["generate", "--seed", "1", "--size", "-5", "--out", tmp_path / "g.npz"], ["size_m"]),
    ]
    for argv, words in cases:
        assert _run(*argv) == 2, argv
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and all(w in lines[0] for w in words), (argv, lines)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["good.npz", "text.npz", "w.npz"]
