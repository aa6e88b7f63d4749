import json

import numpy as np
import pytest
from skimage.graph import MCP_Geometric

from learch.demonstrations.expert import ExpertNoise, generate_demos
from learch.demonstrations.tracks import (
    Demo,
    check_track,
    demo_cells,
    load_csv,
    load_geojson,
    save_geojson,
)
from learch.errors import FormatError, InputError
from learch.planning.paths import path_cost
from learch.planning.planner import plan
from learch.terrain.truecost import true_cost
from learch.world.generate import generate_world
from learch.world.world import World


@pytest.fixture(scope="module")
def world():
    return generate_world(3, size_m=96.0, kind="mixed")


@pytest.fixture(scope="module")
def cost(world):
    return true_cost(world, 4.0)


def test_noise_free_demos_are_optimal_under_the_true_cost(world, cost):
    demos = generate_demos(world, 12, seed=1, min_separation_m=40.0)
    assert len(demos) == 12
    for demo in demos:
        cells = demo_cells(demo, world)
        assert tuple(cells[0]) == demo.start and tuple(cells[-1]) == demo.goal
        assert np.all(np.isfinite(cost[cells[:, 0], cells[:, 1]]))
        sep = 4.0 * np.hypot(*np.subtract(demo.goal, demo.start))
        assert sep >= 40.0
        optimum = plan(cost, demo.start, demo.goal, 4.0, heuristic=False)[1]
        assert path_cost(cost, cells, 4.0) == pytest.approx(optimum, rel=1e-12)
        # MCP_Geometric may cut corners past impassable cells: a lower bound only.
        mcp = np.where(np.isfinite(cost), cost * 4.0, np.inf)
        cum, _ = MCP_Geometric(mcp).find_costs([demo.start], [demo.goal])
        assert cum[demo.goal] <= optimum * (1 + 1e-12)


def test_same_seed_same_demos(world):
    for noise in (None, ExpertNoise()):
        a = generate_demos(world, 6, seed=7, noise=noise, min_separation_m=40.0)
        b = generate_demos(world, 6, seed=7, noise=noise, min_separation_m=40.0)
        for da, db in zip(a, b, strict=True):
            np.testing.assert_array_equal(da.xy, db.xy)
            assert (da.start, da.goal, da.world_id) == (db.start, db.goal, db.world_id)
    other = generate_demos(world, 6, seed=8, min_separation_m=40.0)
    assert [d.start for d in other] != [d.start for d in a]


def test_noisy_demos_are_valid_and_no_better_than_optimal(world, cost):
    clean = generate_demos(world, 10, seed=4, min_separation_m=40.0)
    noisy = generate_demos(
        world, 10, seed=4, noise=ExpertNoise(detour_prob=0.5), min_separation_m=40.0
    )
    worse = 0
    for c, n in zip(clean, noisy, strict=True):
        assert (c.start, c.goal) == (n.start, n.goal)
        check_track(n.xy, "noisy", world.bounds)
        cells = demo_cells(n, world)
        assert np.all(np.isfinite(cost[cells[:, 0], cells[:, 1]]))
        optimal = path_cost(cost, demo_cells(c, world), 4.0)
        noisy_cost = path_cost(cost, cells, 4.0)
        assert noisy_cost >= optimal * (1 - 1e-12)
        worse += noisy_cost > optimal * 1.001
    assert worse >= 5, "the noise must actually change most demonstrations"


def test_generate_rejects_bad_arguments(world):
    with pytest.raises(InputError, match=r"no two connected traversable cells lie >= 500 m"):
        generate_demos(world, 1, seed=0, min_separation_m=500.0)
    with pytest.raises(InputError, match="n must be"):
        generate_demos(world, -1, seed=0)
    with pytest.raises(InputError, match="detour_prob"):
        ExpertNoise(detour_prob=2.0)
    assert generate_demos(world, 0, seed=0) == []


def test_geojson_round_trip(world, tmp_path):
    demos = generate_demos(world, 4, seed=2, noise=ExpertNoise(), min_separation_m=40.0)
    path = tmp_path / "demos.geojson"
    save_geojson(demos, path)
    data = json.loads(path.read_text())
    assert data["type"] == "FeatureCollection" and len(data["features"]) == 4
    assert data["features"][0]["geometry"]["type"] == "LineString"
    assert data["features"][0]["properties"]["world_id"] == world.world_id
    back = load_geojson(path, world)
    for a, b in zip(demos, back, strict=True):
        np.testing.assert_array_equal(a.xy, b.xy)
        assert (a.start, a.goal, a.world_id) == (b.start, b.goal, b.world_id)


