"""Annotations from point clouds: planes, a rock, a canopy, sparse cells and refusals."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import cga
from learch.errors import InputError
from learch.terrain.annotate import Annotations, annotate, load_annotations, save_annotations
from learch.terrain.features import compute_features
from learch.terrain.pointcloud import PointCloud
from learch.terrain.sensed import (
    LABEL_RUBBLE,
    LABEL_VEGETATION,
    SensedConfig,
    _opening,
    annotate_cloud,
    fit_groups,
)
from learch.world.world import World

RNG = np.random.default_rng(0)


def _grid(world, density, z_of, noise=0.0, keep=None):
    """Nadir returns on a jittered grid of ``density`` per m^2, height ``z_of(x, y)``."""
    xmin, ymin, xmax, ymax = world.bounds
    step = 1 / np.sqrt(density)
    x, y = np.meshgrid(
        np.arange(xmin + step / 2, xmax, step), np.arange(ymin + step / 2, ymax, step)
    )
    x, y = x.ravel(), y.ravel()
    if keep is not None:
        x, y = x[keep(x, y)], y[keep(x, y)]
    return np.column_stack([x, y, z_of(x, y) + noise * RNG.standard_normal(x.size)])


def test_tilted_plane_gives_its_normal_and_slope():
    world = World(elevation=np.zeros((16, 16)), resolution=0.5, origin=(10.0, 20.0))
    g = np.tan(np.radians(20.0))
    xyz = _grid(world, 20, lambda x, y: 3.0 + g * (y - 20.0), noise=0.01)
    ann, report = annotate_cloud(PointCloud(xyz), world, 4.0, slope_scale="cell")
    assert isinstance(ann, Annotations) and ann.shape == (2, 2)
    assert not report.sparse.any()
    np.testing.assert_allclose(np.degrees(ann.slope), 20.0, atol=0.5)
    want = np.array([0.0, -np.sin(np.radians(20)), np.cos(np.radians(20))])
    np.testing.assert_allclose(ann.plane_normal, np.broadcast_to(want, (2, 2, 3)), atol=0.01)
    assert np.all(ann.rubble == 0) and np.all(ann.vegetation == 0)
    np.testing.assert_allclose(ann.plane_d, 0.0, atol=0.02)


def test_flat_ground_matches_the_truth_coding_of_a_flat_world():
    world = World(elevation=np.zeros((16, 16)), resolution=0.5)
    xyz = _grid(world, 20, lambda x, y: 0 * x)
    ann, _ = annotate_cloud(PointCloud(xyz), world, 4.0)
    truth = annotate(world, 4.0)
    for space in ("hybrid", "geometric", "geometric5"):
        np.testing.assert_allclose(
            compute_features(ann, space), compute_features(truth, space), atol=1e-6
        )


def _rock_cloud(world, centre, base, top, density=40):
    """A spherical-cap rock (base radius ``base``, height ``top``) on level ground at z = 0."""
    rho = (base**2 + top**2) / (2 * top)

    def z(x, y):
        r2 = (x - centre[0]) ** 2 + (y - centre[1]) ** 2
        cap = np.sqrt(np.maximum(rho**2 - r2, 0.0)) - (rho - top)
        return np.maximum(cap, 0.0)

    return _grid(world, density, z, noise=0.01), rho


def test_a_rock_is_rubble_with_its_mass_sphere():
    world = World(elevation=np.zeros((16, 16)), resolution=0.5)
    xyz, rho = _rock_cloud(world, (2.0, 2.0), 1.0, 0.8)
    ann, report = annotate_cloud(PointCloud(xyz), world, 4.0)
    assert ann.rubble.tolist() == [[1.0, 0.0], [0.0, 0.0]]
    on_rock = xyz[:, 2] > 0.2
    assert np.all(report.label[on_rock] == LABEL_RUBBLE)
    # the cap's volume pi h^2 (3 rho - h) / 3, as a sphere
    volume = np.pi * 0.8**2 * (3 * rho - 0.8) / 3
    assert ann.rubble_radius[0, 0] == pytest.approx(np.cbrt(3 * volume / (4 * np.pi)), rel=0.2)
    np.testing.assert_allclose(ann.rubble_center[0, 0], [0.0, 0.0, 0.4], atol=0.1)
    assert ann.vegetation[0, 0] < 0.05


def _caps(centres, base, top):
    """Heights of spherical-cap rocks (base radius ``base``, height ``top``) on level ground."""
    rho = (base**2 + top**2) / (2 * top)

    def z(x, y):
        out = np.zeros_like(x)
        for cx, cy in centres:
            r2 = (x - cx) ** 2 + (y - cy) ** 2
            out = np.maximum(out, np.sqrt(np.maximum(rho**2 - r2, 0.0)) - (rho - top))
        return out

    return z


def test_a_pile_of_touching_rocks_wider_than_one_rock_is_rubble():
    world = World(elevation=np.zeros((24, 24)), resolution=0.5)
    pile = [(4.2, 4.2), (5.8, 4.2), (4.2, 5.8), (5.8, 5.8)]  # one cluster of about 11 m^2
    xyz = _grid(world, 40, _caps(pile, 1.0, 0.9), noise=0.01)
    ann, report = annotate_cloud(PointCloud(xyz), world, 4.0)
    assert np.all(report.label[xyz[:, 2] > 0.2] == LABEL_RUBBLE)
    assert ann.rubble.tolist() == [[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 0.0]]


def test_a_low_wide_dome_is_not_rubble_unless_the_aspect_test_is_off():
    world = World(elevation=np.zeros((24, 24)), resolution=0.5)
    xyz = _grid(world, 40, _caps([(6.0, 6.0)], 2.0, 0.45), noise=0.01)  # 0.45 m over 4 m
    on_dome = xyz[:, 2] > 0.2
    ann, report = annotate_cloud(PointCloud(xyz), world, 4.0)
    assert np.all(report.label[on_dome] == LABEL_VEGETATION) and np.all(ann.rubble == 0)
    # the same closed surface passes every other test of a rock
    _, report = annotate_cloud(
        PointCloud(xyz), world, 4.0, config=SensedConfig(min_rock_aspect=0.1)
    )
    assert np.all(report.label[on_dome] == LABEL_RUBBLE)


def test_a_porous_canopy_is_vegetation_not_rubble():
    world = World(elevation=np.zeros((16, 16)), resolution=0.5)
    ground = _grid(world, 40, lambda x, y: 0 * x)
    near = np.hypot(ground[:, 0] - 6.0, ground[:, 1] - 6.0) < 1.5
    stops = near & (RNG.random(len(ground)) < 0.5)
    canopy = ground[stops].copy()
    canopy[:, 2] = RNG.uniform(0.8, 2.2, stops.sum())  # returns through the canopy's depth
    xyz = np.vstack([ground[~stops], canopy])
    ann, report = annotate_cloud(PointCloud(xyz), world, 4.0)
    assert np.all(ann.rubble == 0)
    assert np.all(report.label[len(ground) - stops.sum() :] == LABEL_VEGETATION)
    assert ann.vegetation[1, 1] > 0.05 and ann.veg_radius[1, 1] > 0.3
    assert ann.vegetation[0, 0] == 0


def test_pixels_no_ray_reached_leave_the_vegetation_density_as_it_was():
    """A mast sees a canopy's front, not the ground behind it: unseen pixels are unknown, so
    a cell's foliage is measured over the pixels that hold a return, not diluted by the rest."""
    world = World(elevation=np.zeros((16, 16)), resolution=0.5)
    ground = _grid(world, 40, lambda x, y: 0 * x)
    near = np.hypot(ground[:, 0] - 6.0, ground[:, 1] - 6.0) < 1.5
    stops = near & (RNG.random(len(ground)) < 0.5)
    canopy = ground[stops].copy()
    canopy[:, 2] = RNG.uniform(0.8, 2.2, stops.sum())
    xyz = np.vstack([ground[~stops], canopy])
    full, _ = annotate_cloud(PointCloud(xyz), world, 4.0)
    # every other 0.5 m pixel of the canopy's cell in a checkerboard: no return there at all
    col, row = (xyz[:, 0] // 0.5).astype(int), (xyz[:, 1] // 0.5).astype(int)
    in_cell = (xyz[:, 0] >= 4) & (xyz[:, 0] < 8) & (xyz[:, 1] >= 4) & (xyz[:, 1] < 8)
    hidden = in_cell & ((row + col) % 2 == 0)
    half, _ = annotate_cloud(PointCloud(xyz[~hidden]), world, 4.0)
    assert full.vegetation[1, 1] > 0.05
    assert half.vegetation[1, 1] == pytest.approx(full.vegetation[1, 1], rel=0.25)
    assert half.veg_radius[1, 1] == pytest.approx(full.veg_radius[1, 1], rel=0.25)


def test_sparse_cells_are_marked_and_take_a_neighbours_plane():
    world = World(elevation=np.zeros((16, 16)), resolution=0.5)
    g = np.tan(np.radians(10.0))
    xyz = _grid(world, 20, lambda x, y: g * x, keep=lambda x, y: ~((x > 4) & (y > 4)))
    ann, report = annotate_cloud(PointCloud(xyz), world, 4.0, slope_scale="cell")
    assert report.sparse.tolist() == [[False, False], [False, True]]
    assert report.points[1, 1] == 0
    np.testing.assert_allclose(np.degrees(ann.slope), 10.0, atol=0.5)
    assert ann.rubble[1, 1] == 0 and ann.vegetation[1, 1] == 0


def test_sensed_annotations_round_trip_through_the_annotations_file(tmp_path):
    world = World(elevation=np.zeros((16, 16)), resolution=0.5, world_id="site")
    xyz, _ = _rock_cloud(world, (6.0, 2.0), 0.8, 0.6)
    ann, _ = annotate_cloud(PointCloud(xyz), world, 4.0)
    save_annotations(ann, tmp_path / "a.npz")
    back = load_annotations(tmp_path / "a.npz")
    assert back.world_id == "site" and back.slope_scale == ann.slope_scale
    np.testing.assert_array_equal(back.rubble_radius, ann.rubble_radius)


def test_refusals_name_the_problem():
    world = World(elevation=np.zeros((16, 16)), resolution=0.5, crs="EPSG:32614")
    xyz = _grid(world, 20, lambda x, y: 0 * x)
    with pytest.raises(InputError, match=r"none of its \d+ points lies over the map"):
        annotate_cloud(PointCloud(xyz + np.array([100.0, 0.0, 0.0])), world, where="c.las")
    with pytest.raises(InputError, match="fewer than"):
        annotate_cloud(PointCloud(xyz[:3]), world)
    with pytest.raises(InputError, match="no cell holds"):
        annotate_cloud(PointCloud(xyz[::100]), world)
    with pytest.raises(InputError, match="not the world's"):
        annotate_cloud(PointCloud(xyz, crs="EPSG:32714"), world)
    with pytest.raises(InputError, match="does not divide"):
        annotate_cloud(PointCloud(xyz, crs="EPSG:32614"), world, cell_size=3.0)


@settings(max_examples=25, deadline=None)
@given(
    sizes=st.lists(st.integers(0, 40), min_size=1, max_size=6),
    seed=st.integers(0, 2**31 - 1),
)
def test_fit_groups_equals_one_fit_per_group(sizes, seed):
    rng = np.random.default_rng(seed)
    group = rng.permutation(np.repeat(np.arange(len(sizes)), sizes))
    points = rng.normal(size=(len(group), 3))
    got = fit_groups(points, group, len(sizes), cga.fit_sphere, 4)
    for g, k in enumerate(sizes):
        if k >= 4:
            want = cga.fit_sphere(points[group == g])
            np.testing.assert_allclose(got[g], want, atol=1e-9)
        else:
            assert not got[g].any()


@settings(max_examples=25, deadline=None)
@given(
    gx=st.floats(-1.5, 1.5),
    gy=st.floats(-1.5, 1.5),
    size=st.sampled_from([1, 3, 5, 9]),
)
def test_the_ground_opening_keeps_a_plane_up_to_the_edges(gx, gy, size):
    rows, cols = np.mgrid[0:12, 0:15].astype(float)
    plane = 2.0 + gx * cols + gy * rows
    np.testing.assert_allclose(_opening(plane, size), plane, atol=1e-9)
