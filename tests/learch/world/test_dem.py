import cv2
import matplotlib.cbook
import numpy as np
import pytest

from learch.errors import FormatError, InputError
from learch.names import FEATURE_SPACES
from learch.terrain.annotate import annotate
from learch.terrain.cells import blocks
from learch.terrain.features import compute_features
from learch.world.dem import EARTH_RADIUS, import_heightmap, read_heightmap, resample
from learch.world.world import load_world, save_world

JACKSBORO = matplotlib.cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False)


def test_jacksboro_spacing_is_converted_from_degrees():
    raw = np.load(JACKSBORO)
    elevation, (dx, dy) = read_heightmap(JACKSBORO)
    assert elevation.shape == raw["elevation"].shape == (344, 403)
    deg = EARTH_RADIUS * np.pi / 180
    lat = (float(raw["ymin"]) + float(raw["ymax"])) / 2
    assert dy == pytest.approx(float(raw["dy"]) * deg)  # 3 arc-seconds, about 92.7 m
    assert dx == pytest.approx(float(raw["dx"]) * deg * np.cos(np.radians(lat)))
    assert 92.0 < dy < 93.5 and 74.0 < dx < 75.0
    # Raster order (row 0 north) becomes the project's (row 0 south).
    np.testing.assert_array_equal(elevation, raw["elevation"][::-1].astype(float))


def test_jacksboro_import_gives_finite_features_and_numpy_gradient_slopes():
    w = import_heightmap(JACKSBORO, resolution=100.0, crop_to=300.0)
    assert w.shape == (318, 297) and w.world_id == "jacksboro_fault_dem"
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
        import_heightmap(JACKSBORO, resolution=0.5)  # 60 000 x 64 000 samples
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
