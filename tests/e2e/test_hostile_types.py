"""Issue 21, tracebacks instead of one line: files whose fields have the wrong type.

Every reader must validate types as well as values and catch what the standard parsers raise:
each hostile file below must be refused with exit 2 and one line naming the file (and the field,
where there is one), and leave every byte of its folder as it was.
"""

from __future__ import annotations

import json
import pickle
import zipfile

import numpy as np
import pytest
from hostile_helpers import NO_META, assert_refused, deep_json, read_npz, write_npz

# -- world files (roughnav.world) --------------------------------------------------------------


def _meta(**changes):
    def mutate(arrays, meta):
        return arrays, {**meta, **changes}

    return mutate


def _array(name, value):
    def mutate(arrays, meta):
        return {**arrays, name: value(arrays)}, meta

    return mutate


def _one_rock(xy):
    def mutate(arrays, meta):
        rocks = {
            "rock_xy": xy,
            "rock_radius": np.array([0.3]),
            "rock_height": np.array([0.2]),
            "rock_seed": np.array([7]),
        }
        return {**arrays, **rocks}, meta

    return mutate


def _whole_meta(value):
    return lambda arrays, meta: (arrays, value)


WORLD_FILES = [
    pytest.param(_whole_meta([1, 2]), ("__meta__", "meta"), id="meta-is-a-json-list"),
    pytest.param(_whole_meta("roughnav.world"), ("__meta__", "meta"), id="meta-is-a-json-string"),
    pytest.param(_whole_meta(5), ("__meta__", "meta"), id="meta-is-a-json-number"),
    pytest.param(_whole_meta(None), ("__meta__", "meta", "format"), id="meta-is-json-null"),
    pytest.param(
        _whole_meta(deep_json().encode()), ("__meta__", "meta"), id="meta-is-deeply-nested-json"
    ),
    pytest.param(_whole_meta(b"\xff\xfe\x00"), ("__meta__", "meta"), id="meta-is-not-utf8"),
    pytest.param(_meta(resolution="abc"), "resolution", id="resolution-is-a-string"),
    pytest.param(_meta(resolution=None), "resolution", id="resolution-is-null"),
    pytest.param(_meta(resolution=True), "resolution", id="resolution-is-a-boolean"),
    pytest.param(_meta(resolution=[0.5]), "resolution", id="resolution-is-a-list"),
    pytest.param(_meta(resolution={"m": 0.5}), "resolution", id="resolution-is-an-object"),
    pytest.param(_meta(origin=5), "origin", id="origin-is-a-number"),
    pytest.param(_meta(origin="ab"), "origin", id="origin-is-a-string"),
    pytest.param(_meta(origin=[None, 0]), "origin", id="origin-holds-null"),
    pytest.param(_meta(origin={"x": 0, "y": 0}), "origin", id="origin-is-an-object"),
    pytest.param(_meta(world_id=["mixed-3"]), "world_id", id="world-id-is-a-list"),
    pytest.param(_meta(version="1"), "version", id="version-is-a-string"),
    pytest.param(_one_rock(np.zeros(3)), "rock_xy", id="rock-xy-of-3-values"),
    pytest.param(_one_rock(np.array([["a", "b"]])), "rock_xy", id="rock-xy-of-strings"),
    pytest.param(
        _array("rock_seed", lambda a: np.full(a["rock_seed"].shape, "seed")),
        "rock_seed",
        id="rock-seed-of-strings",
    ),
    pytest.param(
        _array("rock_seed", lambda a: np.full(a["rock_seed"].shape, 1e30)),
        "rock_seed",
        id="rock-seed-beyond-int64",
    ),
    pytest.param(
        _array("elevation", lambda a: np.full(a["elevation"].shape, "abc")),
        "elevation",
        id="elevation-of-strings",
    ),
    pytest.param(
        _array("elevation", lambda a: a["elevation"].astype(str)),
        "elevation",
        id="elevation-of-numeric-strings",
    ),
    pytest.param(
        _array("elevation", lambda a: a["elevation"] + 1j),
        "elevation",
        id="elevation-of-complex-numbers",
    ),
    pytest.param(
        _array("grass", lambda a: np.full(a["grass"].shape, "dense")),
        "grass",
        id="grass-of-strings",
    ),
    pytest.param(
        _array("plant_density", lambda a: a["plant_density"].astype(np.complex128)),
        "plant_density",
        id="plant-density-of-complex-numbers",
    ),
]


@pytest.mark.parametrize(("mutate", "field"), WORLD_FILES)
def test_world_file_of_the_wrong_types_is_one_line(cli, case, mutate, field):
    arrays, meta = read_npz(case.root / "w.npz")
    arrays, meta = mutate(arrays, meta)
    write_npz(case.root / "bad.npz", arrays, meta)
    case.snap()
    result = cli("world", "show", "bad.npz", "--out", "view.png", cwd=case.root)
    assert_refused(result, "bad.npz", field)
    case.unchanged()


