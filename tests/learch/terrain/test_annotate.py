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


def _ravine(wall_deg: float, bottom_x: float, n: int = 8, res: float = 0.5) -> World:
    """One row of 4 m cells across a V-shaped ravine running north, its bottom at ``bottom_x``."""
    x = (np.arange(2 * n) + 0.5) * res
    z = np.tan(np.radians(wall_deg)) * np.abs(x - bottom_x)
    return World(elevation=np.repeat(z[None, :], n, axis=0), resolution=res)


@pytest.mark.parametrize("scale", ["robot", "cell"])
@pytest.mark.parametrize("tilt", [0.0, 5.0, 17.5, 30.0, 45.0, 60.0, 80.0])
@pytest.mark.parametrize("azimuth", [0.0, 37.0, 135.0, 270.0])
def test_slope_of_a_tilted_plane_equals_the_tilt(tilt, azimuth, scale):
    a = annotate(_tilted(tilt, azimuth), cell_size=4.0, slope_scale=scale)
    assert a.slope_scale == scale
    assert a.shape == (4, 4)
    np.testing.assert_allclose(np.degrees(a.slope), tilt, atol=1e-9)
    # The normal leans away from the uphill direction.
    n = a.plane_normal[0, 0]
    np.testing.assert_allclose(np.degrees(np.arccos(n[2])), tilt, atol=1e-6)
    if tilt > 0:
        uphill = np.degrees(np.arctan2(-n[1], -n[0])) % 360
        assert uphill == pytest.approx(azimuth % 360, abs=1e-6)


@pytest.mark.parametrize("tilt", [3.0, 30.0, 70.0])
def test_a_planar_incline_codes_alike_at_both_scales(tilt):
    w = _tilted(tilt, 120.0)
    robot, cell = annotate(w, slope_scale="robot"), annotate(w, slope_scale="cell")
    np.testing.assert_allclose(robot.slope, cell.slope, atol=1e-9)
    np.testing.assert_allclose(robot.plane_normal, cell.plane_normal, atol=1e-9)
    np.testing.assert_array_equal(robot.plane_d, cell.plane_d)


def test_a_ravine_cell_is_level_to_the_cell_and_steep_to_the_robot():
    w = _ravine(40.0, bottom_x=2.0)  # the bottom in the middle of the western cell
    cell, robot = annotate(w, slope_scale="cell"), annotate(w, slope_scale="robot")
    assert np.degrees(cell.slope[0, 0]) == pytest.approx(0.0, abs=1e-9)
    assert np.degrees(robot.slope[0, 0]) == pytest.approx(40.0, abs=1e-9)
    # The fitted plane is level: the tilted plane leans towards +x, still through the centroid.
    lean = np.radians(40.0)
    want = [np.sin(lean), 0, np.cos(lean)]
    np.testing.assert_allclose(robot.plane_normal[0, 0], want, atol=1e-12)
    assert robot.plane_d[0, 0] == cell.plane_d[0, 0]
    # The eastern cell is one wall, a plane: both codings give its angle.
    assert np.degrees(cell.slope[0, 1]) == pytest.approx(40.0, abs=1e-9)
    assert np.degrees(robot.slope[0, 1]) == pytest.approx(40.0, abs=1e-9)


def test_the_tilted_plane_keeps_the_fitted_downhill_azimuth():
    # Off-centre: most of the cell is the eastern wall, so the fitted plane rises to the east.
    w = _ravine(35.0, bottom_x=1.25)
    cell, robot = annotate(w, slope_scale="cell"), annotate(w, slope_scale="robot")
    assert 0 < np.degrees(cell.slope[0, 0]) < 30 and cell.plane_normal[0, 0, 0] < 0
    assert np.degrees(robot.slope[0, 0]) == pytest.approx(35.0, abs=1e-9)
    n = robot.plane_normal[0, 0]
    assert abs(n[1]) < 1e-12  # still due west, downhill
    want = [-np.sin(np.radians(35.0)), 0.0, np.cos(np.radians(35.0))]
    np.testing.assert_allclose(n, want, atol=1e-12)


