import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import cga
from learch.errors import InputError
from learch.terrain.annotate import Annotations, AnnotatorNoise, annotate
from learch.terrain.cells import surface_layers
from learch.terrain.features import (
    DOMINANT_SLOPE,
    FEATURE_SPACES,
    Normalizer,
    compute_features,
    feature_entities,
    feature_names,
    n_features,
)
from learch.world.generate import generate_world
from learch.world.world import World


def _annotations(shape=(2, 3), **fields) -> Annotations:
    r, c = shape
    base = {
        "vegetation": np.zeros(shape),
        "rubble": np.zeros(shape),
        "slope": np.zeros(shape),
        "plane_normal": np.broadcast_to([0.0, 0.0, 1.0], (r, c, 3)).copy(),
        "plane_d": np.zeros(shape),
        "veg_center": np.zeros((r, c, 3)),
        "veg_radius": np.zeros(shape),
        "rubble_center": np.zeros((r, c, 3)),
        "rubble_radius": np.zeros(shape),
    }
    base.update(fields)
    return Annotations(**base)


def _translated(w: World, shift=(123.25, -56.5), dz=42.0) -> World:
    shift = np.asarray(shift)
    return w.replace(
        elevation=w.elevation + dz,
        origin=tuple(np.add(w.origin, shift)),
        rock_xy=w.rock_xy + shift,
        plant_xy=w.plant_xy + shift,
    )


def test_names_and_sizes():
    assert FEATURE_SPACES == ("hybrid", "geometric5", "geometric")
    for space, n in zip(FEATURE_SPACES, (3, 5, 14), strict=True):
        assert n_features(space) == n == len(feature_names(space))
        assert len(set(feature_names(space))) == n
    with pytest.raises(InputError, match="space"):
        n_features("sift")


def test_hybrid_is_exactly_the_papers_h():
    w = generate_world(3, size_m=60.0)
    a = annotate(w)
    f = compute_features(a, "hybrid")
    assert f.shape == (*a.shape, 3) and f.dtype == np.float64
    np.testing.assert_array_equal(f[..., 0], a.vegetation)
    np.testing.assert_array_equal(f[..., 1], a.rubble)
    np.testing.assert_array_equal(f[..., 2], a.slope)


@settings(max_examples=25, deadline=None)
@given(
    center=st.tuples(*[st.floats(-3.0, 3.0, allow_nan=False)] * 3),
    radius=st.floats(0.0, 4.0, allow_nan=False),
)
def test_known_spheres_come_back_through_sphere_params(center, radius):
    c = np.broadcast_to(np.array(center), (2, 3, 3))
    r = np.full((2, 3), radius)
    a = _annotations(veg_center=c, veg_radius=r, rubble_center=-c, rubble_radius=r / 2)
    f = compute_features(a, "geometric")
    ent = feature_entities(f, "geometric")
    vc, vr = cga.sphere_params(ent["vegetation"])
    rc, rr = cga.sphere_params(ent["rubble"])
    # Compare rho^2, which the entity holds; sqrt turns a 1e-16 rounding into 1e-8 near 0.
    np.testing.assert_allclose(np.sign(vr) * vr**2, radius**2, atol=1e-12)
    np.testing.assert_allclose(vc, c, atol=1e-12)
    np.testing.assert_allclose(np.sign(rr) * rr**2, radius**2 / 4, atol=1e-12)
    np.testing.assert_allclose(rc, -c, atol=1e-12)
    # The raw coefficients are the paper's s = c + 1/2 (|c|^2 - r^2) e_inf + e0.
    np.testing.assert_allclose(f[0, 0, 4:7], center, atol=1e-12)
    np.testing.assert_allclose(
        f[0, 0, 7], 0.5 * (np.dot(center, center) - radius**2), rtol=1e-12, atol=1e-12
    )
    assert f[0, 0, 8] == pytest.approx(1.0)


