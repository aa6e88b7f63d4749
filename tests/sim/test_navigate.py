"""Receding-horizon navigation (:mod:`sim.navigate`) on tiny worlds: the marched LiDAR against
MuJoCo's ray casts, the fused map against one annotation of all the returns, the known mask,
the rollout hook, determinism and a navigation end to end."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy import ndimage

from learch.errors import InputError
from learch.learning.costmodel import CostModel
from learch.learning.regressors import LinearRegressor
from learch.terrain.features import Normalizer, compute_features, n_features
from learch.terrain.pointcloud import PointCloud
from learch.terrain.sensed import annotate_cloud
from learch.world.generate import generate_world
from learch.world.world import World
from sim.configs import DriveConfig, LidarConfig
from sim.lidar import MastScanner, _Scanner
from sim.navigate import NavConfig, SensedMap, navigate, prior_cost
from sim.rollout import drive

H = 4.0


def linear_model(space: str = "hybrid", weights=(1.0, 1.0, 1.0)) -> CostModel:
    """cost = 1 + w . features (the paper rule over unnormalised features)."""
    f = n_features(space)
    lin = LinearRegressor(f)
    lin.weight[:] = weights
    return CostModel(space, Normalizer((0.0,) * f, (1.0,) * f), "paper", 1.0, [1.0], [lin], H)


@pytest.fixture(scope="module")
def world() -> World:
    return generate_world(3, size_m=48.0, kind="mixed")


def test_marched_ground_agrees_with_mujoco(world):
    cfg = LidarConfig(max_range=20.0, range_noise=0.0, angular_resolution=math.radians(6.0))
    marched = MastScanner(world, cfg)
    mj = _Scanner(world, cfg)
    origin = np.array([24.0, 24.0, float(world.height_at(np.array([24.0, 24.0]))) + 1.0])
    g1, d1 = marched._scanner._rays(origin, marched.dirs, None)
    g2, d2 = mj._rays(origin, marched.dirs, None)
    both = (d1 >= 0) & (d2 >= 0)
    assert np.mean((d1 >= 0) == (d2 >= 0)) > 0.97
    assert np.median(np.abs(d1[both] - d2[both])) < 0.01
    assert np.array_equal(marched._scanner.klass[g1[both]], mj.klass[g2[both]])


def test_mast_scanner_refuses_a_station_off_the_map(world):
    with pytest.raises(InputError, match="off the map"):
        MastScanner(world, LidarConfig(channels=2)).scan(np.array([-1.0, 5.0]))


def _scans(world, stations, seed=0):
    scanner = MastScanner(world, LidarConfig(max_range=20.0, seed=seed))
    return [scanner.scan(xy) for xy in stations]


def test_known_mask_grows_monotonically(world):
    stations = [np.array([8.0 + 8.0 * k, 20.0 + 2.0 * k]) for k in range(5)]
    fused = SensedMap(world, H, "robot")
    known = []
    for xyz, hit in _scans(world, stations):
        fused.add(xyz, hit)
        fused.fuse()
        known.append(fused.known.copy())
    for before, after in itertools.pairwise(known):
        assert np.all(after >= before)
    assert known[-1].sum() > known[0].sum() > 0


def test_one_tile_over_the_map_is_one_annotation_of_all_returns(world):
    stations = [np.array([8.0 + 8.0 * k, 20.0 + 2.0 * k]) for k in range(5)]
    scans = _scans(world, stations)
    fused = SensedMap(world, H, "robot", margin=0, tile=100)
    for xyz, hit in scans:
        fused.add(xyz, hit)
    fused.fuse()
    xyz = np.concatenate([s[0] for s in scans])
    hit = np.concatenate([s[1] for s in scans])
    batch, report = annotate_cloud(PointCloud(xyz, hit, world.crs), world, H, slope_scale="robot")
    k = fused.known
    assert np.array_equal(k, ~report.sparse)
    got = compute_features(fused.annotations(), "geometric")[k]
    assert np.array_equal(got, compute_features(batch, "geometric")[k])


def test_the_fused_map_by_tiles_is_close_to_one_annotation(world):
    """Tiles with a one-cell ring see less context than the whole map: the ground filter and
    the clusters near a tile's edge may differ, so the features agree on most known cells."""
    stations = [np.array([8.0 + 8.0 * k, 20.0 + 2.0 * k]) for k in range(5)]
    scans = _scans(world, stations)
    fused = SensedMap(world, H, "robot", margin=1, tile=4, refresh=1.0)
    for xyz, hit in scans:
        fused.add(xyz, hit)
    fused.fuse()  # every tile once, on all the returns
    xyz = np.concatenate([s[0] for s in scans])
    hit = np.concatenate([s[1] for s in scans])
    batch, report = annotate_cloud(PointCloud(xyz, hit, world.crs), world, H, slope_scale="robot")
    both = fused.known & ~report.sparse
    assert both.sum() >= 0.9 * fused.known.sum()
    a = compute_features(fused.annotations(), "hybrid")[both]
    b = compute_features(batch, "hybrid")[both]
    close = np.all(np.abs(a - b) <= np.array([0.05, 0.0, math.radians(2.0)]), axis=1)
    assert close.mean() >= 0.9


