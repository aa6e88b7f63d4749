"""``roughnav world import`` of GeoTIFFs, driven as a subprocess."""

import json
import subprocess
import sys
import warnings

import numpy as np
import pytest
import rasterio
from rasterio.errors import NotGeoreferencedWarning
from rasterio.transform import Affine

from learch.world.world import load_world, save_world

NORTH_UP = Affine(1.0, 0.0, 500000.0, 0.0, -1.0, 4000000.0)  # 1 m pixels, EPSG:32614


def _cli(*argv, cwd) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "sim.cli", "world", *map(str, argv)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=cwd)


def _tif(path, bands, crs="EPSG:32614", transform=NORTH_UP, nodata=None):
    bands = np.asarray(bands)
    bands = bands[None] if bands.ndim == 2 else bands
    profile = {"driver": "GTiff", "count": bands.shape[0], "dtype": bands.dtype.name}
    profile.update(height=bands.shape[1], width=bands.shape[2])
    if crs is not None:
        profile.update(crs=crs, transform=transform)
    if nodata is not None:
        profile["nodata"] = nodata
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotGeoreferencedWarning)
        with rasterio.open(path, "w", **profile) as ds:
            ds.write(bands)
    return path


def _ramp(rows=40, cols=50) -> np.ndarray:
    x = np.arange(cols) + 0.5
    return (np.tan(np.radians(10.0)) * np.broadcast_to(x, (rows, cols))).astype(np.float32)


def test_import_a_geotiff_with_its_crs_and_an_aerial_image_then_show(tmp_path):
    dem = _tif(tmp_path / "ramp.tif", _ramp())
    rgb = np.full((3, 80, 100), 120, np.uint8)
    aerial = _tif(tmp_path / "photo.tif", rgb, transform=Affine(0.5, 0, 500000, 0, -0.5, 4000000))
    out = tmp_path / "w.npz"
    done = _cli("import", dem, "--resolution", "1", "--aerial", aerial, "--out", out, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""  # no codec warnings about the GeoTIFF tags
    assert "crs EPSG:32614, south-west corner (500000, 3999960)" in done.stdout
    assert "aerial image 100 x 80" in done.stdout
    world = load_world(out)
    assert world.crs == "EPSG:32614" and world.origin == (500000.0, 3999960.0)
    assert world.aerial.shape == (80, 100, 3) and np.all(world.aerial == 120)
    png = tmp_path / "w.png"
    done = _cli("show", out, "--cell-size", "5", "--out", png, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    bare = tmp_path / "bare.npz"
    save_world(world.replace(aerial=None), bare)
    done = _cli("show", bare, "--cell-size", "5", "--out", tmp_path / "bare.png", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert png.read_bytes() != (tmp_path / "bare.png").read_bytes()  # the stored image drawn
    filled = tmp_path / "filled.npz"
    holes = _ramp()
    holes[3, 4] = -1.0
    dem = _tif(tmp_path / "holes.tif", holes, nodata=-1.0)
    done = _cli(
        "import", dem, "--nodata", "fill", "--resolution", "1", "--out", filled, cwd=tmp_path
    )
    assert done.returncode == 0, done.stderr
    assert load_world(filled).elevation.min() > 0


def _rotated(tmp_path):
    return _tif(tmp_path / "r.tif", _ramp(), transform=Affine(1.0, 0.3, 5e5, 0.3, -1.0, 4e6))


def _nodata(tmp_path):
    z = _ramp()
    z[:2, :3] = -9999.0
    return _tif(tmp_path / "n.tif", z, nodata=-9999.0)


def _plain(tmp_path):
    return _tif(tmp_path / "p.tif", _ramp(), crs=None)


def _bands(tmp_path):
    return _tif(tmp_path / "b.tif", np.zeros((3, 8, 8), np.uint8))


def _other_crs_aerial(tmp_path):
    _tif(tmp_path / "a.tif", np.zeros((3, 40, 50), np.uint8), crs="EPSG:32615")
    return _tif(tmp_path / "d.tif", _ramp())


@pytest.mark.parametrize(
    ("make", "extra", "words"),
    [
        (_plain, (), ("p.tif", "--pixel-size")),
        (_rotated, (), ("r.tif", "rotated or sheared")),
        (_nodata, (), ("n.tif", "6 nodata pixels", "--nodata fill")),
        (_bands, (), ("b.tif", "one band, got 3")),
        (_other_crs_aerial, ("--aerial", "a.tif"), ("a.tif", "EPSG:32615")),
    ],
    ids=["no-crs-no-pixel-size", "rotated", "nodata", "multi-band", "aerial-other-crs"],
)
def test_bad_geotiffs_exit_2_with_one_line_and_no_file(tmp_path, make, extra, words):
    path = make(tmp_path)
    out = tmp_path / "w.npz"
    done = _cli("import", path, *extra, "--resolution", "1", "--out", out, cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in done.stderr, done.stderr
    for word in words:
        assert word in lines[0], lines[0]
    assert not out.exists() and not list(tmp_path.glob("*.npz*"))


def test_demonstrations_of_a_georeferenced_world_carry_its_crs(tmp_path):
    world = tmp_path / "w.npz"
    done = _cli(
        "import",
        _tif(tmp_path / "r.tif", _ramp()),
        "--resolution",
        "1",
        "--out",
        world,
        cwd=tmp_path,
    )
    assert done.returncode == 0, done.stderr
    demos = tmp_path / "d.geojson"
    args = ["--n", "2", "--cell-size", "5", "--min-separation", "20", "--noise", "none"]
    cmd = [sys.executable, "-m", "sim.cli", "demos", "generate", "--world", world, *args]
    done = subprocess.run(
        [*map(str, cmd), "--out", str(demos)], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    data = json.loads(demos.read_text())
    assert data["crs"]["properties"]["name"] == "urn:ogc:def:crs:EPSG::32614"
    xy = np.array(data["features"][0]["geometry"]["coordinates"])
    assert np.all(xy[:, 0] > 500000) and np.all(xy[:, 1] > 3999960)  # in the CRS's metres
    other = tmp_path / "o.npz"
    tif = _tif(tmp_path / "o.tif", _ramp(), crs="EPSG:32615")
    assert _cli("import", tif, "--resolution", "1", "--out", other, cwd=tmp_path).returncode == 0
    cmd = [sys.executable, "-m", "sim.cli", "demos", "generate", "--world", world, "--world", other]
    done = subprocess.run(
        [*map(str, cmd), *args, "--out", str(tmp_path / "both.geojson")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 2 and "different CRSs" in done.stderr, done.stderr
    assert not (tmp_path / "both.geojson").exists()
