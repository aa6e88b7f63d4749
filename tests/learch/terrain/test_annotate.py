import numpy as np
import pytest

from learch.errors import FormatError, InputError
from learch.fileio import save_npz
from learch.terrain.annotate import (
    Annotations,
    AnnotatorNoise,
    annotate,
    load_annotations,
    save_annotations,
)
from learch.terrain.cells import cell_stats
from learch.world.generate import generate_world
from learch.world.world import World


def _tilted(tilt_deg: float, azimuth_deg: float, n: int = 32, res: float = 0.5) -> World:
    xs = (np.arange(n) + 0.5) * res
    x, y = np.meshgrid(xs, xs)
    t = np.tan(np.radians(tilt_deg))
    a, b = t * np.cos(np.radians(azimuth_deg)), t * np.sin(np.radians(azimuth_deg))
    return World(elevation=a * x + b * y - 10.0, resolution=res)


@pytest.mark.parametrize("tilt", [0.0, 5.0, 17.5, 30.0, 45.0, 60.0, 80.0])
@pytest.mark.parametrize("azimuth", [0.0, 37.0, 135.0, 270.0])
def test_slope_of_a_tilted_plane_equals_the_tilt(tilt, azimuth):
    a = annotate(_tilted(tilt, azimuth), cell_size=4.0)
    assert a.shape == (4, 4)
    np.testing.assert_allclose(np.degrees(a.slope), tilt, atol=1e-9)
    # The normal leans away from the uphill direction.
    n = a.plane_normal[0, 0]
    np.testing.assert_allclose(np.degrees(np.arccos(n[2])), tilt, atol=1e-6)
    if tilt > 0:
        uphill = np.degrees(np.arctan2(-n[1], -n[0])) % 360
        assert uphill == pytest.approx(azimuth % 360, abs=1e-6)


def test_codes_follow_the_cell_statistics():
    w = generate_world(3, size_m=60.0, kind="mixed")
    a, s = annotate(w), cell_stats(w)
    np.testing.assert_array_equal(a.vegetation, s.veg_density)
    np.testing.assert_array_equal(a.slope, s.slope)
    rubble = (s.rock_cover >= 0.03) | (s.rock_height_max >= 0.3)
    np.testing.assert_array_equal(a.rubble, rubble.astype(float))
    assert set(np.unique(a.rubble)) <= {0.0, 1.0}
    np.testing.assert_array_equal(a.rubble_radius[~rubble], 0.0)
    np.testing.assert_array_equal(a.rubble_radius[rubble], s.rubble_radius[rubble])
    assert a.world_id == "mixed-3" and a.cell_size == 4.0 and a.origin == (0.0, 0.0)


def test_small_sparse_rock_is_not_rubble_but_a_boulder_is():
    w = World(
        elevation=np.zeros((8, 16)),
        rock_xy=[[2.0, 2.0], [6.0, 2.0]],
        rock_radius=[0.1, 0.5],
        rock_height=[0.15, 0.6],
        rock_seed=[1, 2],
    )
    a = annotate(w, 4.0)
    assert a.rubble.tolist() == [[0.0, 1.0]]
    assert a.rubble_radius[0, 0] == 0.0 and a.rubble_radius[0, 1] > 0


def test_noise_is_seeded_quantised_and_consistent():
    w = generate_world(1, size_m=80.0, kind="mixed")
    noise = AnnotatorNoise()
    a1, a2 = annotate(w, noise=noise, seed=5), annotate(w, noise=noise, seed=5)
    b = annotate(w, noise=noise, seed=6)
    exact = annotate(w)
    for name in ("vegetation", "rubble", "slope", "veg_center", "rubble_radius"):
        np.testing.assert_array_equal(getattr(a1, name), getattr(a2, name))
    assert not np.array_equal(a1.vegetation, b.vegetation)
    steps = a1.vegetation / 0.1
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
    slope_steps = np.degrees(a1.slope) / 5.0
    np.testing.assert_allclose(slope_steps, np.round(slope_steps), atol=1e-9)
    assert a1.vegetation.min() >= 0 and a1.vegetation.max() <= 1
    flipped = np.mean(a1.rubble != exact.rubble)
    assert 0.02 < flipped < 0.09
    np.testing.assert_allclose(np.arccos(a1.plane_normal[..., 2]), a1.slope, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(a1.plane_normal, axis=-1), 1.0, atol=1e-12)
    # Where rubble is coded absent, there is no rubble sphere.
    assert np.all(a1.rubble_radius[a1.rubble == 0] == 0)
    assert np.all(a1.rubble_radius[a1.rubble == 1] > 0)
    err = np.abs(a1.vegetation - exact.vegetation)
    assert 0.03 < err.mean() < 0.15


def test_noise_rejects_bad_parameters():
    with pytest.raises(InputError, match="rubble_flip"):
        AnnotatorNoise(rubble_flip=1.5)
    with pytest.raises(InputError, match="slope_std"):
        AnnotatorNoise(slope_std=-0.1)


def test_annotations_round_trip(tmp_path):
    a = annotate(generate_world(2, size_m=40.0), noise=AnnotatorNoise(), seed=1)
    save_annotations(a, tmp_path / "a.npz")
    b = load_annotations(tmp_path / "a.npz")
    assert (b.world_id, b.cell_size, b.origin) == (a.world_id, a.cell_size, a.origin)
    for name in ("vegetation", "rubble", "slope", "plane_normal", "veg_center", "rubble_radius"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_annotations_bad_files(tmp_path):
    save_npz(tmp_path / "v.npz", {"slope": np.zeros((2, 2))}, {"format": "x", "version": 1})
    with pytest.raises(FormatError, match="format"):
        load_annotations(tmp_path / "v.npz")
    a = annotate(World(elevation=np.zeros((8, 8))))
    save_annotations(a, tmp_path / "a.npz")
    from learch.fileio import load_npz

    arrays, meta = load_npz(tmp_path / "a.npz")
    arrays["veg_radius"] = np.zeros((3, 3))
    save_npz(tmp_path / "s.npz", arrays, meta)
    with pytest.raises(FormatError, match="veg_radius"):
        load_annotations(tmp_path / "s.npz")


def test_annotations_validate_their_fields():
    a = annotate(World(elevation=np.zeros((8, 8))), cell_size=2.0)
    fields = {name: getattr(a, name) for name in ("slope", "plane_normal", "plane_d")}
    fields.update(
        vegetation=a.vegetation,
        rubble=a.rubble,
        veg_center=a.veg_center,
        veg_radius=a.veg_radius,
        rubble_center=a.rubble_center,
        rubble_radius=a.rubble_radius,
    )
    for name, bad, match in [
        ("vegetation", np.full((2, 2), 1.5), "vegetation"),
        ("rubble", np.full((2, 2), 0.5), "rubble"),
        ("veg_center", np.zeros((2, 2, 2)), "veg_center"),
        ("slope", np.full((2, 2), np.nan), "slope"),
        ("rubble_radius", np.full((2, 2), -1.0), "rubble_radius"),
    ]:
        with pytest.raises(InputError, match=match):
            Annotations(**{**fields, name: bad})
    assert not a.slope.flags.writeable
