"""Issue 21, property-based fuzzing of the readers, in process.

Whatever bytes a file holds, a reader either returns a valid object or raises one of the
project's :class:`learch.errors.RoughnavError` subclasses (which the CLI prints as one line);
never a ``TypeError``, ``AttributeError``, ``RecursionError`` or anything else. Each property
starts from a valid file (or from nothing) and mutates it: one field replaced by any JSON value
or any small array, bytes flipped, the file cut. The examples are derandomized (the same on every
run); set ``HOSTILE_FUZZ_EXPLORE=1`` to draw new ones.
"""

from __future__ import annotations

import json
import os
import shutil
import warnings

import numpy as np
import pytest
from hostile_helpers import NO_META, deep_json, read_npz, write_npz
from hypothesis import HealthCheck, Phase, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from learch.errors import RoughnavError

FUZZ = settings(
    max_examples=75,
    deadline=None,
    database=None,
    # The same examples on every run, so that a reader's verdict does not change from run to
    # run; HOSTILE_FUZZ_EXPLORE=1 draws new ones.
    derandomize=not os.environ.get("HOSTILE_FUZZ_EXPLORE"),
    print_blob=True,
    # No shrinking: a mutation is one field already, and shrinking a dozen distinct failures of
    # a reader that breaks its promise would take minutes.
    phases=(Phase.explicit, Phase.reuse, Phase.generate),
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

SMALL_INTS = st.integers(-(10**6), 10**6) | st.sampled_from([2**31, 2**63, -(2**63), 10**30])
JSON_LEAVES = (
    st.none()
    | st.booleans()
    | SMALL_INTS
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=12)
)
JSON_VALUES = st.recursive(
    JSON_LEAVES,
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=16,
)
DTYPES = st.sampled_from(
    [np.float64, np.float32, np.int64, np.int8, np.uint8, np.bool_, np.complex128, "U4", "S3"]
)
ARRAYS = DTYPES.flatmap(
    lambda dtype: hnp.arrays(dtype, hnp.array_shapes(min_dims=0, max_dims=3, max_side=6))
)


def _paths(node, prefix=()):
    """Every path (a tuple of keys and indices) into a JSON document, the root included."""
    yield prefix
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _paths(value, (*prefix, key))
    elif isinstance(node, list):
        for index, value in enumerate(node[:3]):
            yield from _paths(value, (*prefix, index))


def _replace(doc, path, value):
    if not path:
        return value
    target = doc
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    return doc


def _delete(doc, path):
    if not path:
        return doc
    target = doc
    for key in path[:-1]:
        target = target[key]
    del target[path[-1]]
    return doc


def _mutated_json(data, doc, skip=()):
    """``doc`` with one field replaced by any JSON value, or deleted."""
    doc = json.loads(json.dumps(doc))
    paths = [p for p in _paths(doc) if not any(s in p for s in skip)]
    if data.draw(st.booleans(), label="shallow"):  # half the time a top-level field or its child
        paths = [p for p in paths if len(p) <= 2]
    path = data.draw(st.sampled_from(paths), label="path")
    if path and data.draw(st.booleans(), label="delete"):
        return _delete(doc, path)
    return _replace(doc, path, data.draw(JSON_VALUES, label="value"))


def _must_be_refused_or_read(read, *args):
    """Call ``read``; anything raised must be a RoughnavError. Returns what it read, or None."""
    try:
        with warnings.catch_warnings():
            # A RuntimeWarning is printed on stderr by the CLI: the one line must be all.
            warnings.simplefilter("error", RuntimeWarning)
            return read(*args)
    except RoughnavError:
        return None


@pytest.fixture(scope="module")
def fuzz(tmp_path_factory, hostile_inputs):
    """A scratch folder, valid inputs to mutate, and a world to read demonstrations on.

    The inputs are the session's demonstrations and model, and a world of 16 m (small, so that
    each example writes and reads little).
    """
    from learch.world.generate import generate_world
    from learch.world.world import load_world, save_world

    folder = tmp_path_factory.mktemp("fuzz")
    inputs = folder / "inputs"
    shutil.copytree(hostile_inputs.folder, inputs)
    save_world(generate_world(5, size_m=16.0, kind="mixed"), inputs / "small.npz")
    world = load_world(hostile_inputs.folder / "w.npz")
    return folder, inputs, world


# -- GeoJSON -----------------------------------------------------------------------------------