def _flat_returns(cells, per_cell=64, seed=0):
    """Returns on level ground (z = 0) spread over each (row, col) cell of ``cells``."""
    rng = np.random.default_rng(seed)
    xy = np.concatenate([(np.array([c, r]) + rng.random((per_cell, 2))) * H for r, c in cells])
    return np.column_stack([xy, np.zeros(len(xy))]), np.zeros(len(xy), np.int64)


def test_touching_due_tiles_are_coded_together_in_one_window(world):
    fused = SensedMap(world, H, "robot", margin=1, tile=2, refresh=1.0)
    # tiles (0, 0) and (1, 1) touch at a corner; tile (0, 4) stands apart
    fused.add(*_flat_returns([(0, 0), (1, 1), (2, 2), (0, 8), (1, 9)]))
    windows = sorted(
        ((w[0].start, w[0].stop, w[1].start, w[1].stop), write.sum())
        for w, _, write in fused.fuse()
    )
    # each group's box and a ring of one cell (clipped at the map's edge); its cells written
    assert windows == [((0, 3, 7, 11), 2), ((0, 5, 0, 5), 3)]
    assert fused.known.sum() == 5
    assert fused.fuse() == []  # nothing new: nothing is due


def test_the_rays_ceiling_lies_above_the_ground_they_crossed(world):
    cfg = LidarConfig(max_range=20.0, range_noise=0.0, seed=0)
    scanner = MastScanner(world, cfg)
    fused = SensedMap(world, H, "robot")
    for xy in (np.array([12.0, 20.0]), np.array([30.0, 26.0])):
        fused.add(*scanner.scan(xy), scanner.station(xy))
    ceiling = fused.ceiling
    crossed = np.isfinite(ceiling)
    assert crossed.mean() > 0.2
    # the bilinear ground over a pixel (0.5 m, centred on one of the world's samples) lies
    # between the samples around it, and below every ray that crossed the pixel
    low = ndimage.minimum_filter(world.elevation, size=3, mode="nearest")
    assert np.all(ceiling[crossed] >= low[crossed] - 1e-9)


def test_one_tile_with_the_ceiling_is_one_annotation_with_it(world):
    stations = [np.array([8.0 + 8.0 * k, 20.0 + 2.0 * k]) for k in range(5)]
    scanner = MastScanner(world, LidarConfig(max_range=20.0, seed=0))
    fused = SensedMap(world, H, "robot", margin=0, tile=100)
    scans = [scanner.scan(xy) for xy in stations]
    for xy, (xyz, hit) in zip(stations, scans, strict=True):
        fused.add(xyz, hit, scanner.station(xy))
    fused.fuse()
    cloud = PointCloud(np.concatenate([a for a, _ in scans]), np.concatenate([b for _, b in scans]))
    batch, _ = annotate_cloud(cloud, world, H, slope_scale="robot", ceiling=fused.ceiling)
    plain, _ = annotate_cloud(cloud, world, H, slope_scale="robot")
    k = fused.known
    assert np.array_equal(fused.annotations().slope[k], batch.slope[k])
    assert not np.array_equal(batch.slope[k], plain.slope[k])  # the rays did say something
    ignoring = SensedMap(world, H, "robot", carve=False)
    ignoring.add(*scans[0], scanner.station(stations[0]))
    assert ignoring.ceiling is None


def test_prior_is_the_models_cost_of_a_flat_empty_cell():
    assert prior_cost(linear_model(weights=(1.0, 2.0, 3.0))) == pytest.approx(1.0)


def test_a_hook_that_keeps_the_path_leaves_the_rollout_unchanged():
    flat = World(np.zeros((40, 40)))
    path = np.array([[3.0, 10.0], [15.0, 10.0]])
    calls = []

    def keep(t, x, y, yaw):
        calls.append(t)

    plain = drive(flat, path)
    hooked = drive(flat, path, replan=keep, replan_period=1.0)
    assert plain.verdict == hooked.verdict == "reached"
    assert len(calls) >= 5 and calls[0] == pytest.approx(1.0)
    for key, value in plain.trace.items():
        assert np.array_equal(value, hooked.trace[key]), key