def test_robot_coding_of_a_generated_world_is_the_steepest_sample():
    w = generate_world(3, size_m=60.0, kind="mixed")
    a, s = annotate(w, slope_scale="robot"), cell_stats(w)
    np.testing.assert_array_equal(a.slope, s.slope_max)
    n = a.plane_normal
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-12)
    assert np.all(n[..., 2] > 0)
    np.testing.assert_allclose(np.arctan2(np.hypot(n[..., 0], n[..., 1]), n[..., 2]), a.slope)
    # Same horizontal direction as the fitted normal: parallel and pointing the same way.
    f = s.plane_normal
    cross = n[..., 0] * f[..., 1] - n[..., 1] * f[..., 0]
    np.testing.assert_allclose(cross, 0.0, atol=1e-12)
    assert np.all(n[..., 0] * f[..., 0] + n[..., 1] * f[..., 1] >= 0)
    np.testing.assert_array_equal(a.plane_d, s.plane_d)
    assert np.mean(a.slope > s.slope + np.radians(1.0)) > 0.5  # the steepest sample is steeper


def test_noise_acts_alike_on_both_codings():
    w = generate_world(2, size_m=40.0, kind="slopes")
    noise = AnnotatorNoise(slope_step=0.0)
    coded = {s: (annotate(w, slope_scale=s), annotate(w, noise=noise, seed=4, slope_scale=s))
             for s in ("robot", "cell")}  # fmt: skip
    (robot, noisy_robot), (cell, noisy_cell) = coded["robot"], coded["cell"]
    for name in ("vegetation", "rubble", "veg_center", "veg_radius", "rubble_radius"):
        np.testing.assert_array_equal(getattr(noisy_robot, name), getattr(noisy_cell, name))
    steep = (robot.slope > 0.3) & (cell.slope > 0.3)  # no error reaches 0 and flips its sign
    assert steep.sum() > 5
    np.testing.assert_allclose(
        (noisy_robot.slope - robot.slope)[steep], (noisy_cell.slope - cell.slope)[steep]
    )
    n = noisy_robot.plane_normal
    np.testing.assert_allclose(np.arccos(n[..., 2]), noisy_robot.slope, atol=1e-9)
    azimuth = np.arctan2(n[..., 1], n[..., 0])
    clean = np.arctan2(robot.plane_normal[..., 1], robot.plane_normal[..., 0])
    np.testing.assert_allclose(azimuth[steep], clean[steep], atol=1e-9)


def test_an_unknown_slope_scale_is_refused():
    w = World(elevation=np.zeros((8, 8)))
    with pytest.raises(InputError, match=r"slope_scale must be one of robot, cell, got 'plane'"):
        annotate(w, slope_scale="plane")
    a = annotate(w)
    fields = {name: getattr(a, name) for name in ("vegetation", "rubble", "slope", "plane_normal")}
    fields.update({n: getattr(a, n) for n in ("plane_d", "veg_center", "veg_radius")})
    fields.update(rubble_center=a.rubble_center, rubble_radius=a.rubble_radius)
    with pytest.raises(InputError, match=r"Annotations\.slope_scale"):
        Annotations(**fields, slope_scale="Robot")


def test_codes_follow_the_cell_statistics():
    w = generate_world(3, size_m=60.0, kind="mixed")
    a, s = annotate(w, slope_scale="cell"), cell_stats(w)
    assert annotate(w).slope_scale == "robot"  # the default
    np.testing.assert_array_equal(a.vegetation, s.veg_density)
    np.testing.assert_array_equal(a.slope, s.slope)
    np.testing.assert_array_equal(a.plane_normal, s.plane_normal)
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


@pytest.mark.parametrize("scale", ["robot", "cell"])
def test_annotations_round_trip(tmp_path, scale):
    w = generate_world(2, size_m=40.0)
    a = annotate(w, noise=AnnotatorNoise(), seed=1, slope_scale=scale)
    save_annotations(a, tmp_path / "a.npz")
    b = load_annotations(tmp_path / "a.npz")
    assert (b.world_id, b.cell_size, b.origin) == (a.world_id, a.cell_size, a.origin)
    assert b.slope_scale == scale
    for name in ("vegetation", "rubble", "slope", "plane_normal", "veg_center", "rubble_radius"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_annotation_files_without_a_slope_scale_load_as_cell(tmp_path):
    from learch.fileio import load_npz

    save_annotations(annotate(World(elevation=np.zeros((8, 8)))), tmp_path / "a.npz")
    arrays, meta = load_npz(tmp_path / "a.npz")
    assert meta["slope_scale"] == "robot"
    del meta["slope_scale"]
    save_npz(tmp_path / "old.npz", arrays, meta)
    assert load_annotations(tmp_path / "old.npz").slope_scale == "cell"
    for bad in ("Robot", 1, None):
        save_npz(tmp_path / "bad.npz", arrays, {**meta, "slope_scale": bad})
        with pytest.raises(FormatError, match=r"bad.npz: field slope_scale: must be one of"):
            load_annotations(tmp_path / "bad.npz")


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
