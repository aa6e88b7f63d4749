import cv2
import matplotlib.cbook
import numpy as np
import pytest

from learch.errors import FormatError, InputError
from learch.names import FEATURE_SPACES
from learch.terrain.annotate import annotate
from learch.terrain.cells import blocks
from learch.terrain.features import compute_features
from learch.world.dem import import_heightmap, read_heightmap, read_source, resample
from learch.world.world import load_world, save_world

JACKSBORO = matplotlib.cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False)


def test_jacksboro_is_projected_to_utm_as_a_geographic_geotiff(tmp_path):
    import rasterio
    from pyproj import Transformer
    from rasterio.transform import Affine

    raw = np.load(JACKSBORO)
    source = read_source(JACKSBORO)
    assert source.projected and source.crs == "EPSG:32616"  # 84.25 W, 36.6 N
    dx, dy = source.spacing  # 3 arc-seconds at the centre, in metres
    assert 74.0 < dx < 75.0 and 92.0 < dy < 93.0
    assert source.values.shape == (333, 389)  # the rectangle inside the projected footprint
    # The same samples as an EPSG:4326 GeoTIFF, its transform from the bounds: the same world.
    west, north = float(raw["xmin"]), max(float(raw["ymin"]), float(raw["ymax"]))
    transform = Affine(float(raw["dx"]), 0.0, west, 0.0, -float(raw["dy"]), north)
    z = raw["elevation"]
    profile = {"driver": "GTiff", "height": z.shape[0], "width": z.shape[1], "count": 1}
    with rasterio.open(
        tmp_path / "j.tif", "w", dtype="int16", crs="EPSG:4326", transform=transform, **profile
    ) as ds:
        ds.write(z[None])
    tif = read_source(tmp_path / "j.tif")
    assert (tif.crs, tif.spacing, tif.origin) == (source.crs, source.spacing, source.origin)
    np.testing.assert_array_equal(tif.values, source.values)
    # The world's south-west corner lies inside the file's bounds, near their south-west one.
    lon, lat = Transformer.from_crs(source.crs, "EPSG:4326", always_xy=True).transform(
        *source.origin
    )
    assert float(raw["xmin"]) < lon < float(raw["xmin"]) + 0.02
    assert float(raw["ymax"]) < lat < float(raw["ymax"]) + 0.02  # its ymin/ymax are swapped
    w = import_heightmap(JACKSBORO, resolution=100.0, crop_to=400.0)
    assert (w.shape, w.crs, w.origin) == ((308, 288), source.crs, source.origin)


def test_a_geographic_npz_needs_consistent_bounds(tmp_path):
    z = np.zeros((10, 12))
    np.savez(tmp_path / "g.npz", elevation=z, dx=0.001, dy=0.001, xmin=-99.0, xmax=-98.988,
             ymin=35.0, ymax=35.01)  # fmt: skip
    assert read_source(tmp_path / "g.npz").crs == "EPSG:32614"
    np.savez(tmp_path / "bad.npz", elevation=z, dx=0.001, dy=0.001, xmin=-99.0, xmax=-98.9,
             ymin=35.0, ymax=35.01)  # fmt: skip
    with pytest.raises(FormatError, match=r"bad\.npz: field xmin/xmax: the bounds span"):
        read_source(tmp_path / "bad.npz")
    with pytest.raises(InputError, match="drop --pixel-size"):
        read_source(tmp_path / "g.npz", pixel_size=90.0)
    nan = z.copy()
    nan[3, 4] = np.nan
    np.savez(tmp_path / "nan.npz", elevation=nan, dx=0.001, dy=0.001, xmin=-99.0,
             xmax=-98.988, ymin=35.0, ymax=35.01)  # fmt: skip
    with pytest.raises(InputError, match="1 NaN"):
        read_source(tmp_path / "nan.npz")
    assert np.all(read_source(tmp_path / "nan.npz", nodata="fill").values == 0.0)