def test_drive_refuses_a_replan_period_under_the_control_period():
    flat = World(np.zeros((40, 40)))
    with pytest.raises(InputError, match="replan_period"):
        drive(
            flat, np.array([[3.0, 10.0], [15.0, 10.0]]), replan=lambda *a: None, replan_period=0.001
        )


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"sensor_range": 0.0}, "sensor_range"),
        ({"replan_period": -1.0}, "replan_period"),
        ({"unknown_cost": math.inf}, "unknown_cost"),
        ({"switch_margin": 1.0}, "switch_margin"),
        ({"commit_distance": -1.0}, "commit_distance"),
        ({"tile": 0}, "tile"),
        ({"perception": "lidar"}, "perception"),
        ({"free_space": "fill"}, "free_space"),
        ({"lethal_slope": 0.0}, "lethal_slope"),
        ({"lethal_slope": 90}, "lethal_slope"),
        ({"lethal_slope": True}, "lethal_slope"),
    ],
)
def test_nav_config_refusals(changes, message):
    with pytest.raises(InputError, match=message):
        NavConfig(**changes)


def test_navigate_refuses_points_off_the_map_and_fast_rates(world):
    model = linear_model()
    with pytest.raises(InputError, match=r"goal .* outside the map"):
        navigate(world, model, (10.0, 10.0), (10.0, 60.0))
    with pytest.raises(InputError, match="faster than the control rate"):
        navigate(world, model, (10.0, 10.0), (30.0, 30.0), NavConfig(replan_period=0.01))


@pytest.fixture(scope="module")
def navigations():
    """Two navigations with the same seed, across a 48 m world that is driven safely."""
    world = generate_world(4, size_m=48.0, kind="mixed")
    config = NavConfig(scan_period=2.0, replan_period=2.0, sensor_range=20.0)
    model = linear_model()
    return [
        navigate(world, model, (6.0, 6.0), (40.0, 38.0), config, DriveConfig(), seed=1)
        for _ in range(2)
    ]


def test_navigation_reaches_the_goal_and_its_known_map_grows(navigations):
    result = navigations[0]
    assert result.rollout.verdict == "reached", result.rollout.message
    assert result.replans >= 2 and result.switches >= 2 and result.scans >= 2
    known = result.history["known"]
    assert len(known) == len(result.history["t"]) == len(result.history["route"])
    assert np.all(known[1:] >= known[:-1])
    assert 0 < result.seen <= 1 and result.seen == known[-1].mean()
    assert set(result.timings) == {"scan", "fuse", "plan", "total"}


def test_the_same_seed_gives_the_same_navigation(navigations):
    a, b = navigations
    assert a.to_json() | {"timings": None} == b.to_json() | {"timings": None}
    for key, value in a.rollout.trace.items():
        assert np.array_equal(value, b.rollout.trace[key]), key
    assert np.array_equal(a.history["cost"], b.history["cost"])


@pytest.mark.parametrize("perception", ["sensed", "truth"])
def test_known_cells_are_priced_by_perception_and_unknown_ones_by_the_prior(world, perception):
    from sim.navigate import _Navigator

    model = linear_model()
    config = NavConfig(sensor_range=20.0, unknown_cost=3.0, perception=perception)
    nav = _Navigator(world, model, np.array([40.0, 38.0]), config, DriveConfig(), seed=0)
    nav.start(np.array([10.0, 10.0]))
    known = nav.map.known
    assert 0 < known.sum() < known.size
    assert np.all(nav.cost[~known] == 3.0 * prior_cost(model))
    expected = (
        model.world_cost(world)
        if perception == "truth"
        else model.annotations_cost(nav.map.annotations())
    )
    assert np.allclose(nav.cost[known], expected[known])


def test_known_cells_steeper_than_the_lethal_slope_are_impassable_but_the_robots_own(world):
    from sim.navigate import _Navigator

    model = linear_model()
    config = NavConfig(sensor_range=20.0, lethal_slope=25.0)
    goal = np.array([40.0, 38.0])
    nav = _Navigator(world, model, goal, config, DriveConfig(), seed=0)
    nav.start(np.array([10.0, 10.0]))
    steep = nav.map.known & (nav.map.annotations().slope > math.radians(25.0))
    assert steep.any() and np.array_equal(nav.blocked, steep)
    assert np.all(np.isfinite(nav.cost))  # the learned cost itself is left as it was
    here = (1, 1)
    nav.blocked[here] = True  # the robot stands on a steep cell: it may still leave it
    priced = nav._priced(here)
    others = steep.copy()
    others[here] = others[nav.goal_cell] = False
    assert np.all(np.isinf(priced[others])) and np.isfinite(priced[here])
    assert np.array_equal(priced[~steep], nav.cost[~steep])
    # the stretch the robot commits to may leave a blocked cell, never enter one
    nav.blocked[:] = False
    nav.blocked[1, 1] = True  # x, y in [4, 8) m
    assert nav._crosses_blocked(np.array([[2.0, 6.0], [10.0, 6.0]]))
    assert not nav._crosses_blocked(np.array([[6.0, 6.0], [6.0, 14.0]]))
    assert not nav._crosses_blocked(np.array([[2.0, 2.0], [10.0, 2.0]]))
