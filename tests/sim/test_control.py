import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from learch.errors import InputError
from learch.world.world import World
from sim import constants as C
from sim.control import PurePursuit, PursuitConfig, diff_drive, smooth_path


def test_straight_path_is_kept_exactly_and_stops_at_the_goal():
    path = smooth_path(np.array([[1.0, 2.0], [4.0, 6.0]]))  # 5 m long
    assert path.length == pytest.approx(5.0, abs=1e-9)
    np.testing.assert_allclose(path.xyz[0], [1.0, 2.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(path.xyz[-1], [4.0, 6.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(np.diff(path.s), 0.1, atol=1e-9)
    np.testing.assert_allclose(path.curvature, 0.0, atol=1e-9)
    cfg = PursuitConfig()
    assert path.speed.max() == pytest.approx(cfg.cruise_speed)
    assert path.speed[-1] == 0.0
    # Braking at decel: v^2 = 2 a d near the goal.
    near = path.s[-1] - path.s < 0.5
    np.testing.assert_allclose(
        path.speed[near], np.sqrt(2 * cfg.decel * (path.s[-1] - path.s[near])), atol=1e-9
    )


def test_circle_curvature_and_bend_speed():
    r = 8.0
    a = np.linspace(0.0, math.pi, 400)
    xy = np.column_stack([r * np.cos(a), r * np.sin(a)])  # counter-clockwise: left turn
    cfg = PursuitConfig(cruise_speed=2.0)
    path = smooth_path(xy, config=cfg)
    mid = slice(len(path.s) // 4, 3 * len(path.s) // 4)
    # Gaussian smoothing along the arc shrinks the radius by exp(-sigma^2 / 2 r^2), < 1 %.
    np.testing.assert_allclose(path.curvature[mid], 1.0 / r, rtol=1.5e-2)
    np.testing.assert_allclose(path.speed[mid], math.sqrt(cfg.lateral_accel * r), rtol=1e-2)


def test_smoothing_rounds_a_corner_but_keeps_the_ends():
    xy = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])
    path = smooth_path(xy)
    np.testing.assert_allclose(path.xyz[[0, -1], :2], xy[[0, -1]], atol=1e-9)
    corner = np.argmin(np.hypot(*(path.xyz[:, :2] - [10.0, 0.0]).T))
    # The corner is cut (it lies inside), and the bend is a left turn of bounded curvature.
    assert 0.1 < np.hypot(*(path.xyz[corner, :2] - [10.0, 0.0])) < 1.0
    assert path.curvature[corner] > 0.3
    assert path.speed[corner] < 0.5 * PursuitConfig().cruise_speed


def test_path_is_lifted_onto_the_terrain():
    rows, cols = np.mgrid[0:20, 0:20]
    world = World(0.3 * cols + 0.1 * rows, resolution=0.5)
    path = smooth_path(np.array([[1.0, 1.0], [8.0, 6.0]]), world)
    np.testing.assert_allclose(path.xyz[:, 2], world.height_at(path.xyz[:, :2]))


@pytest.mark.parametrize(
    "bad", [np.zeros((1, 2)), np.zeros((3, 3)), [[0.0, 0.0], [np.nan, 1.0]], "path"]
)
def test_bad_paths_are_rejected(bad):
    with pytest.raises(InputError, match="path_xy"):
        smooth_path(bad)


def test_config_validation_names_the_field():
    with pytest.raises(InputError, match="cruise_speed"):
        PursuitConfig(cruise_speed=0.0)
    with pytest.raises(InputError, match="smoothing"):
        PursuitConfig(smoothing=-1.0)


def test_diff_drive_exact_values():
    left, right = diff_drive(0.5, 0.2, PursuitConfig(skid_factor=2.0))
    half = 0.5 * 0.2 * C.TRACK * 2.0
    assert left == pytest.approx((0.5 - half) / C.WHEEL_RADIUS)
    assert right == pytest.approx((0.5 + half) / C.WHEEL_RADIUS)


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-3.0, 3.0, allow_nan=False),
    st.floats(-5.0, 5.0, allow_nan=False),
    st.floats(0.5, 8.0, allow_nan=False),
)
def test_diff_drive_saturates_without_changing_the_turn(speed, yaw_rate, skid):
    cfg = PursuitConfig(skid_factor=skid)
    left, right = diff_drive(speed, yaw_rate, cfg)
    assert max(abs(left), abs(right)) <= C.MAX_WHEEL_SPEED + 1e-9
    # The ratio of body speed to yaw rate (the turning radius) is kept.
    v = 0.5 * (left + right) * C.WHEEL_RADIUS
    w = (right - left) * C.WHEEL_RADIUS / (C.TRACK * skid)
    assert v * yaw_rate == pytest.approx(w * speed, abs=1e-9)


def _pursuit():
    return PurePursuit(smooth_path(np.array([[0.0, 0.0], [20.0, 0.0]])))


def test_pursuit_drives_straight_on_the_path():
    left, right = _pursuit().command(5.0, 0.0, 0.0, 1.0)
    assert left == pytest.approx(right)
    assert left == pytest.approx(PursuitConfig().cruise_speed / C.WHEEL_RADIUS)


def test_pursuit_steers_back_towards_the_path():
    left, right = _pursuit().command(5.0, 1.0, 0.0, 1.0)  # left of the path: turn right
    assert left > right > 0
    left, right = _pursuit().command(5.0, -1.0, 0.0, 1.0)  # right of it: turn left
    assert right > left > 0


def test_pursuit_turns_on_the_spot_when_facing_away():
    left, right = _pursuit().command(5.0, 0.0, math.pi, 0.0)
    assert left == pytest.approx(-right)
    assert abs(left) > 0


def test_pursuit_progress_follows_the_robot_in_order():
    xy = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 2.0], [0.0, 2.0]])  # a hairpin
    pursuit = PurePursuit(smooth_path(xy, config=PursuitConfig(smoothing=0.0)))
    progress = []
    for x in np.arange(0.0, 10.0, 0.05):
        pursuit.command(x, 0.0, 0.0, 1.0)
        progress.append(pursuit.progress)
    # The return leg passes 2 m away; the tracker must not jump onto it.
    assert np.all(np.diff(progress) >= 0)
    assert progress[-1] == pytest.approx(9.95, abs=0.11)
