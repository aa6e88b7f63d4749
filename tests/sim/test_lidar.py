"""Simulated LiDAR on tiny scenes: flat ground, one rock, one plant; the config's checks."""

import math

import numpy as np
import pytest

import cga
from learch.errors import InputError
from learch.terrain.pointcloud import HIT_GROUND, HIT_PLANT, HIT_ROCK
from learch.world.generate import generate_world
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


def test_paths_of_different_lengths_are_scanned_as_their_stations():
    world = World(elevation=np.full((60, 60), -1.0), resolution=0.5)
    cfg = LidarConfig(range_noise=0.0, channels=2, elevation_max=math.radians(-5.0))
    short, long = (
        np.array([[5.0, 5.0], [9.0, 5.0]]),
        np.array([[5.0, 20.0], [9.0, 20.0], [9.0, 24.0]]),
    )
    both = along(world, [short, long], cfg)
    apart = [along(world, p, cfg) for p in (short, long)]
    assert len(both) == sum(len(c) for c in apart) > 0
    np.testing.assert_array_equal(both.xyz, np.vstack([c.xyz for c in apart]))


@pytest.mark.parametrize("max_range", [3.0, 8.0])
def test_no_return_lies_beyond_the_range(max_range):
    # Flat ground: beams at -5 to -25 degrees from a 1 m mast meet it 2.1-11.4 m away, so a
    # short range must cut the far rings (MuJoCo's cutoff culls geoms, not hits).
    world = World(elevation=np.zeros((80, 80)), resolution=0.5)
    cfg = LidarConfig(
        range_noise=0.0, elevation_max=math.radians(-5.0), channels=6, max_range=max_range
    )
    cloud = along(world, np.array([[20.0, 20.0]]), cfg)
    origin = np.array([20.0, 20.0, 1.0])
    reach = np.linalg.norm(cloud.xyz - origin, axis=1)
    assert len(cloud) > 0 and reach.max() <= max_range + 1e-9
    expected = [k for k in range(6) if 1.0 / math.sin(math.radians(25.0 - 4.0 * k)) <= max_range]
    assert len(cloud) == len(expected) * round(2 * math.pi / cfg.angular_resolution + 0.5)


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


# -- the compiled march against the vectorised one it replaced -------------------------------

CHUNK = 16


def _vectorised_march(world, origin: np.ndarray, dirs: np.ndarray, max_range: float) -> np.ndarray:
    """The march as it was first written, vectorised over rays and ``CHUNK`` steps at a time:
    the oracle of the compiled one (the same distances, bit for bit)."""
    h, (x0, y0) = world.resolution, world.origin
    rows, cols = world.shape
    step = h / 2
    top = float(world.elevation.max())
    out = np.full(len(dirs), -1.0)
    live = np.arange(len(dirs))
    prev_s = np.zeros(len(dirs))
    prev_f = np.full(len(dirs), origin[2] - float(world.height_at(origin[:2])))
    n_steps = math.ceil(max_range / step)
    for first in range(1, n_steps + 1, CHUNK):
        if not live.size:
            break
        s = np.minimum(np.arange(first, min(first + CHUNK, n_steps + 1)) * step, max_range)
        d = dirs[live]
        p = origin + s[None, :, None] * d[:, None, :]
        fx = (p[..., 0] - x0) / h - 0.5
        fy = (p[..., 1] - y0) / h - 0.5
        off = (fx < 0) | (fx > cols - 1) | (fy < 0) | (fy > rows - 1)
        f = p[..., 2] - world.height_at(p[..., :2])
        # A ray that leaves the terrain meets nothing behind it.
        inside = np.cumsum(off, axis=1) == 0
        below = (f <= 0) & inside
        hit = below.any(axis=1)
        k = np.argmax(below, axis=1)
        rows_hit = np.flatnonzero(hit)
        kk = k[rows_hit]
        f1 = f[rows_hit, kk]
        f0 = np.where(kk > 0, f[rows_hit, kk - 1], prev_f[live[rows_hit]])
        s0 = np.where(kk > 0, s[kk - 1], prev_s[live[rows_hit]])
        frac = np.clip(f0 / np.maximum(f0 - f1, 1e-12), 0.0, 1.0)
        out[live[rows_hit]] = s0 + frac * (s[kk] - s0)
        over = (p[:, -1, 2] > top) & (d[:, 2] >= 0)
        keep = ~hit & inside[:, -1] & ~over
        prev_s[live] = s[-1]
        prev_f[live] = f[:, -1]
        live = live[keep]
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_compiled_march_gives_the_vectorised_distances_bit_for_bit(seed):
    from sim.lidar import _march

    rng = np.random.default_rng(seed)
    world = generate_world(seed, size_m=48.0, kind="mixed")
    dirs = rng.normal(size=(4000, 3))
    dirs[:, 2] = -np.abs(dirs[:, 2]) * rng.uniform(0.0, 1.0, 4000) + 0.1  # mostly downwards
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    for xy in rng.uniform(1.0, 47.0, size=(4, 2)):
        origin = np.array([*xy, float(world.height_at(xy)) + rng.uniform(0.3, 3.0)])
        for max_range in (5.0, 30.0, 80.0):
            expected = _vectorised_march(world, origin, dirs, max_range)
            got = _march(world, origin, dirs, max_range)
            assert np.array_equal(got, expected)
            assert (got >= 0).any() and (got < 0).any()
