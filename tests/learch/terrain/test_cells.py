import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import cga
from learch.errors import InputError
from learch.terrain.cells import (
    GRASS_HEIGHT,
    blocks,
    cap_sphere_radius,
    cell_grid,
    cell_stats,
    surface_layers,
)
from learch.world.generate import generate_world
from learch.world.world import World


def _plane_world(a: float, b: float, c: float = 3.0, n: int = 16, res: float = 0.5, **kw):
    xs = (np.arange(n) + 0.5) * res
    x, y = np.meshgrid(xs, xs)
    return World(elevation=a * x + b * y + c, resolution=res, **kw)


@settings(max_examples=30, deadline=None)
@given(
    a=st.floats(-3.0, 3.0, allow_nan=False),
    b=st.floats(-3.0, 3.0, allow_nan=False),
    c=st.floats(-100.0, 100.0, allow_nan=False),
)
def test_tilted_plane_has_its_slope_and_normal_in_every_cell(a, b, c):
    s = cell_stats(_plane_world(a, b, c), cell_size=2.0)
    np.testing.assert_allclose(s.slope, np.arctan(np.hypot(a, b)), atol=1e-12)
    expected = np.array([-a, -b, 1.0]) / np.sqrt(a * a + b * b + 1.0)
    np.testing.assert_allclose(s.plane_normal, np.broadcast_to(expected, (4, 4, 3)), atol=1e-12)
    np.testing.assert_allclose(s.roughness, 0.0, atol=1e-9)
    np.testing.assert_allclose(s.plane_d, 0.0, atol=1e-12)
    np.testing.assert_allclose(s.slope_max, np.arctan(np.hypot(a, b)), atol=1e-12)


def test_plane_fit_equals_cga_fit_plane_on_planar_cells():
    w = _plane_world(0.4, -0.7)
    s = cell_stats(w, cell_size=2.0)
    k = 4
    off = (np.arange(k) + 0.5) * 0.5 - 1.0
    v, u = (q.ravel() for q in np.meshgrid(off, off, indexing="ij"))
    z = blocks(w.elevation, k) - s.center_z[..., None]
    points = np.stack(np.broadcast_arrays(u, v, z), axis=-1)  # (R, C, 16, 3) local frame
    normal, d = cga.plane_params(cga.fit_plane(points))
    np.testing.assert_allclose(normal, s.plane_normal, atol=1e-12)
    np.testing.assert_allclose(d, s.plane_d, atol=1e-12)


def test_orthogonal_fit_is_cga_fit_plane_and_turns_vertical_across_a_ravine():
    w = _plane_world(0.4, -0.7)
    a, b = cell_stats(w, 2.0), cell_stats(w, 2.0, plane_fit="orthogonal")
    np.testing.assert_allclose(b.plane_normal, a.plane_normal, atol=1e-12)
    np.testing.assert_allclose(b.roughness, 0.0, atol=1e-9)
    # A V-shaped cell, walls of slope 3 (72 deg) either side of a north-south axis.
    xs = (np.arange(8) + 0.5) * 0.5
    x, _ = np.meshgrid(xs, xs)
    v_world = World(elevation=3.0 * np.abs(x - 2.0))
    vertical = cell_stats(v_world, 4.0)
    orthogonal = cell_stats(v_world, 4.0, plane_fit="orthogonal")
    assert vertical.slope[0, 0] == pytest.approx(0.0, abs=1e-12)  # the mean gradient is 0
    assert np.degrees(orthogonal.slope[0, 0]) == pytest.approx(90.0, abs=1e-6)
    with pytest.raises(InputError, match="plane_fit"):
        cell_stats(v_world, 4.0, plane_fit="pca")


def test_cell_grid_and_its_errors():
    w = World(elevation=np.zeros((16, 24)), resolution=0.5)
    assert cell_grid(w, 0.5) == (1, 16, 24)
    assert cell_grid(w, 4.0) == (8, 2, 3)
    for bad, match in [
        (3.0, "does not divide"),
        (0.25, "smaller than the world resolution"),
        (0.75, "whole multiple"),
        (-4.0, "cell_size"),
        (float("nan"), "cell_size"),
    ]:
        with pytest.raises(InputError, match=match):
            cell_stats(w, bad)


def test_blocks_are_the_cells_in_row_major_order():
    a = np.arange(16).reshape(4, 4)
    b = blocks(a, 2)
    assert b.shape == (2, 2, 4)
    assert b[0, 1].tolist() == [2, 3, 6, 7] and b[1, 0].tolist() == [8, 9, 12, 13]


def _cap(d, r, h):
    rho = (r * r + h * h) / (2 * h)
    return np.sqrt(rho * rho - d * d) - (rho - h)


