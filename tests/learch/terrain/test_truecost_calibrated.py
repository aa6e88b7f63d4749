"""The calibrated truth: impassable where the robot cannot get across, time factors elsewhere."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from learch.errors import InputError
from learch.names import TRUTHS
from learch.terrain.calibration import Curve, Limit, RobotCalibration
from learch.terrain.truecost import (
    BLOCK_REASONS,
    CALIBRATED_TRUTHS,
    ROCK_SUPERSAMPLE,
    CalibratedTruth,
    TrueCostConfig,
    blocked_axes,
    calibrated_truth,
    crawl_hazard,
    crawl_time,
    crossing_sides,
    inflation_element,
    rock_blocked,
    true_cost,
    truth_named,
    vegetation_limit,
)
from learch.world.rocks import rock_surface
from learch.world.world import World

RES, CELL = 0.5, 4.0


def _calibration(slope=None, vegetation=None, roughness=None, **limits) -> RobotCalibration:
    values = {
        "climb_deg": 30.0,
        "descend_deg": 35.0,
        "cross_deg": 32.0,
        "step_m": 0.15,
        "rock_m": 0.2,
        "vegetation_n": 500.0,
    } | limits
    flat = Curve(np.array([0.0, 1e5]), np.ones(2), np.ones(2))
    return RobotCalibration(
        robot="husky",
        robot_sha256="0" * 64,
        limits={k: Limit(v, v + 0.5, "stuck") for k, v in values.items()},
        curves={
            "slope": slope or Curve(np.array([-80.0, 80.0]), np.ones(2), np.ones(2)),
            "roughness": roughness or Curve(np.array([0.0, 2.0]), np.ones(2), np.ones(2)),
            "vegetation": vegetation or flat,
        },
        flat_speed=1.0,
        flat_energy=30.0,
    )


def _truth(**kwargs) -> CalibratedTruth:
    return CalibratedTruth(calibration=_calibration(**kwargs))


def _tilted(deg: float, n: int = 32) -> World:
    y = (np.arange(n) + 0.5) * RES
    return World(np.repeat(math.tan(math.radians(deg)) * y[:, None], n, axis=1), resolution=RES)


def test_flat_open_ground_costs_one_and_is_passable():
    m = calibrated_truth(World(np.zeros((32, 24)), resolution=RES), CELL, _truth())
    assert m.cost.shape == (4, 3) and np.all(m.cost == 1.0)
    assert np.all(m.reason == 0) and np.all(m.free == 1.0)


@pytest.mark.parametrize("deg", [5.0, 15.0, 25.0])
def test_an_odd_slope_curve_averages_out_over_headings(deg):
    # time factor 1 + sigma / 100: uphill slower, downhill faster by as much; the headings
    # average to exactly 1 on any plane within the limits
    odd = Curve(np.array([-80.0, 80.0]), np.array([0.2, 1.8]), np.ones(2))
    m = calibrated_truth(_tilted(deg), CELL, _truth(slope=odd))
    np.testing.assert_allclose(m.cost, 1.0, atol=1e-12)


def test_an_even_slope_curve_costs_the_heading_mean():
    # time factor 1 + |sigma| / 10 (degrees): the mean over headings of |atan(tan t cos phi)|
    even = Curve(np.array([-80.0, 0.0, 80.0]), np.array([9.0, 1.0, 9.0]), np.ones(3))
    deg = 20.0
    m = calibrated_truth(_tilted(deg), CELL, _truth(slope=even))
    phi = (np.arange(16) + 0.5) * 2 * np.pi / 16
    along = np.degrees(np.abs(np.arctan(math.tan(math.radians(deg)) * np.cos(phi))))
    np.testing.assert_allclose(m.cost, 1.0 + along.mean() / 10.0, rtol=1e-9)


def test_a_slope_over_the_least_limit_is_impassable_at_every_heading():
    # 31 deg is within climb (30 is not) ... the least of climb, descent and cross decides
    m = calibrated_truth(_tilted(31.0), CELL, _truth())
    assert np.all(np.isinf(m.cost))
    assert np.all(m.reason == BLOCK_REASONS.index("slope"))
    ok = calibrated_truth(_tilted(31.0), CELL, _truth(climb_deg=33.0))
    assert np.all(np.isfinite(ok.cost))


def _rocks(xy, height=0.5, radius=0.4) -> World:
    xy = np.asarray(xy, dtype=float)
    n = len(xy)
    return World(
        np.zeros((16, 16)),
        resolution=RES,
        rock_xy=xy,
        rock_radius=np.full(n, radius),
        rock_height=np.full(n, height),
        rock_seed=np.arange(n),
    )


@pytest.mark.parametrize("rocks", ["cap", "mesh"])
def test_a_rock_the_robot_can_get_round_leaves_its_cell_passable(rocks):
    m = calibrated_truth(_rocks([[2.0, 2.0]]), CELL, CalibratedTruth(_calibration(), rocks=rocks))
    assert np.isfinite(m.cost[0, 0]) and m.cost[0, 0] > 1.0  # the detour round it
    assert m.free[0, 0] < 1.0 and np.all(m.cost.ravel()[1:] == 1.0)


@pytest.mark.parametrize("rocks", ["cap", "mesh"])
def test_a_wall_of_rocks_across_a_cell_blocks_it_unless_it_ends_near_enough_to_go_round(rocks):
    truth = CalibratedTruth(_calibration(), rocks=rocks)
    wall = [[x, 2.0] for x in np.arange(0.25, 8.0, 0.5)]  # across the whole map
    m = calibrated_truth(_rocks(wall), CELL, truth)
    assert np.all(np.isinf(m.cost[0])) and np.all(m.reason[0] == BLOCK_REASONS.index("rock"))
    assert np.all(np.isfinite(m.cost[1]))
    low = calibrated_truth(_rocks(wall, height=0.15), CELL, truth)
    assert np.all(np.isfinite(low.cost))  # rocks under the limit are driven over
    # a wall across one cell only, open 0.5 m beyond its east side: the robot goes round it
    short = calibrated_truth(_rocks(wall[:7]), CELL, truth)
    assert np.isfinite(short.cost[0, 0]) and short.cost[0, 0] > 1.0
    # to the cell's east edge: with no way round beyond the cell, it is closed
    closed = calibrated_truth(_rocks(wall[:8]), CELL, dataclasses.replace(truth, around_m=0))
    assert np.isinf(closed.cost[0, 0])
    assert np.isfinite(calibrated_truth(_rocks(wall[:8]), CELL, truth).cost[0, 0])


def _shrub(density: float, n: int = 16) -> World:
    return World(
        np.zeros((n, n)),
        resolution=RES,
        plant_xy=[[n * RES / 2, n * RES / 2]],
        plant_radius=[20.0],
        plant_height=[1.0],
        plant_density=[density],
    )


def test_vegetation_costs_its_measured_time_and_blocks_beyond_the_limit():
    curve = Curve(np.array([0.0, 1000.0]), np.array([1.0, 5.0]), np.ones(2))
    m = calibrated_truth(_shrub(0.25), CELL, _truth(vegetation=curve))  # 250 N everywhere
    np.testing.assert_allclose(m.cost, 1.0 + 4.0 * 250.0 / 1000.0, rtol=1e-9)
    dense = calibrated_truth(_shrub(0.6), CELL, _truth(vegetation=curve))  # 600 N > 500 N
    assert np.all(np.isinf(dense.cost))
    assert np.all(dense.reason == BLOCK_REASONS.index("vegetation"))


def test_vegetation_blocks_where_the_robot_crawls_slower_than_its_stuck_rule():
    # Limit 500 N at 1 / 3 m/s (time factor 3 at the flat speed 1 m/s): the wheels push
    # 500 (0.5 + 0.5 / 3) = 333.3 N. Through 600 N that is 0.111 m/s (9.0 s/m): slow, not
    # stuck; through 900 N it is 333.3 / (5.5 * 900) = 0.0673 m/s (14.85 s/m): stuck.
    curve = Curve(np.array([0.0, 500.0]), np.array([1.0, 3.0]), np.ones(2))
    cal = _calibration(vegetation=curve)
    np.testing.assert_allclose(
        crawl_time(cal, np.array([0.0, 500.0, 600.0, 900.0]), np.zeros(4)),
        [1.0, 3.0, 9.0, 5.5 * 900.0 / (1000.0 / 3.0)],
        rtol=1e-12,
    )
    crawl = CalibratedTruth(cal, vegetation="crawl")
    slow = calibrated_truth(_shrub(0.6), CELL, crawl)
    assert np.all(np.isfinite(slow.cost))
    stuck = calibrated_truth(_shrub(0.9), CELL, crawl)
    assert np.all(np.isinf(stuck.cost))
    assert np.all(stuck.reason == BLOCK_REASONS.index("vegetation"))
    # A stricter stuck rule (1 m in 8 s) blocks the 600 N too.
    strict = CalibratedTruth(cal, vegetation="crawl", crawl_time_s=8.0)
    assert np.all(np.isinf(calibrated_truth(_shrub(0.6), CELL, strict).cost))


@settings(max_examples=30, deadline=None)
@given(st.floats(0.0, 3000.0), st.floats(0.0, 3000.0), st.floats(0.0, 34.0))
def test_crawling_never_gets_faster_through_more_resistance(a, b, slope):
    cal = _calibration(vegetation=Curve(np.array([0.0, 500.0]), np.array([1.0, 3.0]), np.ones(2)))
    lo, hi = sorted((a, b))
    t = crawl_time(cal, np.array([lo, hi]), np.full(2, slope))
    assert t[1] >= t[0] * (1 - 1e-12) and t[0] >= 1.0 - 1e-12


@settings(max_examples=30, deadline=None)
@given(
    st.integers(1, 6),
    st.floats(600.0, 3000.0),
    st.sampled_from([0.25, 0.5, 1.0]),
    st.integers(0, 3),
)
def test_a_band_blocks_exactly_where_every_axis_crawl_over_the_window_is_too_slow(
    width, force, res, length
):
    # A band of ``width`` rows of ``force`` on free ground (1 s/m), ``length`` samples short of
    # the map's east edge; brute force: a sample blocks where the trapezoid mean over the
    # window centred on it is above 10 s/m along both axes (edge samples repeated).
    cal = _calibration(vegetation=Curve(np.array([0.0, 500.0]), np.array([1.0, 3.0]), np.ones(2)))
    tau = np.ones((12, 9))
    tau[4 : 4 + width, : 9 - length] = float(crawl_time(cal, np.array(force), np.array(0.0)))
    hazard = crawl_hazard(tau, res, 1.0, 10.0)
    steps = max(round(1.0 / res), 1)
    w = np.ones(steps + 1)
    w[[0, -1]] = 0.5
    w /= w.sum()
    offsets = range(-(steps // 2), steps - steps // 2 + 1)
    if steps % 2:
        return  # an odd count of steps: its centring is the doctest's
    for r in range(12):
        for c in range(9):
            along_y = np.dot(w, [tau[min(max(r + j, 0), 11), c] for j in offsets])
            along_x = np.dot(w, [tau[r, min(max(c + j, 0), 8)] for j in offsets])
            mean = min(along_y, along_x)
            if abs(mean - 10.0) > 1e-9:  # off the tie, where rounding decides
                assert hazard[r, c] == (mean > 10.0)
    assert not hazard[0].any() and not hazard[-1].any()


def test_hazards_that_only_block_together_are_cut():
    w = _rocks([[x, 2.0] for x in np.arange(0.25, 2.0, 0.5)])
    # the rocks close the west half of a line across the cell, a steep bank the east half
    z = np.zeros((16, 16))
    z[3:5, 4:8] = np.array([0.0, 1.0])[:, None]  # 45 deg over the rows 3-4, columns 4-7
    w = w.replace(elevation=z)
    m = calibrated_truth(w, CELL, _truth())
    assert np.isinf(m.cost[0, 0])
    assert BLOCK_REASONS[m.reason[0, 0]] == "cut"


@settings(max_examples=25, deadline=None)
@given(st.floats(0.0, 0.45), st.floats(0.0, 0.45))
def test_denser_vegetation_never_costs_less(a, b):
    curve = Curve(np.array([0.0, 200.0, 1000.0]), np.array([1.0, 1.5, 5.0]), np.ones(3))
    lo, hi = sorted((a, b))
    c_lo = calibrated_truth(_shrub(lo), CELL, _truth(vegetation=curve)).cost
    c_hi = calibrated_truth(_shrub(hi), CELL, _truth(vegetation=curve)).cost
    assert np.all(c_hi >= c_lo)


def test_truths_by_name_and_their_refusals(tmp_path):
    assert isinstance(truth_named("handset"), TrueCostConfig)
    assert isinstance(truth_named(None), CalibratedTruth)
    with pytest.raises(InputError, match="truth must be one of"):
        truth_named("guessed")
    with pytest.raises(InputError, match="not to handset"):
        truth_named("handset", "robot.json")
    with pytest.raises(InputError, match="does not exist"):
        truth_named("calibrated", str(tmp_path / "missing.json"))
    with pytest.raises(InputError, match="limit_margin"):
        CalibratedTruth(limit_margin=0.0)
    assert {*CALIBRATED_TRUTHS, "handset"} == set(TRUTHS)  # every name has its rules
    block = truth_named("calibrated")
    assert (block.inflation, block.rocks, block.vegetation) == ("square", "cap", "limit")
    fine = truth_named("calibrated-fine")
    assert (fine.inflation, fine.rocks, fine.vegetation) == ("square", "mesh", "crawl")
    foot = truth_named("calibrated-footprint")
    assert (foot.inflation, foot.rocks, foot.vegetation) == ("footprint", "cap", "limit")
    with pytest.raises(InputError, match="inflation must be one of"):
        CalibratedTruth(inflation="disc")
    with pytest.raises(InputError, match="rocks must be one of"):
        CalibratedTruth(rocks="sphere")
    with pytest.raises(InputError, match="vegetation must be one of"):
        CalibratedTruth(vegetation="none")
    with pytest.raises(InputError, match="crawl_time_s"):
        CalibratedTruth(crawl_time_s=0.0)


def test_the_footprint_blocks_less_than_the_block_and_nothing_the_block_leaves_free():
    world = _rocks([[2.0, 2.0], [5.3, 5.8]])
    block = calibrated_truth(world, CELL, _truth())
    foot = calibrated_truth(world, CELL, CalibratedTruth(_calibration(), inflation="footprint"))
    assert np.all(foot.sample_blocked <= block.sample_blocked)
    assert foot.sample_blocked.sum() < block.sample_blocked.sum()


@settings(max_examples=40, deadline=None)
@given(half_width=st.floats(0.05, 1.2), resolution=st.sampled_from([0.25, 0.5, 1.0]))
def test_footprint_inflation_reaches_the_samples_within_half_width_of_a_hazard_square(
    half_width, resolution
):
    grow = inflation_element(half_width, resolution, "footprint")
    n = grow.shape[0] // 2
    # oracle: the distance to the hazard sample's square, by brute force over its points
    side = np.linspace(-resolution / 2, resolution / 2, 201)
    sx, sy = np.meshgrid(side, side)
    for i in range(-n, n + 1):
        for j in range(-n, n + 1):
            nearest = np.hypot(sx - i * resolution, sy - j * resolution).min()
            if abs(nearest - half_width) > resolution / 100:
                assert grow[i + n, j + n] == (nearest < half_width), (i, j, nearest)
    assert not grow[0].any() or n == 0 or grow[0, n]  # the element's edge: axis neighbours first


def test_the_bundled_calibration_gives_flat_ground_one():
    cost = true_cost(World(np.zeros((16, 16)), resolution=RES), CELL)
    assert np.all(cost == 1.0)


def test_crossing_sides_by_hand():
    free = np.ones((4, 8), dtype=bool)
    free[1, 0:4] = False  # a wall across the first cell, west to east
    free[:, 6] = False  # a wall down the second cell, south to north
    sides = crossing_sides(free, 4)
    # bits: south 1, north 2, west 4, east 8. Cell 0: south of its wall, south west east (13);
    # north of it, north west east (14). Cell 1: west of its wall, south north west (7); east of
    # it, south north east (11). Each region touches three sides; on a tie the larger mask wins.
    assert sides.tolist() == [[14, 11]]
    wider = crossing_sides(free, 4, margin=1)  # the edge repeated beyond the map
    # cell 0's wall ends at its east side: a window a sample wider goes round it; cell 1's wall
    # runs across the whole map
    assert wider[0, 0] == 15 and wider[0, 1] != 15


def test_blocked_axes_by_hand():
    free = np.ones((4, 12), dtype=bool)
    free[1, 0:4] = False  # cell 0: a wall from west to east, so no way from south to north
    free[:, 6] = False  # cell 1: a wall from south to north, so no way from west to east
    free[2, 8:12] = False  # cell 2: both walls, four corners apart
    free[:, 10] = False
    # bit 0: south-north blocked, bit 1: west-east blocked
    assert blocked_axes(free, 4).tolist() == [[1, 2, 3]]
    assert blocked_axes(np.ones((4, 4), dtype=bool), 4).tolist() == [[0]]


@settings(max_examples=200, deadline=None)
@given(
    st.integers(1, 3),
    st.integers(0, 2),
    st.floats(0.0, 0.6),
    st.integers(0, 2**32 - 1),
)
def test_both_crossings_open_exactly_where_one_region_touches_every_side(k, margin, p, seed):
    # A south-north and a west-east 4-connected path must share a sample, so the cell's two
    # crossings are open exactly where crossing_sides finds one region on all four sides.
    free = np.random.default_rng(seed).random((3 * k, 4 * k)) >= p
    axes = blocked_axes(free, k, margin)
    assert axes.shape == (3, 4) and set(np.unique(axes)) <= {0, 1, 2, 3}
    np.testing.assert_array_equal(axes == 0, crossing_sides(free, k, margin) == 15)


def test_vegetation_the_robot_pushes_through_falls_uphill():
    cal = _calibration(climb_deg=30.0, vegetation_n=600.0)
    limit = vegetation_limit(cal, np.array([0.0, 10.0, 20.0, 30.0, 45.0]))
    assert limit[0] == 600.0 and limit[-2] == pytest.approx(0.0, abs=1e-9) and limit[-1] == 0.0
    assert np.all(np.diff(limit) <= 0)
    np.testing.assert_allclose(limit[1], 600.0 * np.sin(np.radians(20)) / np.sin(np.radians(30)))


@settings(max_examples=20, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(0.5, 7.5), st.floats(0.5, 7.5), st.floats(0.1, 1.0), st.floats(0.1, 0.8)
        ),
        min_size=1,
        max_size=5,
    ),
    st.floats(0.0, 0.7),
)
def test_rocks_block_the_disc_of_half_width_round_every_pixel_taller_than_the_limit(rocks, hw):
    xy = [[x, y] for x, y, _, _ in rocks]
    world = World(
        np.zeros((16, 16)),
        resolution=RES,
        rock_xy=xy,
        rock_radius=[r for *_, r, _ in rocks],
        rock_height=[h for *_, h in rocks],
        rock_seed=np.arange(len(rocks)),
    )
    s = ROCK_SUPERSAMPLE
    tall = rock_surface(world, s) > 0.2
    got = rock_blocked(world, 0.2, hw)
    if not tall.any():
        assert not got.any()
        return
    # brute force: every pixel whose centre is within hw of a tall pixel's centre
    near = ndimage.distance_transform_edt(~tall) * (RES / s) <= hw + 1e-9
    np.testing.assert_array_equal(got, near)


def test_a_gap_in_a_wall_of_rocks_opens_the_cell_once_the_robot_fits_through_it():
    # Rocks 0.6 m tall along y = 2 across the 8 m map, with a gap round x = 2 in cell (0, 0):
    # it opens once the robot's disc (half-width 0.335 m) clears the rocks on both sides.
    def world(gap: float) -> World:
        xs = [x for x in np.arange(0.1, 8.0, 0.3) if abs(x - 2.0) >= gap / 2]
        return _rocks([[x, 2.0] for x in xs], height=0.6, radius=0.3)

    truth = CalibratedTruth(_calibration(), rocks="mesh")
    limit = truth.robot.limit("rock_m")
    passable = []
    for gap in np.arange(0.0, 2.5, 0.3):
        m = calibrated_truth(world(gap), CELL, truth)
        passable.append(bool(np.isfinite(m.cost[0, 0])))
        if not passable[-1]:
            assert BLOCK_REASONS[m.reason[0, 0]] == "rock"
        # the widest clear stretch between tall rock pixels along the wall
        tall = (rock_surface(world(gap), ROCK_SUPERSAMPLE) > limit).any(axis=0)
        cols = np.flatnonzero(tall[: 4 * ROCK_SUPERSAMPLE * 2])
        clear = (np.diff(cols).max() - 1) * RES / ROCK_SUPERSAMPLE
        if clear > 2 * truth.half_width + 2 * RES / ROCK_SUPERSAMPLE:
            assert passable[-1]  # room for the robot with a pixel to spare either side
        if clear < 2 * truth.half_width:
            assert not passable[-1]
    assert not passable[0] and passable[-1]
    assert passable == sorted(passable)  # once open, wider gaps stay open
