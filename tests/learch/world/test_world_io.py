import numpy as np
import pytest

from learch.errors import FormatError, InputError
from learch.fileio import atomic_write, load_npz, save_npz
from learch.world.world import World, load_world, save_world


def _world():
    rng = np.random.default_rng(0)
    return World(
        elevation=rng.normal(size=(8, 10)),
        resolution=0.5,
        origin=(3.0, -2.0),
        rock_xy=[[1.0, 1.0], [2.0, 2.0]],
        rock_radius=[0.3, 0.5],
        rock_height=[0.2, 0.9],
        rock_seed=[1, 2],
        plant_xy=[[3.0, 1.0]],
        plant_radius=[1.0],
        plant_height=[2.0],
        plant_density=[0.7],
        world_id="t",
    )


def test_world_round_trip(tmp_path):
    w = _world()
    save_world(w, tmp_path / "w.npz")
    back = load_world(tmp_path / "w.npz")
    assert back.world_id == "t" and back.origin == (3.0, -2.0) and back.resolution == 0.5
    np.testing.assert_array_equal(back.elevation, w.elevation)
    np.testing.assert_array_equal(back.rock_seed, w.rock_seed)
    np.testing.assert_array_equal(back.plant_density, w.plant_density)
    assert back.size_m == (5.0, 4.0)


def test_height_at_sample_centres_is_exact():
    w = _world()
    r, c = 3, 4
    x = w.origin[0] + (c + 0.5) * w.resolution
    y = w.origin[1] + (r + 0.5) * w.resolution
    assert w.height_at(np.array([x, y])) == pytest.approx(w.elevation[r, c])


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("elevation", np.full((4, 4), np.nan), "NaN"),
        ("rock_radius", [-0.3, 0.5], "rock_radius"),
        ("rock_height", [0.3], "rock_height"),
        ("plant_density", [1.5], "plant_density"),
        ("grass", np.zeros((3, 3)), "grass"),
        ("resolution", -1.0, "resolution"),
    ],
)
def test_world_rejects_bad_fields(field, value, match):
    kwargs = {
        f: getattr(_world(), f)
        for f in (
            "elevation",
            "rock_xy",
            "rock_radius",
            "rock_height",
            "rock_seed",
            "plant_xy",
            "plant_radius",
            "plant_height",
            "plant_density",
        )
    }
    kwargs[field] = value
    with pytest.raises(InputError, match=match):
        World(**kwargs)


def test_unknown_version_and_corrupt_file(tmp_path):
    save_npz(
        tmp_path / "v.npz",
        {"elevation": np.zeros((2, 2))},
        {"format": "roughnav.world", "version": 99},
    )
    with pytest.raises(FormatError, match="version"):
        load_world(tmp_path / "v.npz")
    good = tmp_path / "w.npz"
    save_world(_world(), good)
    (tmp_path / "cut.npz").write_bytes(good.read_bytes()[:100])
    with pytest.raises(FormatError, match=r"cut\.npz"):
        load_world(tmp_path / "cut.npz")
    with pytest.raises(InputError, match="does not exist"):
        load_world(tmp_path / "missing.npz")


def test_atomic_write_keeps_old_file_on_failure(tmp_path):
    target = tmp_path / "a.txt"
    target.write_text("good")
    with pytest.raises(RuntimeError), atomic_write(target, "w") as fh:
        fh.write("partial")
        raise RuntimeError("boom")
    assert target.read_text() == "good"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_npz_metadata_round_trip(tmp_path):
    save_npz(tmp_path / "m.npz", {"a": np.arange(3)}, {"k": [1, 2]})
    arrays, meta = load_npz(tmp_path / "m.npz")
    assert meta == {"k": [1, 2]} and arrays["a"].tolist() == [0, 1, 2]
