import matplotlib.cbook
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from learch.errors import InputError
from learch.terrain.annotate import RUBBLE_MIN_HEIGHT, annotate
from learch.terrain.annotation_io import CellCodes, codes_from_annotations
from learch.terrain.cells import cell_stats
from learch.world.dem import import_heightmap
from learch.world.generate import generate_world
from learch.world.realize import RealizeConfig, realize
from learch.world.world import World

JACKSBORO = matplotlib.cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False)


def _bare(world: World) -> World:
    return World(
        elevation=world.elevation,
        resolution=world.resolution,
        origin=world.origin,
        world_id=world.world_id,
        crs=world.crs,
    )


def _assert_codes_back(realised: World, codes: CellCodes, cell_size: float, slope) -> None:
    again = annotate(realised, cell_size)
    np.testing.assert_array_equal(again.rubble, codes.rubble)
    assert np.abs(again.vegetation - codes.vegetation).max() <= 0.05
    np.testing.assert_array_equal(again.slope, slope)


def test_round_trip_on_a_generated_world():
    world = generate_world(7, size_m=64.0, kind="mixed")
    truth = annotate(world, 4.0)
    assert truth.rubble.any() and truth.vegetation.max() > 0.3  # something to realise
    bare = _bare(world)
    codes = codes_from_annotations(truth)
    realised = realize(bare, codes, 4.0, seed=2)
    _assert_codes_back(realised, codes, 4.0, truth.slope)
    np.testing.assert_array_equal(realised.elevation, world.elevation)
    assert realised.world_id == world.world_id and len(realised.plant_xy) == 0
    # rocks stand only in rubble cells, wholly inside them
    cell = np.floor(realised.rock_xy / 4.0).astype(int)
    assert truth.rubble[cell[:, 1], cell[:, 0]].all()
    low = realised.rock_xy - realised.rock_radius[:, None]
    high = realised.rock_xy + realised.rock_radius[:, None]
    assert np.all(np.floor(low / 4.0) == cell) and np.all(high <= (cell + 1) * 4.0)
    # with plants: the canopy carries half of a cell's density, the grass the rest
    heights = np.where(truth.vegetation > 0.2, 2.0, np.nan)
    codes = CellCodes(truth.vegetation, truth.rubble, plant_height=heights)
    realised = realize(bare, codes, 4.0, seed=2)
    assert len(realised.plant_xy) == int((truth.vegetation > 0.2).sum())
    np.testing.assert_array_equal(realised.plant_height, 2.0)
    _assert_codes_back(realised, codes, 4.0, truth.slope)


def test_round_trip_on_the_imported_dem():
    dem = import_heightmap(JACKSBORO, resolution=50.0, crop_to=200.0)  # 4 x 4 samples per cell
    assert dem.shape == (616, 580) and len(dem.rock_xy) == 0
    slope = annotate(dem, 200.0).slope
    rng = np.random.default_rng(4)
    shape = slope.shape
    codes = CellCodes(
        vegetation=np.round(rng.random(shape), 2) * (rng.random(shape) < 0.7),
        rubble=(rng.random(shape) < 0.3).astype(float),
        rock_size=np.where(rng.random(shape) < 0.5, 1.5, np.nan),
        plant_height=np.where(rng.random(shape) < 0.5, 8.0, np.nan),
    )
    realised = realize(dem, codes, 200.0, seed=9)
    _assert_codes_back(realised, codes, 200.0, slope)
    np.testing.assert_array_equal(realised.elevation, dem.elevation)
    assert set(np.unique(realised.rock_radius)) == {0.4, 0.75}  # the default 0.8 m, and 1.5 m


def test_same_seed_same_world_and_another_seed_another():
    bare = World(elevation=np.zeros((16, 16)))
    codes = CellCodes(np.full((2, 2), 0.4), np.eye(2), plant_height=np.full((2, 2), 1.0))
    a, b = realize(bare, codes, 4.0, seed=5), realize(bare, codes, 4.0, seed=5)
    for name in ("rock_xy", "rock_seed", "plant_xy", "plant_density", "grass"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.rock_xy, realize(bare, codes, 4.0, seed=6).rock_xy)


def test_small_rocks_are_topped_up_until_the_cell_codes_as_rubble():
    # 0.1 m rocks, far below the coding height, each claiming one 0.5 m sample: the cover
    # decides, and a 4 m cell needs 2 of its 64 samples under rock
    bare = World(elevation=np.zeros((16, 16)))
    codes = CellCodes(np.zeros((2, 2)), np.ones((2, 2)), rock_size=np.full((2, 2), 0.1))
    realised = realize(bare, codes, 4.0, seed=0, config=RealizeConfig(rock_cover=0.001))
    assert realised.rock_height.max() < RUBBLE_MIN_HEIGHT
    stats = cell_stats(realised, 4.0)
    assert stats.rock_cover.min() >= 2 / 64 and annotate(realised, 4.0).rubble.all()
    # without top-up rounds the one rock per cell is not enough: refused, naming the cell
    with pytest.raises(InputError, match=r"cannot realise rubble in cell \(row 0, col 0\)"):
        realize(bare, codes, 4.0, seed=0, config=RealizeConfig(rock_cover=0.001, max_rounds=0))


def test_refusals_leave_nothing_placed():
    bare = World(elevation=np.zeros((16, 16)))
    big = CellCodes(np.zeros((2, 2)), np.ones((2, 2)), rock_size=np.full((2, 2), 4.5))
    with pytest.raises(InputError, match=r"rock_size 4.5 m in cell \(row 0, col 0\).*4 m cell"):
        realize(bare, big, 4.0, seed=0)
    with pytest.raises(InputError, match=r"3 x 2 cells.*is 2 x 2"):
        realize(bare, CellCodes(np.zeros((3, 2)), np.zeros((3, 2))), 4.0, seed=0)
    with pytest.raises(InputError, match="does not divide"):
        realize(bare, CellCodes(np.zeros((2, 2)), np.zeros((2, 2))), 3.0, seed=0)
    with pytest.raises(InputError, match="rock_cover"):
        RealizeConfig(rock_cover=0.0)


@settings(max_examples=25, deadline=None)
@given(
    veg=st.lists(st.floats(0.0, 1.0), min_size=6, max_size=6),
    rubble=st.lists(st.booleans(), min_size=6, max_size=6),
    plants=st.lists(st.sampled_from([np.nan, 0.5, 3.0, 20.0]), min_size=6, max_size=6),
    size=st.sampled_from([np.nan, 0.2, 1.0, 4.0]),
    seed=st.integers(0, 2**32),
)
def test_any_codes_come_back(veg, rubble, plants, size, seed):
    bare = World(elevation=np.add.outer(np.arange(16.0), np.arange(24.0)) * 0.1)
    codes = CellCodes(
        np.reshape(veg, (2, 3)),
        np.reshape(rubble, (2, 3)).astype(float),
        rock_size=np.full((2, 3), size),
        plant_height=np.reshape(plants, (2, 3)),
    )
    _assert_codes_back(realize(bare, codes, 4.0, seed=seed), codes, 4.0, annotate(bare, 4.0).slope)
