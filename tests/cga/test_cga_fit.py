import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

import cga

G = np.eye(5)
G[3:, 3:] = [[0.0, -1.0], [-1.0, 0.0]]


def random_planes(rng, shape, k):
    n = rng.standard_normal((*shape, 3))
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    n *= np.where(n[..., 2:] < 0, -1.0, 1.0)  # fit_plane orients normals to +z
    d = rng.uniform(-5, 5, shape)
    u = rng.uniform(-3, 3, (*shape, k, 3))
    u -= np.einsum("...ki,...i->...k", u, n)[..., None] * n[..., None, :]
    return n, d, u + (d[..., None] * n)[..., None, :]


def cap_points(rng, shape, k, center, radius, half_angle):
    """Uniform points on a spherical cap around +z of polar half-angle ``half_angle``."""
    cos_t = rng.uniform(np.cos(half_angle), 1.0, (*shape, k))
    phi = rng.uniform(0, 2 * np.pi, (*shape, k))
    sin_t = np.sqrt(1 - cos_t**2)
    unit = np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t], -1)
    return center + radius * unit


def test_planes_exact_from_noiseless_points_batched():
    rng = np.random.default_rng(11)
    n, d, pts = random_planes(rng, (6, 5), 16)
    p = cga.fit_plane(pts)
    assert p.shape == (6, 5, 32)
    got_n, got_d = cga.plane_params(p)
    np.testing.assert_allclose(got_n, n, rtol=0, atol=1e-13)
    np.testing.assert_allclose(got_d, d, rtol=0, atol=1e-12)
    np.testing.assert_allclose(cga.gp(p, p)[..., 0], 1.0, atol=1e-14)  # π² = 1


def test_plane_fit_of_three_points_is_plane_through():
    rng = np.random.default_rng(3)
    p = rng.standard_normal((3, 3))
    n1, d1 = cga.plane_params(cga.fit_plane(p))
    n2, d2 = cga.plane_params(cga.plane_through(*p))
    sign = np.sign(n1 @ n2)
    np.testing.assert_allclose(n1, sign * n2, atol=1e-13)
    assert d1 == pytest.approx(sign * d2, abs=1e-13)


def test_plane_fit_small_case_and_orientation():
    pts = np.array([[0, 0, -1.0], [2, 0, -1.0], [0, 2, -1.0], [2, 2, -1.0], [1, 1, -1.0]])
    p = cga.fit_plane(pts)
    np.testing.assert_allclose(p[1:6], [0, 0, 1, -1, -1], atol=1e-15)
    vertical = np.array([[0, 0, 0.0], [0, 0, 1.0], [0, 1, 0.0], [0, 1, 1.0]])
    np.testing.assert_allclose(cga.plane_params(cga.fit_plane(vertical))[0], [1, 0, 0], atol=1e-15)