@settings(FUZZ, max_examples=200)  # cheap: a few ms an example
@given(data=st.data())
def test_geojson_reader_refuses_any_mutation_cleanly(fuzz, data):
    from learch.demonstrations.tracks import load_geojson

    folder, inputs, world = fuzz
    doc = json.loads((inputs / "d.geojson").read_text())
    doc["features"] = doc["features"][:2]
    path = folder / "fuzz.geojson"
    path.write_text(json.dumps(_mutated_json(data, doc)))
    _must_be_refused_or_read(load_geojson, path, world)


@FUZZ
@given(text=st.text(max_size=300) | JSON_VALUES.map(json.dumps))
@example(text=deep_json())
@example(text='{"type": "FeatureCollection", "features": [{"type": "Feature", '
         '"properties": [1], "geometry": {"type": "LineString", '
         '"coordinates": [[1, 1], [2, 2]]}}]}')  # fmt: skip
def test_geojson_reader_refuses_any_text_cleanly(fuzz, text):
    from learch.demonstrations.tracks import load_geojson

    folder, _, world = fuzz
    path = folder / "text.geojson"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    _must_be_refused_or_read(load_geojson, path, world)


# -- CSV ---------------------------------------------------------------------------------------

NUMBER_TEXT = st.floats(allow_nan=True, allow_infinity=True).map(repr) | st.sampled_from(
    ["1e999", "-0", "0x10", "1_000", " 12 ", "", "nan", "١٢"]
)
CSV_ROWS = st.lists(
    st.tuples(NUMBER_TEXT, st.sampled_from([",", ";", ", ", ",,", "\t"]), NUMBER_TEXT).map("".join),
    max_size=12,
).map("\n".join)


@FUZZ
@given(text=CSV_ROWS | st.text(max_size=200) | st.binary(max_size=200))
@example(text=b"\xff\xfe1,2\n")
@example(text="x,y\n" + "10,10\n" * 3)
def test_csv_reader_refuses_anything_cleanly(fuzz, text):
    from learch.demonstrations.tracks import load_csv

    folder, _, world = fuzz
    path = folder / "fuzz.csv"
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
    _must_be_refused_or_read(load_csv, path, world.world_id, world)


# -- world files -------------------------------------------------------------------------------


def _mutated_npz(data, arrays, meta):
    """One array replaced by any small array or deleted, or one metadata field mutated."""
    arrays = dict(arrays)
    target = data.draw(st.sampled_from([*sorted(arrays), "__meta__"]), label="target")
    if target == "__meta__":
        meta = _mutated_json(data, meta)
    elif data.draw(st.booleans(), label="delete"):
        del arrays[target]
    else:
        arrays[target] = data.draw(ARRAYS, label="array")
    return arrays, meta


@FUZZ
@given(data=st.data())
def test_world_reader_refuses_any_mutation_cleanly(fuzz, data):
    from learch.world.world import load_world

    folder, inputs, _ = fuzz
    arrays, meta = read_npz(inputs / "small.npz")
    arrays, meta = _mutated_npz(data, arrays, meta)
    write_npz(folder / "fuzz.npz", arrays, meta)
    _must_be_refused_or_read(load_world, folder / "fuzz.npz")


@FUZZ
@given(data=st.data())
def test_world_reader_refuses_corrupt_bytes_cleanly(fuzz, data):
    from learch.world.world import load_world

    folder, inputs, _ = fuzz
    blob = bytearray((inputs / "small.npz").read_bytes())
    for _ in range(data.draw(st.integers(1, 8), label="flips")):
        at = data.draw(st.integers(0, len(blob) - 1), label="at")
        blob[at] = data.draw(st.integers(0, 255), label="byte")
    blob = blob[: data.draw(st.integers(0, len(blob)), label="length")]
    (folder / "bytes.npz").write_bytes(bytes(blob))
    _must_be_refused_or_read(load_world, folder / "bytes.npz")


@FUZZ
@given(meta=JSON_VALUES | st.binary(max_size=40))
@example(meta=deep_json().encode())
@example(meta=[1, 2])
def test_world_reader_refuses_any_metadata_cleanly(fuzz, meta):
    from learch.world.world import load_world

    folder, inputs, _ = fuzz
    arrays, _ = read_npz(inputs / "small.npz")
    write_npz(folder / "meta.npz", arrays, meta)
    _must_be_refused_or_read(load_world, folder / "meta.npz")


