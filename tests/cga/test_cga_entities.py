import numpy as np
import pytest
from cga_strategies import points
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import cga


def inner(a, b):
    return cga.lc(a, b)[..., 0]


def test_up_exact_small_case():
    X = cga.up([1.0, 2.0, 2.0])
    # x + ½|x|² e∞ + e0 with |x|² = 9: e4 = 4.5 - 0.5, e5 = 4.5 + 0.5.
    assert X.tolist() == [0.0, 1.0, 2.0, 2.0, 4.0, 5.0] + [0.0] * 26
    assert cga.up(np.zeros((2, 4, 3))).shape == (2, 4, 32)


@settings(max_examples=100, deadline=None)
@given(points, points)
def test_points_are_null_and_inner_is_half_squared_distance(x, y):
    X, Y = cga.up(x), cga.up(y)
    scale = 1.0 + np.dot(x, x) + np.dot(y, y)
    np.testing.assert_allclose(cga.gp(X, X), 0.0, atol=1e-12 * scale**2)
    assert inner(X, Y) == pytest.approx(-0.5 * np.sum((x - y) ** 2), abs=1e-11 * scale)
    einf = np.zeros(32)
    einf[4:6] = 1.0
    # X · e∞ = X4 - X5 = (½|x|² - ½) - (½|x|² + ½): -1 up to the rounding of ½|x|² ± ½.
    assert inner(X, einf) == pytest.approx(-1.0, rel=0, abs=4e-16 * scale)


@settings(max_examples=100, deadline=None)
@given(points)
def test_down_inverts_up(x):
    # Exact up to the division by X5 - X4, which is 1 within an ulp of ½|x|².
    np.testing.assert_allclose(cga.down(cga.up(x)), x, rtol=1e-15 * (1 + x @ x), atol=0)


@settings(max_examples=60, deadline=None)
@given(st.lists(points, min_size=5, max_size=5, unique_by=tuple))
def test_points_on_sphere_through(ps):
    p = np.array(ps)
    s = cga.sphere_through(*p[:4])
    # Skip near-degenerate (almost coplanar) quadruples, where s is almost zero.
    assume(np.abs(s[1:6]).max() > 1e-3 * (1 + np.abs(p).max()) ** 4)
    scale = np.abs(s).max() * (1 + np.abs(p).max()) ** 2
    np.testing.assert_allclose(inner(cga.up(p[:4]), s), 0.0, atol=1e-11 * scale)
    # Coplanar quadruples give a plane (s0 = 0); otherwise the points are at the radius.
    if abs(s[5] - s[4]) > 1e-6 * np.abs(s[1:6]).max():
        c, r = cga.sphere_params(s)
        np.testing.assert_allclose(np.linalg.norm(p[:4] - c, axis=-1), abs(r), rtol=1e-6)


def test_sphere_inside_outside_and_params():
    s = cga.sphere([1.0, 2.0, 3.0], 2.0)
    assert inner(cga.up([1.0, 2.0, 3.0]), s) == 2.0  # ½ρ² at the centre
    assert inner(cga.up([1.0, 2.0, 5.0]), s) == 0.0
    assert inner(cga.up([1.0, 2.0, 6.0]), s) < 0
    c, r = cga.sphere_params(-7.0 * s)
    assert c.tolist() == [1.0, 2.0, 3.0] and r == 2.0
    np.testing.assert_array_equal(cga.sphere([0.5, 0.0, 1.0], 0.0), cga.up([0.5, 0.0, 1.0]))
    # ρ² = s² / (s · e∞)².
    assert cga.gp(s, s)[0] == pytest.approx(4.0)


def test_plane_and_params():
    p = cga.plane([0.0, 0.0, 3.0], 1.5)
    assert p.tolist() == [0.0, 0.0, 0.0, 1.0, 1.5, 1.5] + [0.0] * 26
    assert inner(cga.up([7.0, -2.0, 4.0]), p) == 2.5  # n · x - d
    n, d = cga.plane_params(-2.0 * p)
    assert n.tolist() == [-0.0, -0.0, -1.0] and d == -1.5


def test_plane_through_small_case():
    p = cga.plane_through([0.0, 0.0, 2.0], [1.0, 0.0, 2.0], [0.0, 1.0, 2.0])
    assert p.tolist() == [0.0, 0.0, 0.0, -1.0, -2.0, -2.0] + [0.0] * 26


@settings(max_examples=60, deadline=None)
@given(st.lists(points, min_size=4, max_size=4))
def test_plane_through_contains_points(ps):
    p = np.array(ps)
    plane = cga.plane_through(p[0], p[1], p[2])
    assume(np.linalg.norm(plane[1:4]) > 1e-3 * (1 + np.abs(p).max()) ** 2)
    n, d = cga.plane_params(plane)
    np.testing.assert_allclose(p[:3] @ n - d, 0.0, atol=1e-9 * (1 + np.abs(p).max()))
    assert plane[5] - plane[4] == 0.0  # e0 coefficient


def test_line_circle_point_pair_contain_their_points():
    rng = np.random.default_rng(5)
    p = rng.standard_normal((3, 3))
    line = cga.line_through(p[0], p[1])
    mid = cga.up(0.3 * p[0] + 0.7 * p[1])
    for X in (cga.up(p[0]), cga.up(p[1]), mid):
        np.testing.assert_allclose(cga.lc(X, line), 0.0, atol=1e-12)
    assert np.abs(cga.lc(cga.up(p[2]), line)).max() > 1e-3
    assert np.array_equal(cga.grade(line, 2), line)
    circle = cga.circle_through(*p)
    for X in cga.up(p):
        np.testing.assert_allclose(cga.lc(X, circle), 0.0, atol=1e-12)
    pair = cga.point_pair(p[0], p[1])
    for X in cga.up(p[:2]):
        np.testing.assert_allclose(cga.lc(X, pair), 0.0, atol=1e-12)
    assert np.abs(cga.lc(mid, pair)).max() > 1e-3
    assert np.array_equal(cga.grade(pair, 3), pair)


def test_batched_entities_shapes():
    p = np.random.default_rng(2).standard_normal((4, 2, 3, 3))
    assert cga.sphere_through(p, p + 1, p * 2, p - 3).shape == (4, 2, 3, 32)
    c, r = cga.sphere_params(cga.sphere(p, np.ones((4, 2, 3))))
    np.testing.assert_allclose(c, p, rtol=1e-12, atol=1e-12)
    assert r.shape == (4, 2, 3)


def test_entities_reject_bad_input_naming_argument():
    with pytest.raises(ValueError, match=r"^x must have shape"):
        cga.up(np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"^x must be finite"):
        cga.up([0.0, np.nan, 1.0])
    with pytest.raises(ValueError, match=r"^p3 must have shape"):
        cga.sphere_through(np.zeros(3), np.zeros(3), np.zeros(2), np.zeros(3))
    with pytest.raises(ValueError, match=r"^radius must be >= 0"):
        cga.sphere([0.0, 0.0, 0.0], -1.0)
    with pytest.raises(ValueError, match=r"^normal must be nonzero"):
        cga.plane([0.0, 0.0, 0.0], 1.0)
    with pytest.raises(ValueError, match=r"^s must have shape"):
        cga.sphere_params(np.zeros(5))
    with pytest.raises(ValueError, match=r"^X must have X · e∞ != 0"):
        cga.down(cga.plane([0.0, 0.0, 1.0], 0.0))