def test_spheres_exact_from_noiseless_points():
    rng = np.random.default_rng(5)
    # |c| stays within a few radii: s∞ = ½(|c|² - ρ²) s0 loses digits of ρ when |c| >> ρ.
    center = rng.uniform(-5, 5, (40, 1, 3))
    radius = rng.uniform(0.5, 10, (40, 1))
    pts = cap_points(rng, (40,), 16, center, radius[..., None], np.pi / 4)
    s = cga.fit_sphere(pts)
    c, r = cga.sphere_params(s)
    np.testing.assert_allclose(c, center[:, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(r, radius[:, 0], rtol=1e-9)
    np.testing.assert_allclose(cga.gp(s, s)[..., 0], 1.0, atol=1e-12)
    assert np.all(s[..., 5] - s[..., 4] > 0)  # s0 > 0: the inside is positive
    X = cga.up(center[:, 0])
    assert np.all(cga.lc(X, s)[..., 0] > 0)


def test_spheres_from_noisy_90_degree_cap_within_the_noise():
    rng = np.random.default_rng(17)
    center, radius, sigma = np.array([1.0, -2.0, 0.5]), 2.0, 0.01
    # A 90° cap (polar half-angle 45°), 1000 points with 1 cm noise, 50 draws.
    pts = cap_points(rng, (50,), 1000, center, radius, np.pi / 4)
    pts += rng.normal(0, sigma, pts.shape)
    c, r = cga.sphere_params(cga.fit_sphere(pts))
    assert np.abs(r - radius).max() < sigma
    assert np.linalg.norm(c - center, axis=-1).max() < sigma
    assert np.median(np.abs(r - radius)) < 0.3 * sigma
    # The fit explains the data down to the noise: geometric residuals have RMS ≈ sigma.
    resid = np.linalg.norm(pts - c[:, None, :], axis=-1) - r[:, None]
    assert np.sqrt(np.mean(resid**2)) == pytest.approx(sigma, rel=0.05)


def test_fits_are_independent_of_batch_blocking():
    rng = np.random.default_rng(31)
    pts = cap_points(rng, (2, 2060), 16, np.array([0.0, 1.0, 2.0]), 3.0, np.pi / 3)
    pts += rng.normal(0, 0.05, pts.shape)
    for fit in (cga.fit_sphere, cga.fit_plane):
        whole = fit(pts)  # 4120 sets: more than one block
        assert whole.shape == (2, 2060, 32)
        np.testing.assert_allclose(whole[1, -3:], fit(pts[1, -3:]), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(whole[0, :2], fit(pts[0, :2]), rtol=1e-12, atol=1e-12)


def test_sphere_fit_matches_scipy_generalised_eigensolver():
    rng = np.random.default_rng(23)
    pts = cap_points(rng, (8,), 16, np.array([0.3, 0.1, 4.0]), 1.5, np.pi / 3)
    pts += rng.normal(0, 0.05, pts.shape)
    ours = cga.fit_sphere(pts)
    for i in range(len(pts)):
        x = pts[i]
        w = np.column_stack([x, -np.ones(len(x)), -0.5 * np.sum(x * x, axis=1)])
        lam, vec = scipy.linalg.eig(w.T @ w, G)
        lam = lam.real
        quad = np.einsum("ij,ik,kj->j", vec.real, G, vec.real)
        j = np.argmin(np.where((quad > 0) & (lam > -1e-12), lam, np.inf))
        s = vec[:, j].real / np.sqrt(quad[j])
        s *= np.sign(s[4])
        want = np.array([s[0], s[1], s[2], s[3] - 0.5 * s[4], s[3] + 0.5 * s[4]])
        np.testing.assert_allclose(ours[i, 1:6], want, rtol=1e-7, atol=1e-9)


def test_sphere_fit_of_planar_points_tends_to_the_plane():
    rng = np.random.default_rng(29)
    n, d, pts = random_planes(rng, (4,), 16)
    s = cga.fit_sphere(pts)
    np.testing.assert_allclose(s[..., 5] - s[..., 4], 0.0, atol=1e-9)  # s0 ≈ 0
    got_n, got_d = cga.plane_params(s)
    sign = np.sign(np.einsum("...i,...i->...", got_n, n))
    np.testing.assert_allclose(got_n * sign[:, None], n, atol=1e-9)
    np.testing.assert_allclose(got_d * sign, d, atol=1e-8)


@pytest.mark.parametrize("func", [cga.fit_sphere, cga.fit_plane])
def test_degenerate_sets_give_a_finite_entity_through_the_points(func):
    same = np.full((16, 3), 2.0)
    line = np.outer(np.linspace(-1.0, 1.0, 16), [1.0, 2.0, 3.0]) + np.array([0.5, 0.0, 0.0])
    for pts in (same, line):
        s = func(pts)
        assert np.all(np.isfinite(s))
        np.testing.assert_allclose(cga.lc(cga.up(pts), s)[..., 0], 0.0, atol=1e-9)
        assert cga.gp(s, s)[0] == pytest.approx(1.0)


@pytest.mark.parametrize(("func", "minimum"), [(cga.fit_plane, 3), (cga.fit_sphere, 4)])
def test_fits_reject_bad_input_naming_argument(func, minimum):
    with pytest.raises(ValueError, match=r"^points must have shape \(\.\.\., K, 3\)"):
        func(np.zeros((5, 2)))
    with pytest.raises(ValueError, match=r"^points must have shape"):
        func(np.zeros(3))
    with pytest.raises(ValueError, match=f"^points must hold K >= {minimum} points"):
        func(np.zeros((2, minimum - 1, 3)))
    bad = np.zeros((minimum, 3))
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match=r"^points must be finite"):
        func(bad)


@settings(max_examples=40, deadline=None)
@given(sizes=st.lists(st.integers(0, 40), min_size=1, max_size=8), seed=st.integers(0, 2**32 - 1))
def test_grouped_plane_fit_is_the_plane_fit_of_each_group(sizes, seed):
    rng = np.random.default_rng(seed)
    group = rng.permutation(np.repeat(np.arange(len(sizes)), sizes))  # groups interleaved
    normal = rng.normal(size=3)
    pts = rng.normal(scale=5.0, size=(len(group), 3))
    pts -= np.outer(pts @ normal / (normal @ normal), normal) * 0.9  # flattened: a clear plane
    got = cga.fit_plane_groups(pts, group, len(sizes))
    for g, k in enumerate(sizes):
        if k < 3:
            assert not got[g].any()
            continue
        want = cga.fit_plane(pts[group == g])
        np.testing.assert_allclose(got[g], want, rtol=0, atol=1e-9 * (1 + np.abs(want).max()))


def test_grouped_plane_fit_rejects_bad_labels():
    pts = np.zeros((4, 3))
    with pytest.raises(ValueError, match=r"lie in \[0, 2\)"):
        cga.fit_plane_groups(pts, np.array([0, 1, 2, 0]), 2)
    with pytest.raises(ValueError, match="one integer label per point"):
        cga.fit_plane_groups(pts, np.array([0.0, 1, 1, 0]), 2)
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        cga.fit_plane_groups(np.zeros((4, 2)), np.zeros(4, int), 1)
    with pytest.raises(ValueError, match="number of groups"):
        cga.fit_plane_groups(pts, np.zeros(4, int), 2.5)
    with pytest.raises(ValueError, match="points must be finite"):
        cga.fit_plane_groups(np.full((4, 3), np.nan), np.zeros(4, int), 1)
    assert cga.fit_plane_groups(np.zeros((0, 3)), np.zeros(0, int), 0).shape == (0, 32)
