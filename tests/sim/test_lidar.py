"""Simulated LiDAR on tiny scenes: flat ground, one rock, one plant; the config's checks."""

import math

import numpy as np
import pytest

import cga
from learch.errors import InputError
from learch.terrain.pointcloud import HIT_GROUND, HIT_PLANT, HIT_ROCK
from learch.world.world import World
from sim.lidar import LidarConfig, along, stations, survey

EXACT = LidarConfig(range_noise=0.0, density=16.0)


def test_flat_survey_hits_ground_at_its_height_with_the_density():
    world = World(elevation=np.full((40, 40), 2.0), resolution=0.5, origin=(100.0, 50.0))
    cloud = survey(world, EXACT)
    assert np.all(cloud.hit == HIT_GROUND)
    np.testing.assert_allclose(cloud.xyz[:, 2], 2.0, atol=1e-6)
    xmin, ymin, xmax, ymax = world.bounds
    assert cloud.xyz[:, 0].min() >= xmin and cloud.xyz[:, 0].max() <= xmax
    assert cloud.xyz[:, 1].min() >= ymin and cloud.xyz[:, 1].max() <= ymax
    # the inset of the height field (half a sample) loses a thin rim of the map
    assert len(cloud) / ((xmax - xmin) * (ymax - ymin)) == pytest.approx(16.0, rel=0.1)


def test_flat_mast_scan_returns_ground_below_the_mast():
    world = World(elevation=np.full((60, 60), -1.0), resolution=0.5)
    cfg = LidarConfig(range_noise=0.0, elevation_max=math.radians(-5.0), channels=4)
    cloud = along(world, np.array([[10.0, 15.0]]), cfg)
    assert len(cloud) > 0 and np.all(cloud.hit == HIT_GROUND)
    np.testing.assert_allclose(cloud.xyz[:, 2], -1.0, atol=1e-6)
    # the nearest ring: 1 m mast, beam at -25 degrees
    near = 1.0 / math.tan(math.radians(25.0))
    d = np.hypot(cloud.xyz[:, 0] - 10.0, cloud.xyz[:, 1] - 15.0).min()
    assert d == pytest.approx(near, abs=0.05)


def test_noise_and_dropout_follow_the_config():
    world = World(elevation=np.zeros((40, 40)), resolution=0.5)
    noisy = survey(world, LidarConfig(range_noise=0.05, dropout=0.5, seed=3))
    full = survey(world, LidarConfig(range_noise=0.0))
    assert len(noisy) / len(full) == pytest.approx(0.5, abs=0.05)
    assert np.std(noisy.xyz[:, 2]) == pytest.approx(0.05, rel=0.15)
    again = survey(world, LidarConfig(range_noise=0.05, dropout=0.5, seed=3))
    np.testing.assert_array_equal(noisy.xyz, again.xyz)


def _rock_world():
    return World(
        elevation=np.zeros((24, 24)),
        resolution=0.5,
        rock_xy=np.array([[6.0, 6.0]]),
        rock_radius=np.array([1.0]),
        rock_height=np.array([0.8]),
        rock_seed=np.array([5]),
    )


def test_rock_returns_fit_a_sphere_close_to_its_cap():
    cloud = survey(_rock_world(), LidarConfig(range_noise=0.0, density=100.0))
    rock = cloud.xyz[cloud.hit == HIT_ROCK]
    assert len(rock) > 100
    assert rock[:, 2].max() == pytest.approx(0.8, abs=0.05)
    centre, radius = cga.sphere_params(cga.fit_sphere(rock))
    cap = (1.0**2 + 0.8**2) / (2 * 0.8)  # the sphere of a cap of base radius 1, height 0.8
    assert radius == pytest.approx(cap, rel=0.25)
    np.testing.assert_allclose(centre[:2], [6.0, 6.0], atol=0.15)
    assert centre[2] == pytest.approx(0.8 - cap, abs=0.25)


def test_canopy_stops_its_density_of_rays_inside_its_volume():
    world = World(
        elevation=np.zeros((24, 24)),
        resolution=0.5,
        plant_xy=np.array([[6.0, 6.0]]),
        plant_radius=np.array([2.0]),
        plant_height=np.array([3.0]),
        plant_density=np.array([0.4]),
    )
    cloud = survey(world, LidarConfig(range_noise=0.0, density=100.0, seed=1))
    plant = cloud.xyz[cloud.hit == HIT_PLANT]
    # the canopy: an ellipsoid of semi-axes (2, 2, 1.5) centred 1.5 m up
    q = (plant - [6.0, 6.0, 1.5]) / [2.0, 2.0, 1.5]
    inside = np.einsum("ij,ij->i", q, q) <= 1.0 + 1e-6
    stem = np.hypot(plant[:, 0] - 6.0, plant[:, 1] - 6.0) <= 0.2
    assert np.all(inside | stem)
    # returns inside the volume, not only on its surface
    assert np.median(np.einsum("ij,ij->i", q, q)) < 0.8
    under = np.hypot(cloud.xyz[:, 0] - 6.0, cloud.xyz[:, 1] - 6.0) < 1.5
    share = np.mean(cloud.hit[under] == HIT_PLANT)
    assert share == pytest.approx(0.4, abs=0.08)


def test_grass_returns_lie_in_the_grass_layer():
    world = World(elevation=np.zeros((20, 20)), resolution=0.5, grass=np.full((20, 20), 0.5))
    cloud = survey(world, LidarConfig(range_noise=0.0, density=50.0))
    grass = cloud.hit == HIT_PLANT
    assert np.mean(grass) == pytest.approx(0.5, abs=0.05)
    assert cloud.xyz[grass, 2].min() >= 0.0 and cloud.xyz[grass, 2].max() <= 0.3 + 1e-9
    np.testing.assert_allclose(cloud.xyz[~grass, 2], 0.0, atol=1e-6)


def test_stations_and_refusals():
    np.testing.assert_allclose(stations(np.array([[0.0, 0.0], [0.0, 3.0]]), 1.5)[:, 1], [0, 1.5, 3])
    world = World(elevation=np.zeros((20, 20)), resolution=0.5)
    with pytest.raises(InputError, match="off the map"):
        along(world, np.array([[1.0, 1.0], [30.0, 1.0]]))
    for bad in (
        {"density": 0.0},
        {"dropout": 1.0},
        {"range_noise": -0.1},
        {"half_scan_angle": 2.0},
        {"channels": 0},
        {"max_range": float("nan")},
    ):
        with pytest.raises(InputError, match=next(iter(bad))):
            LidarConfig(**bad)
