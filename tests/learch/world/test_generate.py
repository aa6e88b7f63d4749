import dataclasses

import numpy as np
import pytest

from learch.errors import InputError
from learch.names import WORLD_KINDS
from learch.terrain.cells import cell_stats
from learch.world.generate import PRESETS, TerrainConfig, generate_world, preset
from learch.world.world import World, load_world, save_world


def _arrays(world: World) -> dict[str, np.ndarray]:
    return {
        f.name: getattr(world, f.name)
        for f in dataclasses.fields(world)
        if isinstance(getattr(world, f.name), np.ndarray)
    }


def _sample_slope_deg(world: World) -> np.ndarray:
    gy, gx = np.gradient(world.elevation, world.resolution)
    return np.degrees(np.arctan(np.hypot(gx, gy)))


@pytest.mark.parametrize("kind", WORLD_KINDS)
def test_same_seed_same_world_and_id(kind):
    a, b = generate_world(7, size_m=60.0, kind=kind), generate_world(7, size_m=60.0, kind=kind)
    assert a.world_id == b.world_id == f"{kind}-7"
    for name, value in _arrays(a).items():
        np.testing.assert_array_equal(value, getattr(b, name), err_msg=name)
    c = generate_world(8, size_m=60.0, kind=kind)
    assert not np.array_equal(a.elevation, c.elevation)


def test_shape_and_origin():
    w = generate_world(0)
    assert w.shape == (400, 400) and w.resolution == 0.5 and w.origin == (0.0, 0.0)
    assert w.size_m == (200.0, 200.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_flat_preset_is_flat_and_bare(seed):
    w = generate_world(seed, kind="flat")
    assert _sample_slope_deg(w).max() < 2.0
    assert np.degrees(cell_stats(w).slope).max() < 2.0
    assert len(w.rock_xy) == 0 and len(w.plant_xy) == 0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_slopes_preset_reaches_steep_slopes(seed):
    w = generate_world(seed, kind="slopes")
    cell_deg = np.degrees(cell_stats(w, 4.0).slope)
    # Both scales: 4 m cell planes and 0.5 m samples reach beyond 35 and 45 degrees.
    assert cell_deg.max() > 45.0 and _sample_slope_deg(w).max() > 45.0
    assert np.mean(cell_deg > 35.0) > 0.03
    assert cell_deg.min() < 2.0  # spans from (nearly) 0


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_mixed_preset_has_a_good_mix(seed):
    w = generate_world(seed, kind="mixed")
    stats = cell_stats(w, 4.0)
    deg = np.degrees(stats.slope)
    assert np.mean(deg < 25.0) > 0.85  # mostly traversable
    assert np.mean(deg > 35.0) > 0.01  # some impassable steep parts
    assert np.degrees(stats.slope_max).max() > 45.0
    assert np.mean(stats.rock_height_max >= 0.3) > 0.01  # rubble fields
    assert np.mean(stats.veg_density * (stats.veg_height > 0.5) > 0.3) > 0.01  # patches
    assert len(w.rock_xy) > 100 and len(w.plant_xy) > 100


def test_rubble_preset_rock_sizes():
    w = generate_world(5, kind="rubble")
    assert len(w.rock_xy) > 300
    assert w.rock_height.min() >= 0.1 and w.rock_height.max() <= 1.2
    assert w.rock_radius.min() >= 0.1 and w.rock_radius.max() <= 1.2
    # Varied sizes: small and large rocks both present.
    assert np.mean(w.rock_height < 0.3) > 0.1 and np.mean(w.rock_height > 0.6) > 0.05
    assert np.all((w.rock_xy >= 0) & (w.rock_xy < 200.0))


def test_vegetation_density_and_height_vary_independently():
    density, height = [], []
    for seed in range(6):
        w = generate_world(seed, kind="vegetation")
        assert np.all((w.plant_xy >= 0) & (w.plant_xy < 200.0))
        density.append(w.plant_density)
        height.append(w.plant_height)
    density, height = np.concatenate(density), np.concatenate(height)
    assert density.min() >= 0.05 and density.max() <= 1.0
    assert np.ptp(density) > 0.6 and height.min() < 0.6 and height.max() > 4.0
    assert abs(np.corrcoef(density, np.log(height))[0, 1]) < 0.3


@pytest.mark.parametrize("kind", WORLD_KINDS)
def test_no_spikes_at_the_sample_scale(kind):
    for seed in range(3):
        z = generate_world(seed, kind=kind).elevation
        neighbours = (z[2:, 1:-1] + z[:-2, 1:-1] + z[1:-1, 2:] + z[1:-1, :-2]) / 4.0
        assert np.abs(z[1:-1, 1:-1] - neighbours).max() < 1.0


def test_round_trip_of_a_generated_world(tmp_path):
    w = generate_world(11, size_m=40.0, kind="mixed")
    save_world(w, tmp_path / "w.npz")
    back = load_world(tmp_path / "w.npz")
    assert back.world_id == "mixed-11"
    for name, value in _arrays(w).items():
        np.testing.assert_array_equal(value, getattr(back, name), err_msg=name)


def test_config_overrides_the_preset():
    bare = generate_world(2, size_m=40.0, kind="mixed", config=preset("flat"))
    assert len(bare.rock_xy) == 0 and _sample_slope_deg(bare).max() < 2.0
    assert PRESETS["mixed"] == TerrainConfig()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"kind": "moon"}, "kind"),
        ({"size_m": 10.25}, "size_m"),
        ({"size_m": -5.0}, "size_m"),
        ({"resolution": 0.0}, "resolution"),
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
    ],
)
def test_bad_arguments(kwargs, match):
    args = {"seed": 0, "size_m": 20.0, **kwargs}
    with pytest.raises(InputError, match=match):
        generate_world(**args)


def test_bad_config():
    with pytest.raises(InputError, match="grass_level"):
        TerrainConfig(grass_level=1.5)
    with pytest.raises(InputError, match="hill_wavelengths"):
        TerrainConfig(hill_wavelengths=(10.0, 5.0))