def test_single_rock_cover_and_profile_hand_checked():
    # One 4 m cell of 8 x 8 samples; a rock of radius 1 m, height 0.5 m at its centre.
    w = World(
        elevation=np.zeros((8, 8)),
        rock_xy=[[2.0, 2.0]],
        rock_radius=[1.0],
        rock_height=[0.5],
        rock_seed=[1],
    )
    s = cell_stats(w, 4.0)
    # Sample centres within 1 m of (2, 2): 3 per quadrant, 12 of 64.
    assert s.rock_cover[0, 0] == pytest.approx(12 / 64)
    assert s.rock_count[0, 0] == 1
    # The nearest sample, 0.354 m from the centre, is at the top of the rock.
    assert s.rock_height_max[0, 0] == pytest.approx(0.5)
    layers = surface_layers(w)
    assert layers.rock_height[4, 5] == pytest.approx(_cap(np.hypot(0.25, 0.75), 1.0, 0.5))
    assert layers.rock_id.max() == 0 and np.count_nonzero(layers.rock_id == 0) == 12


def test_rubble_sphere_of_a_rock_hand_checked():
    # A rock centred on sample (4, 4) at (2.25, 2.25): local offset (0.25, 0.25), ground z = 7.
    w = World(
        elevation=np.full((8, 8), 7.0),
        rock_xy=[[2.25, 2.25]],
        rock_radius=[1.0],
        rock_height=[0.5],
        rock_seed=[1],
    )
    s = cell_stats(w, 4.0)
    # Samples at 0, 0.5 (x4) and 0.707 m (x4) carry rock; those at 1 m are on its rim (0 high).
    assert s.rock_cover[0, 0] == pytest.approx(9 / 64)
    column = 0.5 + 4 * _cap(0.5, 1.0, 0.5) + 4 * _cap(np.sqrt(0.5), 1.0, 0.5)
    volume = column * 0.25
    assert s.rubble_radius[0, 0] == pytest.approx((3 * volume / (4 * np.pi)) ** (1 / 3))
    np.testing.assert_allclose(s.rubble_center[0, 0], [0.25, 0.25, 0.25], atol=1e-12)
    assert s.center_z[0, 0] == 7.0


def test_tiny_rock_still_marks_its_sample():
    w = World(
        elevation=np.zeros((8, 8)),
        rock_xy=[[0.9, 3.1]],
        rock_radius=[0.1],
        rock_height=[0.1],
        rock_seed=[1],
    )
    s = cell_stats(w, 4.0)
    assert s.rock_height_max[0, 0] == pytest.approx(0.1) and s.rock_cover[0, 0] == 1 / 64


def test_single_plant_hand_checked():
    w = World(
        elevation=np.full((8, 8), 7.0),
        plant_xy=[[2.0, 2.0]],
        plant_radius=[1.0],
        plant_height=[2.0],
        plant_density=[0.5],
    )
    s = cell_stats(w, 4.0)
    assert s.veg_density[0, 0] == pytest.approx(12 * 0.5 / 64)
    assert s.veg_height[0, 0] == pytest.approx(2.0)
    volume = 12 * 0.5 * 2.0 * 0.25
    assert s.veg_radius[0, 0] == pytest.approx((3 * volume / (4 * np.pi)) ** (1 / 3))
    np.testing.assert_allclose(s.veg_center[0, 0], [0.0, 0.0, 1.0], atol=1e-12)


def test_grass_and_canopy_combine_as_independent_layers():
    w = World(
        elevation=np.zeros((8, 8)),
        grass=np.full((8, 8), 0.5),
        plant_xy=[[2.0, 2.0]],
        plant_radius=[1.0],
        plant_height=[3.0],
        plant_density=[0.5],
    )
    layers = surface_layers(w)
    assert layers.veg_density[4, 4] == pytest.approx(0.75)
    assert layers.veg_density[0, 0] == pytest.approx(0.5)
    assert layers.veg_height[4, 4] == 3.0 and layers.veg_height[0, 0] == GRASS_HEIGHT
    s = cell_stats(w, 4.0)
    assert s.veg_density[0, 0] == pytest.approx((12 * 0.75 + 52 * 0.5) / 64)


def test_translation_leaves_the_statistics_unchanged():
    w = generate_world(4, size_m=40.0, kind="mixed")
    shift = np.array([123.25, -56.5])
    moved = w.replace(
        elevation=w.elevation + 42.0,
        origin=tuple(np.add(w.origin, shift)),
        rock_xy=w.rock_xy + shift,
        plant_xy=w.plant_xy + shift,
    )
    a, b = cell_stats(w), cell_stats(moved)
    for name in ("slope", "plane_normal", "rock_height_max", "veg_density", "veg_center"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), atol=1e-9, err_msg=name)
    np.testing.assert_allclose(a.rubble_center, b.rubble_center, atol=1e-9)
    np.testing.assert_allclose(b.center_z - a.center_z, 42.0, atol=1e-9)


def test_cap_sphere_radius():
    assert cap_sphere_radius(np.array(1.0), np.array(1.0)) == 1.0  # a hemisphere
    assert cap_sphere_radius(np.array(0.3), np.array(0.1)) == pytest.approx(0.5)