def _raw_npy_written_as_npz(case):
    with open(case.root / "bad.npz", "wb") as handle:
        np.save(handle, np.zeros((8, 8)))


def _pickle_named_npz(case):
    (case.root / "bad.npz").write_bytes(pickle.dumps({"elevation": np.zeros((8, 8))}))


def _zip_of_text(case):
    with zipfile.ZipFile(case.root / "bad.npz", "w") as archive:
        archive.writestr("elevation.npy", "not an array at all")
        archive.writestr("__meta__.npy", "{}")


def _zip_with_a_folder(case):
    with zipfile.ZipFile(case.root / "bad.npz", "w") as archive:
        archive.writestr("elevation.npy/", "")


def _empty_npz(case):
    with open(case.root / "bad.npz", "wb") as handle:
        np.savez(handle)


CONTAINERS = [
    pytest.param(_raw_npy_written_as_npz, id="plain-npy-saved-as-npz"),
    pytest.param(_pickle_named_npz, id="raw-pickle-named-npz"),
    pytest.param(_zip_of_text, id="zip-whose-members-are-not-npy"),
    pytest.param(_zip_with_a_folder, id="zip-holding-a-folder-entry"),
    pytest.param(_empty_npz, id="npz-with-no-arrays"),
]


@pytest.mark.parametrize("make", CONTAINERS)
@pytest.mark.parametrize(
    "command",
    [
        pytest.param(["world", "show", "bad.npz", "--out", "view.png"], id="world-show"),
        pytest.param(
            ["world", "import", "bad.npz", "--resolution", "0.5", "--out", "o.npz"],
            id="world-import",
        ),
    ],
)
def test_npz_container_that_is_not_one_is_one_line(cli, case, make, command):
    make(case)
    case.snap()
    result = cli(*command, cwd=case.root)
    assert_refused(result, "bad.npz")
    case.unchanged()


# -- DEM files for world import ----------------------------------------------------------------


def _dem(**extra):
    def make():
        arrays = {"z": np.add.outer(np.arange(16.0), np.arange(16.0))}
        return {**arrays, **{k: np.asarray(v) for k, v in extra.items()}}, NO_META

    return make


def _world_dem(meta_changes):
    def make():
        arrays = {"elevation": np.zeros((16, 16))}
        meta = {"format": "roughnav.world", "version": 1, "resolution": 0.5, **meta_changes}
        return arrays, meta

    return make


DEMS = [
    pytest.param(_dem(dx=["abc"]), "dx", id="dx-is-a-list-of-strings"),
    pytest.param(_dem(dx="abc"), "dx", id="dx-is-a-string"),
    pytest.param(_dem(dx=[1.0], dy=["abc"]), "dy", id="dy-is-a-list-of-strings"),
    pytest.param(_dem(spacing=["a", "b"]), "spacing", id="spacing-of-strings"),
    pytest.param(_dem(dx=1j), "dx", id="dx-is-complex"),
    pytest.param(
        _dem(dx=1e-4, xmin="a", xmax="b", ymin="c", ymax="d"),
        ("xmin", "xmax", "ymin", "ymax"),
        id="geographic-bounds-of-strings",
    ),
    pytest.param(_world_dem({"resolution": "abc"}), "resolution", id="world-dem-resolution-abc"),
    pytest.param(_world_dem({"resolution": [None]}), "resolution", id="world-dem-resolution-null"),
    pytest.param(
        lambda: ({"elevation": np.zeros((16, 16))}, [1, 2]),
        ("__meta__", "meta"),
        id="dem-meta-is-a-json-list",
    ),
]


@pytest.mark.parametrize(("make", "field"), DEMS)
def test_dem_of_the_wrong_types_is_one_line(cli, case, make, field):
    arrays, meta = make()
    write_npz(case.root / "dem.npz", arrays, meta)
    case.snap()
    result = cli(
        "world", "import", "dem.npz", "--resolution", "0.5", "--out", "o.npz", cwd=case.root
    )
    assert_refused(result, "dem.npz", field)
    case.unchanged()


# -- demonstrations (GeoJSON) ------------------------------------------------------------------


def _feature(key, value):
    def mutate(collection):
        collection["features"][0][key] = value
        return collection

    return mutate


def _geometry(key, value):
    def mutate(collection):
        collection["features"][0]["geometry"][key] = value
        return collection

    return mutate


def _top(key, value):
    def mutate(collection):
        collection[key] = value
        return collection

    return mutate


