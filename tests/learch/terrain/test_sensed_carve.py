"""The rays' free space (:func:`learch.terrain.sensed.carve`): against a vectorised oracle, its
properties, and what it does to the robot slope at a rim whose drop the sensor cannot see."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from learch.errors import InputError
from learch.terrain.pointcloud import PointCloud
from learch.terrain.sensed import annotate_cloud, carve
from learch.world.world import World


def _oracle(ceiling, origin, pixel, station, ends, stop):
    """The same samples and arithmetic, vectorised over each ray's samples."""
    out = ceiling.copy()
    step = pixel / 4
    for end in ends:
        d = end - station
        run = np.hypot(d[0], d[1])
        if run - stop <= 0:
            continue
        k = np.arange(int(np.ceil((run - stop) / step)))
        t = k * step / run
        c = np.floor((station[0] + t * d[0] - origin[0]) / pixel).astype(int)
        r = np.floor((station[1] + t * d[1] - origin[1]) / pixel).astype(int)
        z = station[2] + t * d[2]
        inside = (r >= 0) & (r < out.shape[0]) & (c >= 0) & (c < out.shape[1])
        np.minimum.at(out, (r[inside], c[inside]), z[inside])
    return out


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    n=st.integers(1, 30),
    stop=st.sampled_from([0.0, 0.25, 0.5, 2.0]),
)
def test_the_same_ceiling_as_the_vectorised_oracle(seed, n, stop):
    rng = np.random.default_rng(seed)
    origin, pixel = (10.0, -5.0), 0.5
    station = np.array([14.0, -1.0, 2.0]) + rng.normal(0, 1, 3)
    ends = np.column_stack(
        [rng.uniform(5.0, 25.0, n), rng.uniform(-10.0, 5.0, n), rng.uniform(-3.0, 1.0, n)]
    )  # some beyond the raster's edges
    start = np.where(rng.random((12, 16)) < 0.3, rng.normal(0, 1, (12, 16)), np.inf)
    got = carve(start.copy(), origin, pixel, station, ends, stop)
    np.testing.assert_allclose(got, _oracle(start, origin, pixel, station, ends, stop), atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_more_rays_only_lower_it_and_their_order_does_not_matter(seed):
    rng = np.random.default_rng(seed)
    station = np.array([4.0, 4.0, 1.5])
    ends = np.column_stack([rng.uniform(0, 8, 20), rng.uniform(0, 8, 20), rng.uniform(-1, 0, 20)])
    first = carve(np.full((16, 16), np.inf), (0, 0), 0.5, station, ends[:10])
    both = carve(first.copy(), (0, 0), 0.5, station, ends[10:])
    assert np.all(both <= first)
    shuffled = carve(np.full((16, 16), np.inf), (0, 0), 0.5, station, ends[rng.permutation(20)])
    assert np.array_equal(both, shuffled)


def test_it_refuses_a_raster_it_cannot_write_in_place():
    with pytest.raises(InputError, match="ceiling"):
        carve(np.full((4, 4), np.inf, dtype=np.float32), (0, 0), 0.5, np.zeros(3), np.ones((1, 3)))


def _rim():
    """A 16 m x 8 m map: a plateau at 0 m for x < 12, and beyond its rim ground the mast on the
    plateau cannot see. The rays that pass the rim meet lower ground at -3 m beyond the map
    (x >= 16), so the map's returns are all on the plateau; the rays cross the hidden strip."""
    world = World(elevation=np.zeros((16, 32)), resolution=0.5)
    x, y = np.meshgrid(np.arange(0.1, 32.0, 0.2), np.arange(0.1, 8.0, 0.2))
    x, y = x.ravel(), y.ravel()
    seen = (x < 12.0) | (x >= 16.0)
    xyz = np.column_stack([x, y, np.where(x < 12.0, 0.0, -3.0)])[seen]
    ceiling = np.full((16, 32), np.inf)
    for sy in (1.0, 3.0, 5.0, 7.0):
        station = np.array([10.0, sy, 1.0])
        carve(ceiling, (0.0, 0.0), 0.5, station, xyz[np.abs(xyz[:, 1] - sy) < 1.0])
    return world, PointCloud(xyz), ceiling


def test_a_rim_whose_drop_is_hidden_reads_steep_with_the_ceiling_and_level_without():
    world, cloud, ceiling = _rim()
    level, _ = annotate_cloud(cloud, world, 4.0, slope_scale="robot")
    carved, _ = annotate_cloud(cloud, world, 4.0, slope_scale="robot", ceiling=ceiling)
    rim = 3  # cells of x in [12, 16)
    assert np.degrees(level.slope[:, rim]).max() < 10.0  # the hole filling levels the strip
    assert np.degrees(carved.slope[:, rim]).min() > 30.0
    # the plateau and the lower ground away from the rim are the same either way
    for col in (0, 1):
        np.testing.assert_allclose(carved.slope[:, col], level.slope[:, col])
    # the cell coding reads the fitted planes only, so the ceiling changes nothing there
    a, _ = annotate_cloud(cloud, world, 4.0, slope_scale="cell")
    b, _ = annotate_cloud(cloud, world, 4.0, slope_scale="cell", ceiling=ceiling)
    np.testing.assert_array_equal(a.slope, b.slope)


def test_a_ceiling_of_another_shape_is_refused():
    world, cloud, ceiling = _rim()
    with pytest.raises(InputError, match="ceiling of shape"):
        annotate_cloud(cloud, world, 4.0, slope_scale="robot", ceiling=ceiling[:, :-1])