def test_csv_import(world, tmp_path):
    (tmp_path / "a.csv").write_text("x,y\n10.0,10.0\n12.5,11.0\n\n15.0,13.0\n")
    (tmp_path / "b.csv").write_text("20,20\n22,22\n")
    demos = load_csv([tmp_path / "a.csv", tmp_path / "b.csv"], world.world_id, world)
    assert [d.xy.tolist() for d in demos] == [
        [[10.0, 10.0], [12.5, 11.0], [15.0, 13.0]],
        [[20.0, 20.0], [22.0, 22.0]],
    ]
    assert demos[0].world_id == world.world_id and demos[0].start is None


def _feature(coords, **props):
    return {
        "type": "Feature",
        "geometry": {"type": "LineString", "coordinates": coords},
        "properties": {"world_id": "mixed-3", **props},
    }


GOOD = [[10.0, 10.0], [14.0, 12.0]]


@pytest.mark.parametrize(
    ("content", "error", "match"),
    [
        ("", FormatError, r"not valid JSON"),
        ({"type": "FeatureCollection", "features": []}, InputError, "no demonstrations"),
        ({"type": "Feature"}, FormatError, "FeatureCollection"),
        (
            [_feature(GOOD), _feature([[10.0, 10.0], [100.0, 5.0]])],
            InputError,
            "feature 1: point 1",
        ),
        ([_feature([[10.0, 10.0], [60.0, 10.0]])], InputError, "feature 0: points 0 and 1 are"),
        ([_feature([[10.0, 10.0], [np.nan, 1.0]])], InputError, "feature 0: point 1 has a NaN"),
        ([_feature([[10.0, 10.0]])], InputError, "at least 2 points"),
        ([_feature(GOOD, world_id="elsewhere")], InputError, "world_id 'elsewhere' is not"),
        ([_feature(GOOD, start=[1.5, 2])], InputError, "property start"),
        (
            [{"type": "Feature", "geometry": {"type": "Point", "coordinates": [1, 2]}}],
            FormatError,
            "feature 0: geometry must be a LineString",
        ),
        ([_feature([[10.0, 10.0], [10.0, 10.0]])], InputError, "coincide"),
        (
            {"type": "FeatureCollection", "version": 9, "features": [_feature(GOOD)]},
            FormatError,
            "version",
        ),
    ],
)
def test_bad_geojson(world, tmp_path, content, error, match):
    path = tmp_path / "bad.geojson"
    if isinstance(content, list):
        content = {"type": "FeatureCollection", "features": content}
    path.write_text(content if isinstance(content, str) else json.dumps(content))
    with pytest.raises(error, match=match) as info:
        load_geojson(path, world)
    assert str(path) in str(info.value)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", r"empty file"),
        ("x,y\n", r"empty file"),
        ("1,2\n3\n", r"row 2: expected two numbers"),
        ("1,2\n3,abc\n", r"row 2: expected two numbers"),
        ("1,2\n500,2\n", r"point 1 \(500, 2\) m lies outside the map"),
    ],
)
def test_bad_csv(world, tmp_path, text, match):
    path = tmp_path / "track.csv"
    path.write_text(text)
    with pytest.raises(InputError, match=match) as info:
        load_csv(path, world.world_id, world)
    assert str(path) in str(info.value)


def test_missing_files_and_mismatched_world(world, tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        load_geojson(tmp_path / "nope.geojson")
    with pytest.raises(InputError, match="does not exist"):
        load_csv(tmp_path / "nope.csv", "w")
    with pytest.raises(InputError, match="does not match"):
        load_csv(tmp_path / "nope.csv", "other", world)
    with pytest.raises(InputError, match="no demonstrations to write"):
        save_geojson([], tmp_path / "x.geojson")
    with pytest.raises(InputError, match=r"Demo\.xy"):
        Demo("w", np.zeros((1, 2)))


def test_calibrated_demonstrations_never_start_or_end_on_a_rock():
    # a tall rock on the centre of every other cell of a flat 48 m world: those cells stay
    # passable (the robot goes round), but no demonstration may start or end on one
    centres = [(4.0 * c + 2.0, 4.0 * r + 2.0) for r in range(12) for c in range(12) if (r + c) % 2]
    n = len(centres)
    world = World(
        np.zeros((96, 96)),
        resolution=0.5,
        rock_xy=centres,
        rock_radius=np.full(n, 0.3),
        rock_height=np.full(n, 0.5),
        rock_seed=np.arange(n),
    )
    demos = generate_demos(world, 20, seed=3, min_separation_m=20.0)
    ends = [cell for d in demos for cell in (d.start, d.goal)]
    assert ends and all((r + c) % 2 == 0 for r, c in ends)
    handset = generate_demos(world, 20, seed=3, min_separation_m=20.0, truth="handset")
    assert any((r + c) % 2 for d in handset for r, c in (d.start, d.goal))