@settings(max_examples=25, deadline=None)
@given(
    tilt=st.floats(0.0, 1.4, allow_nan=False),
    azimuth=st.floats(-np.pi, np.pi, allow_nan=False),
)
def test_known_planes_come_back_through_plane_params(tilt, azimuth):
    xs = (np.arange(16) + 0.5) * 0.5
    x, y = np.meshgrid(xs, xs)
    g = np.tan(tilt)
    w = World(elevation=g * (np.cos(azimuth) * x + np.sin(azimuth) * y), resolution=0.5)
    a = annotate(w, cell_size=4.0)
    normal, d = cga.plane_params(
        feature_entities(compute_features(a, "geometric"), "geometric")["plane"]
    )
    expected = np.array([-g * np.cos(azimuth), -g * np.sin(azimuth), 1.0]) / np.sqrt(1 + g * g)
    np.testing.assert_allclose(normal, np.broadcast_to(expected, normal.shape), atol=1e-9)
    np.testing.assert_allclose(d, 0.0, atol=1e-9)
    np.testing.assert_allclose(np.arccos(normal[..., 2]), tilt, atol=1e-6)


def test_world_sphere_from_a_plant_and_a_rock():
    w = World(
        elevation=np.zeros((8, 16)),
        plant_xy=[[2.0, 2.0]],
        plant_radius=[1.0],
        plant_height=[2.0],
        plant_density=[0.5],
        rock_xy=[[6.25, 2.25]],  # on a sample centre: a symmetric rasterisation
        rock_radius=[0.8],
        rock_height=[0.6],
        rock_seed=[3],
    )
    ent = feature_entities(compute_features(annotate(w), "geometric"), "geometric")
    _, veg_r = cga.sphere_params(ent["vegetation"])
    assert veg_r[0, 0] == pytest.approx((3 * 3.0 / (4 * np.pi)) ** (1 / 3))
    centre, rock_r = cga.sphere_params(ent["rubble"])
    # The rock mass: the volume of the rasterised rock columns in cell (0, 1), half its height up.
    columns = surface_layers(w).rock_height[:, 8:]
    volume = columns.sum() * 0.25
    assert rock_r[0, 1] == pytest.approx((3 * volume / (4 * np.pi)) ** (1 / 3))
    np.testing.assert_allclose(centre[0, 1], [0.25, 0.25, 0.3], atol=1e-12)
    assert rock_r[0, 0] == 0.0 and veg_r[0, 1] == 0.0


def test_geometric5_picks_the_dominant_entity():
    steep = DOMINANT_SLOPE + 0.1
    n_steep = [np.sin(steep), 0.0, np.cos(steep)]
    normals = np.array([[[0, 0, 1.0], n_steep, [0, 0, 1.0], [0, 0, 1.0]]])
    a = _annotations(
        shape=(1, 4),
        slope=np.array([[0.0, steep, 0.0, 0.0]]),
        plane_normal=normals,
        rubble=np.array([[0.0, 1.0, 1.0, 0.0]]),
        rubble_center=np.array([[[0, 0, 0], [0, 0, 0.1], [0.2, 0.1, -0.3], [0, 0, 0]]]),
        rubble_radius=np.array([[0.0, 0.5, 0.7, 0.0]]),
        vegetation=np.array([[0.1, 0.9, 0.9, 0.6]]),
        veg_center=np.array([[[0, 0, 0.2], [0, 0, 1.0], [0, 0, 1.0], [0.3, -0.2, 1.5]]]),
        veg_radius=np.array([[0.3, 1.0, 1.0, 1.2]]),
    )
    f = compute_features(a, "geometric5")
    ent = feature_entities(f, "geometric5")["entity"]
    assert f.shape == (1, 4, 5)
    # Cell 0: gentle and sparse -> the flat plane e3. Cell 1: steep -> its plane.
    np.testing.assert_allclose(f[0, 0], [0, 0, 1, 0, 0], atol=1e-15)
    n, _ = cga.plane_params(ent[0, 1])
    np.testing.assert_allclose(n, n_steep, atol=1e-12)
    # Cell 2: rubble over vegetation -> the rubble sphere. Cell 3: the vegetation sphere.
    c2, r2 = cga.sphere_params(ent[0, 2])
    np.testing.assert_allclose([*c2, r2], [0.2, 0.1, -0.3, 0.7], atol=1e-12)
    c3, r3 = cga.sphere_params(ent[0, 3])
    np.testing.assert_allclose([*c3, r3], [0.3, -0.2, 1.5, 1.2], atol=1e-12)