def test_a_geographic_npz_without_the_geo_extra_is_refused(tmp_path, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_rasterio(name, *args, **kwargs):
        if name.split(".")[0] in ("rasterio", "pyproj"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_rasterio)
    with pytest.raises(InputError, match=r"needs the geo extra: pip install 'roughnav\[geo\]'"):
        read_source(JACKSBORO)


def test_jacksboro_import_gives_finite_features_and_numpy_gradient_slopes():
    w = import_heightmap(JACKSBORO, resolution=100.0, crop_to=300.0)
    assert w.shape == (306, 288) and w.world_id == "jacksboro_fault_dem"
    assert w.elevation.min() > 230 and w.elevation.max() < 1080
    a = annotate(w, cell_size=300.0, slope_scale="cell")  # 3 x 3 samples per cell
    robot = annotate(w, cell_size=300.0, slope_scale="robot")
    for space in FEATURE_SPACES:
        assert np.all(np.isfinite(compute_features(a, space)))
        assert np.all(np.isfinite(compute_features(robot, space)))
    # On a 3 x 3 block, the least-squares plane's gradient is the mean over the block of
    # numpy's central differences through the middle column (x) and middle row (y).
    gy, gx = np.gradient(w.elevation, w.resolution)
    gx_mid = blocks(gx, 3)[..., [1, 4, 7]].mean(axis=-1)
    gy_mid = blocks(gy, 3)[..., [3, 4, 5]].mean(axis=-1)
    np.testing.assert_allclose(a.slope, np.arctan(np.hypot(gx_mid, gy_mid)), rtol=1e-9, atol=1e-12)
    # At the robot's scale: the steepest of the block's central-difference slopes.
    np.testing.assert_array_equal(robot.slope, blocks(np.arctan(np.hypot(gx, gy)), 3).max(-1))
    assert 3.0 < np.degrees(a.slope).mean() < 25.0


def test_resampling_at_the_true_scale_keeps_the_hillside_slopes():
    raw, (dx, dy) = read_heightmap(JACKSBORO)
    gy, gx = np.gradient(raw, dy, dx)
    native = np.degrees(np.arctan(np.hypot(gx, gy))).mean()
    for res, tolerance in ((50.0, 0.05), (100.0, 0.1)):
        w = import_heightmap(JACKSBORO, resolution=res)
        gy, gx = np.gradient(w.elevation, res)
        mean = np.degrees(np.arctan(np.hypot(gx, gy))).mean()
        assert mean == pytest.approx(native, rel=tolerance)
    # Coarser grids smooth the short slopes away: lower, never steeper.
    w = import_heightmap(JACKSBORO, resolution=400.0)
    gy, gx = np.gradient(w.elevation, 400.0)
    assert np.degrees(np.arctan(np.hypot(gx, gy))).mean() < 0.8 * native


@pytest.mark.parametrize("suffix", [".png", ".tif"])
def test_16_bit_heightmap_round_trip(tmp_path, suffix):
    rng = np.random.default_rng(0)
    image = rng.integers(0, 65535, size=(12, 20), dtype=np.uint16)
    path = tmp_path / f"h{suffix}"
    assert cv2.imwrite(str(path), image)
    with pytest.raises(InputError, match="carries no scale"):  # an image: never guessed
        import_heightmap(path, resolution=0.5, vertical_scale=0.01)
    w = import_heightmap(
        path, resolution=0.5, pixel_size=0.5, vertical_scale=0.01, origin=(10.0, -4.0)
    )
    assert w.origin == (10.0, -4.0) and w.shape == (12, 20) and w.world_id == "h"
    np.testing.assert_allclose(w.elevation, image[::-1] * 0.01)
    save_world(w, tmp_path / "w.npz")
    np.testing.assert_array_equal(load_world(tmp_path / "w.npz").elevation, w.elevation)


def test_declared_pixel_size_scales_slopes(tmp_path):
    ramp = (np.arange(16, dtype=np.uint16)[None, :] * 100).repeat(16, axis=0)
    path = tmp_path / "ramp.png"
    cv2.imwrite(str(path), ramp)
    # 100 units per pixel eastwards, 1 cm per unit: 1 m per pixel.
    slopes = {}
    for pixel in (0.5, 1.0, 2.0):
        w = import_heightmap(path, resolution=pixel, pixel_size=pixel, vertical_scale=0.01)
        slopes[pixel] = np.tan(annotate(w, cell_size=4 * pixel).slope)
        np.testing.assert_allclose(slopes[pixel], 1.0 / pixel, rtol=1e-12)
    # tan(theta') = (s / s') tan(theta)
    np.testing.assert_allclose(slopes[0.5] / slopes[2.0], 2.0 / 0.5, rtol=1e-12)
    # Resampling a plane to another resolution keeps its slope (away from the edges).
    fine = import_heightmap(path, resolution=0.25, pixel_size=1.0, vertical_scale=0.01)
    gx = np.gradient(fine.elevation, 0.25, axis=1)[:, 4:-4]
    np.testing.assert_allclose(gx, 1.0, rtol=1e-9)


def test_resample_downsampling_averages():
    z = np.arange(8.0)[None, :].repeat(8, axis=0)
    coarse = resample(z, (0.5, 0.5), 1.0)
    assert coarse.shape == (4, 4)
    np.testing.assert_allclose(coarse[0, 1:3], [2.5, 4.5])


def test_bad_heightmaps(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        import_heightmap(tmp_path / "missing.npz")
    (tmp_path / "text.npz").write_text("not a zip")
    with pytest.raises(FormatError, match=r"text\.npz"):
        import_heightmap(tmp_path / "text.npz")
    np.savez(tmp_path / "nokey.npz", data=np.zeros((4, 4)))
    with pytest.raises(FormatError, match="field elevation"):
        import_heightmap(tmp_path / "nokey.npz", pixel_size=1.0)
    bad = np.zeros((4, 4))
    bad[1, 2] = np.nan
    np.savez(tmp_path / "nan.npz", elevation=bad, dx=1.0)
    with pytest.raises(InputError, match=r"nan\.npz: field elevation: 1 NaN"):
        import_heightmap(tmp_path / "nan.npz")
    np.savez(tmp_path / "nospacing.npz", elevation=np.zeros((4, 4)))
    with pytest.raises(InputError, match="pixel_size"):
        import_heightmap(tmp_path / "nospacing.npz")
    cv2.imwrite(str(tmp_path / "rgb.png"), np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(FormatError, match="channel"):
        import_heightmap(tmp_path / "rgb.png")
    (tmp_path / "h.txt").write_text("1 2")
    with pytest.raises(FormatError, match="not a heightmap"):
        import_heightmap(tmp_path / "h.txt")
    with pytest.raises(InputError, match="vertical_scale"):
        import_heightmap(JACKSBORO, resolution=100.0, vertical_scale=-1.0)
    with pytest.raises(InputError, match="resolution"):
        import_heightmap(JACKSBORO, resolution=0.5)  # 58 000 x 61 600 samples
    with pytest.raises(InputError, match="crop_to"):
        import_heightmap(JACKSBORO, resolution=100.0, crop_to=150.0)


def test_a_world_file_imports_as_itself(tmp_path):
    from learch.world.generate import generate_world

    w = generate_world(1, size_m=20.0)
    save_world(w, tmp_path / "w.npz")
    back = import_heightmap(tmp_path / "w.npz", resolution=0.5)
    np.testing.assert_array_equal(back.elevation, w.elevation)  # spacing from the metadata
    coarse = import_heightmap(tmp_path / "w.npz", resolution=1.0)
    assert coarse.shape == (20, 20)


@pytest.mark.parametrize(
    ("shape", "spacing", "resolution"),
    [((37, 53), (1.0, 1.0), 0.5), ((40, 30), (0.7, 1.3), 2.0), ((5, 4), (1.0, 1.0), 1.0)],
)
def test_resample_is_scipy_bilinear_at_the_sample_centres(shape, spacing, resolution):
    from scipy import ndimage

    z = np.random.default_rng(3).random(shape)
    out = resample(z, spacing, resolution)
    dx, dy = spacing
    box = tuple(2 * int(resolution / (2 * d)) + 1 for d in (dy, dx))
    source = ndimage.uniform_filter(z, size=box, mode="nearest")
    fr = (np.arange(out.shape[0]) + 0.5) * resolution / dy - 0.5
    fc = (np.arange(out.shape[1]) + 0.5) * resolution / dx - 0.5
    grid = np.meshgrid(fr, fc, indexing="ij")
    expected = ndimage.map_coordinates(source, grid, order=1, mode="nearest")
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    ("spacing", "resolution", "cells"),
    [
        ((1.0, 1.0), 0.5, (3, 5, 17, 11)),
        ((0.7, 1.3), 2.0, (1, 2, 8, 6)),
        ((3.0, 3.0), 0.5, (0, 0, 9, 7)),
    ],
)
def test_a_window_is_the_same_piece_of_the_whole_resampled_map(spacing, resolution, cells):
    z = np.random.default_rng(4).random((40, 30))
    whole = resample(z, spacing, resolution)
    c0, r0, c1, r1 = cells
    window = (c0 * resolution, r0 * resolution, c1 * resolution, r1 * resolution)
    piece = resample(z, spacing, resolution, window)
    np.testing.assert_allclose(piece, whole[r0:r1, c0:c1], rtol=0, atol=1e-12)


def test_import_a_window_in_world_coordinates(tmp_path):
    # A plane z = x + 10 y on 1 m samples, origin (100, 200): its bilinear samples are exact.
    x = np.arange(20) + 0.5
    y = (np.arange(10) + 0.5)[::-1]  # raster order: row 0 north
    np.savez(tmp_path / "p.npz", elevation=x[None, :] + 10 * y[:, None], dx=1.0)
    w = import_heightmap(
        tmp_path / "p.npz", resolution=0.5, origin=(100.0, 200.0), window=(104, 202, 106, 203)
    )
    assert w.origin == (104.0, 202.0) and w.shape == (2, 4)
    np.testing.assert_allclose(w.elevation[0], [26.75, 27.25, 27.75, 28.25])
    np.testing.assert_allclose(w.elevation[:, 0], [26.75, 31.75])
    for bad, words in (
        ((99, 202, 106, 203), "not inside the map x \\[100, 120\\], y \\[200, 210\\]"),
        ((104, 202, 121, 203), "not inside the map"),
        ((106, 202, 104, 203), "is empty"),
        ((104, 202, 104, 203), "is empty"),
        ((104, 202, 106), "four finite numbers"),
        ((104, 202, 106, float("nan")), "four finite numbers"),
    ):
        with pytest.raises(InputError, match=rf"p\.npz: window.*{words}"):
            import_heightmap(tmp_path / "p.npz", origin=(100.0, 200.0), window=bad)
    # A window of a large DEM imports quickly at a fine resolution.
    j = import_heightmap(JACKSBORO, resolution=0.5, window=(752000, 4066000, 752100, 4066050))
    assert (j.shape, j.origin, j.crs) == ((100, 200), (752000.0, 4066000.0), "EPSG:32616")
