import cv2
import numpy as np
import pytest

from learch.errors import InputError
from learch.world.aerial import hillshade, render_aerial, save_png
from learch.world.generate import generate_world
from learch.world.world import World


def _scene() -> World:
    """Flat 20 x 20 m ground with one rock at (5, 15) and one dense tall shrub at (15, 5)."""
    return World(
        elevation=np.zeros((40, 40)),
        rock_xy=[[5.0, 15.0]],
        rock_radius=[1.0],
        rock_height=[0.6],
        rock_seed=[1],
        plant_xy=[[15.0, 5.0]],
        plant_radius=[2.0],
        plant_height=[3.0],
        plant_density=[1.0],
    )


def test_shape_dtype_scale_and_orientation():
    w = _scene()
    img = render_aerial(w)
    assert img.shape == (40, 40, 3) and img.dtype == np.uint8
    assert render_aerial(w, pixels_per_sample=2).shape == (80, 80, 3)
    np.testing.assert_array_equal(render_aerial(w, north_up=False), img[::-1])
    np.testing.assert_array_equal(render_aerial(w), img)  # deterministic


def test_rocks_are_grey_vegetation_green_ground_soil():
    img = render_aerial(_scene(), north_up=False).astype(int)  # row 0 south: img[row, col]
    rock = img[30, 10]  # (x, y) = (5.25, 15.25)
    shrub = img[10, 30]  # (15.25, 5.25)
    soil = img[30, 30]
    assert np.ptp(rock) < 20, rock  # grey: R, G, B alike
    assert shrub[1] > shrub[0] + 20 and shrub[1] > shrub[2] + 20, shrub  # green
    assert soil[0] > soil[1] > soil[2], soil  # soil tones
    assert not np.array_equal(rock, soil)


def test_shaded_relief_lit_from_the_north_west():
    xs = (np.arange(40) + 0.5) * 0.5
    x, y = np.meshgrid(xs, xs)
    facing_nw = World(elevation=0.5 * (x - y))  # rises to the south-east: faces the light
    facing_se = World(elevation=0.5 * (y - x))
    assert render_aerial(facing_nw).mean() > render_aerial(facing_se).mean() + 30
    flat = hillshade(np.zeros((5, 5)), 0.5)
    assert flat.min() == flat.max() == pytest.approx(np.sin(np.radians(45.0)))


def test_generated_world_renders_and_saves(tmp_path):
    w = generate_world(2, size_m=40.0, kind="mixed")
    img = render_aerial(w)
    assert img.shape == (80, 80, 3) and 20 < img.mean() < 235
    save_png(tmp_path / "a.png", img)
    back = cv2.imread(str(tmp_path / "a.png"), cv2.IMREAD_COLOR)[..., ::-1]
    np.testing.assert_array_equal(back, img)


def test_bad_arguments(tmp_path):
    with pytest.raises(InputError, match="pixels_per_sample"):
        render_aerial(_scene(), pixels_per_sample=0)
    with pytest.raises(InputError, match="image"):
        save_png(tmp_path / "x.png", np.zeros((4, 4, 3)))
    assert not (tmp_path / "x.png").exists()