# -- annotations -------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def annotations_file(fuzz):
    from learch.terrain.annotate import annotate, save_annotations
    from learch.world.world import load_world

    folder, inputs, _ = fuzz
    path = folder / "valid-annotations.npz"
    save_annotations(annotate(load_world(inputs / "small.npz"), 4.0), path)
    return path


@FUZZ
@given(data=st.data())
def test_annotations_reader_refuses_any_mutation_cleanly(fuzz, annotations_file, data):
    from learch.terrain.annotate import load_annotations

    folder, _, _ = fuzz
    arrays, meta = read_npz(annotations_file)
    arrays, meta = _mutated_npz(data, arrays, meta)
    write_npz(folder / "fuzz-annotations.npz", arrays, meta)
    _must_be_refused_or_read(load_annotations, folder / "fuzz-annotations.npz")


# -- DEM .npz for world import -----------------------------------------------------------------

DEM_KEYS = st.sampled_from(
    ["elevation", "z", "dem", "dx", "dy", "spacing", "pixel_size", "resolution", "xmin", "xmax",
     "ymin", "ymax"]
)  # fmt: skip


@FUZZ
@given(
    arrays=st.dictionaries(DEM_KEYS, ARRAYS, min_size=1, max_size=5),
    meta=st.just(NO_META) | JSON_VALUES,
)
@example(arrays={"z": np.zeros((4, 4)), "dx": np.array(["abc"])}, meta=NO_META)
def test_dem_reader_refuses_anything_cleanly(fuzz, arrays, meta):
    from learch.world.dem import read_heightmap

    folder, _, _ = fuzz
    write_npz(folder / "dem.npz", arrays, meta)
    _must_be_refused_or_read(read_heightmap, folder / "dem.npz")


# -- cost models -------------------------------------------------------------------------------


@FUZZ
@given(data=st.data())
def test_model_reader_refuses_any_mutation_cleanly_and_a_loaded_model_works(fuzz, data):
    from learch.learning.costmodel import CostModel

    folder, inputs, world = fuzz
    model_dir = folder / "model"
    if not model_dir.is_dir():
        shutil.copytree(inputs / "M", model_dir)
    config = json.loads((inputs / "M" / "config.json").read_text())
    mutated = _mutated_json(data, config, skip=("weights_sha256",))
    (model_dir / "config.json").write_text(json.dumps(mutated))
    model = _must_be_refused_or_read(CostModel.load, model_dir)
    if model is not None:
        # What loads is what the format promises (docs/formats.md) and what evaluate, plan and
        # the figures then use without checking again.
        assert isinstance(model.training, dict), model.training
        assert all(isinstance(entry, dict) for entry in model.history), model.history
        cost = _must_be_refused_or_read(model.world_cost, world)
        if cost is not None:
            assert not np.isnan(cost).any(), "a model that loads gave NaN costs"


@FUZZ
@given(blob=st.binary(max_size=400))
def test_model_weights_reader_refuses_any_bytes_cleanly(fuzz, blob):
    import hashlib

    from learch.learning.costmodel import CostModel

    folder, inputs, _ = fuzz
    model_dir = folder / "weights-model"
    if not model_dir.is_dir():
        shutil.copytree(inputs / "M", model_dir)
    config = json.loads((inputs / "M" / "config.json").read_text())
    config["weights_sha256"] = hashlib.sha256(blob).hexdigest()
    (model_dir / "model.safetensors").write_bytes(blob)
    (model_dir / "config.json").write_text(json.dumps(config))
    _must_be_refused_or_read(CostModel.load, model_dir)


# -- GPX ---------------------------------------------------------------------------------------


def _gpx_reader():
    import learch.demonstrations.tracks

    return getattr(learch.demonstrations.tracks, "load_gpx", None)


@pytest.mark.skipif(
    _gpx_reader() is None,
    reason="GPX tracks are not implemented yet: "
    "no learch.demonstrations.tracks.load_gpx reader to fuzz",
)
@FUZZ
@given(text=st.text(max_size=300))
@example(
    text="<?xml version='1.0'?><gpx><trk><trkseg><trkpt lat='x' lon='1'/></trkseg></trk></gpx>"
)
def test_gpx_reader_refuses_anything_cleanly(fuzz, text):
    folder, _, world = fuzz
    path = folder / "fuzz.gpx"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    _must_be_refused_or_read(_gpx_reader(), path, world)