GEOJSON = [
    pytest.param(_feature("properties", [1, 2]), "feature 0", id="properties-is-a-list"),
    pytest.param(_feature("properties", "mixed-3"), "feature 0", id="properties-is-a-string"),
    pytest.param(_feature("properties", 5), "feature 0", id="properties-is-a-number"),
    pytest.param(_feature("properties", True), "feature 0", id="properties-is-a-boolean"),
    pytest.param(
        _geometry("coordinates", [[True, False], [True, True]]),
        "feature 0",
        id="coordinates-are-booleans",
    ),
    pytest.param(
        _geometry("coordinates", [["10", "10"], ["12", "12"]]),
        "feature 0",
        id="coordinates-are-numeric-strings",
    ),
    pytest.param(
        _geometry("coordinates", [[10, 10], [12, "x"]]),
        "feature 0",
        id="coordinates-hold-a-word",
    ),
    pytest.param(_geometry("coordinates", "10,10 12,12"), "feature 0", id="coordinates-a-string"),
    pytest.param(_feature("geometry", [1]), "feature 0", id="geometry-is-a-list"),
    pytest.param(lambda c: {**c, "features": [[1, 2]]}, "feature 0", id="feature-is-a-list"),
    pytest.param(_top("features", {"0": {}}), "features", id="features-is-an-object"),
    pytest.param(_top("version", [1]), "version", id="version-is-a-list"),
    pytest.param(lambda c: [c], "FeatureCollection", id="collection-inside-a-list"),
]


def _write_geojson(case, mutate) -> None:
    collection = json.loads((case.root / "d.geojson").read_text())
    (case.root / "bad.geojson").write_text(json.dumps(mutate(collection)))


TRAIN_BAD = [
    "train", "--world", "w.npz", "--demos", "bad.geojson", "--features", "hybrid", "--rule",
    "exponentiated", "--regressor", "linear", "--iterations", "1", "--out", "T",
]  # fmt: skip


@pytest.mark.parametrize(("mutate", "where"), GEOJSON)
def test_demonstrations_of_the_wrong_types_are_one_line(cli, case, mutate, where):
    _write_geojson(case, mutate)
    case.snap()
    result = cli(*TRAIN_BAD, cwd=case.root)
    assert_refused(result, "bad.geojson", where)
    case.unchanged()


@pytest.mark.parametrize(
    "command",
    [
        pytest.param(TRAIN_BAD, id="train"),
        pytest.param(
            ["simulate", "--world", "w.npz", "--path", "bad.geojson", "--out", "S"], id="simulate"
        ),
        pytest.param(
            [
                "evaluate",
                "--model",
                "M",
                "--world",
                "w.npz",
                "--demos",
                "bad.geojson",
                "--out",
                "E",
            ],
            id="evaluate",
        ),
    ],
)
def test_deeply_nested_demonstrations_are_one_line(cli, case, command):
    (case.root / "bad.geojson").write_text(deep_json())
    case.snap()
    result = cli(*command, cwd=case.root)
    assert_refused(result, "bad.geojson")
    case.unchanged()


# -- cost models (config.json) -----------------------------------------------------------------


def _config(path, value):
    """Set the config entry at ``path`` (a tuple of keys and indices) to ``value``."""

    def mutate(config):
        target = config
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value
        return config

    return mutate


MODELS = [
    pytest.param(_config(("training", "history"), "abc"), "history", id="history-is-a-string"),
    pytest.param(_config(("training", "history"), [1, 2]), "history", id="history-of-numbers"),
    pytest.param(_config(("training", "history"), None), "history", id="history-is-null"),
    pytest.param(
        _config(("training", "history"), {"eta": 1}), "history", id="history-is-an-object"
    ),
    pytest.param(
        _config(("training", "history", 0), ["objective", 1.0]),
        "history",
        id="history-entry-is-a-list",
    ),
    pytest.param(
        _config(("training", "history", 0, "objective"), "low"),
        "history",
        id="history-objective-is-a-string",
    ),
    pytest.param(_config(("training",), [1, 2]), "training", id="training-is-a-list"),
    pytest.param(_config(("c0",), "1"), "c0", id="c0-is-a-string"),
    pytest.param(_config(("cell_size",), True), "cell_size", id="cell-size-is-a-boolean"),
    pytest.param(_config(("etas",), "0.5"), "etas", id="etas-is-a-string"),
    pytest.param(
        _config(("regressors", 0, "n_features"), 3.5), "n_features", id="n-features-is-fractional"
    ),
    pytest.param(_config(("normalizer", "mean"), "abc"), "normalizer", id="normalizer-mean-abc"),
]

EVALUATE_BAD = [
    "evaluate", "--model", "bad-model", "--world", "w.npz", "--demos", "one.geojson", "--out", "E",
    "--n-boot", "10",
]  # fmt: skip


@pytest.mark.parametrize(("mutate", "field"), MODELS)
def test_model_config_of_the_wrong_types_is_one_line(cli, case, mutate, field):
    (case.root / "M").rename(case.root / "bad-model")
    config_path = case.root / "bad-model" / "config.json"
    config_path.write_text(json.dumps(mutate(json.loads(config_path.read_text()))))
    case.snap()
    result = cli(*EVALUATE_BAD, cwd=case.root)
    assert_refused(result, "bad-model", field)
    case.unchanged()


def test_deeply_nested_model_config_is_one_line(cli, case):
    (case.root / "M").rename(case.root / "bad-model")
    (case.root / "bad-model" / "config.json").write_text(deep_json())
    case.snap()
    result = cli(*EVALUATE_BAD, cwd=case.root)
    assert_refused(result, "config.json")
    case.unchanged()