@pytest.mark.parametrize("space", FEATURE_SPACES)
def test_translating_the_world_leaves_features_unchanged(space):
    w = generate_world(6, size_m=60.0, kind="mixed")
    f0 = compute_features(annotate(w), space)
    f1 = compute_features(annotate(_translated(w)), space)
    np.testing.assert_allclose(f1, f0, atol=1e-9)
    assert np.all(np.isfinite(f0))


def test_noisy_annotations_give_finite_features():
    w = generate_world(2, size_m=60.0)
    a = annotate(w, noise=AnnotatorNoise(), seed=3)
    for space in FEATURE_SPACES:
        f = compute_features(a, space)
        assert f.shape == (*a.shape, n_features(space)) and np.all(np.isfinite(f))


def test_normalizer_fits_training_data_only_and_round_trips():
    train = [
        compute_features(annotate(generate_world(s, size_m=60.0)), "geometric") for s in (0, 1)
    ]
    test = compute_features(annotate(generate_world(9, size_m=60.0)), "geometric")
    norm = Normalizer.fit(train, space="geometric")
    stacked = np.concatenate([t.reshape(-1, 14) for t in train])
    np.testing.assert_allclose(norm.mean, stacked.mean(axis=0))
    z = norm.apply(np.concatenate(train, axis=0))
    varying = stacked.std(axis=0) > 1e-9
    np.testing.assert_allclose(z.reshape(-1, 14).mean(axis=0), 0.0, atol=1e-9)
    np.testing.assert_allclose(z.reshape(-1, 14).std(axis=0)[varying], 1.0, atol=1e-9)
    # Constant coefficients (the spheres' e0, the plane's d) pass through as 0.
    assert not varying[3] and not varying[8] and not varying[13]
    np.testing.assert_allclose(z[..., ~varying], 0.0, atol=1e-12)
    # The statistics do not move when test data are normalised.
    assert norm.apply(test).shape == test.shape
    back = Normalizer.from_dict(json.loads(json.dumps(norm.to_dict())))
    assert back == norm
    np.testing.assert_array_equal(back.apply(test), norm.apply(test))


def test_normalizer_hand_checked_and_bad_inputs():
    n = Normalizer.fit([np.array([[0.0, 5.0], [2.0, 5.0]]), np.array([[1.0, 5.0]])])
    assert n.mean == (1.0, 5.0) and n.scale == pytest.approx((np.sqrt(2 / 3), 1.0))
    np.testing.assert_allclose(n.apply(np.array([2.0, 6.0])), [np.sqrt(1.5), 1.0])
    with pytest.raises(InputError, match="expects 2 features"):
        n.apply(np.zeros((4, 3)))
    with pytest.raises(InputError, match="mean"):
        Normalizer.from_dict({"scale": [1.0]})
    with pytest.raises(InputError, match="scale"):
        Normalizer((0.0,), (0.0,))
    with pytest.raises(InputError, match="hybrid"):
        Normalizer((0.0, 1.0), (1.0, 1.0), space="hybrid")
    with pytest.raises(InputError, match="finite"):
        Normalizer.fit([np.array([[np.nan, 1.0]])])
    with pytest.raises(InputError, match="differ"):
        Normalizer.fit([np.zeros((2, 3)), np.zeros((2, 4))])


def test_feature_entities_rejects_hybrid():
    with pytest.raises(InputError, match="geometric"):
        feature_entities(np.zeros((2, 2, 3)), "hybrid")
