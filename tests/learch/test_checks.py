"""The shared validators (learch.checks, learch.grid) and the container checks of learch.fileio:
exact small cases, then properties over any input."""

from __future__ import annotations

import io
import json
import math
import warnings
import zipfile

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from learch.checks import (
    MAX_COORDINATE_M,
    MAX_LENGTH_M,
    MAX_NPZ_BYTES,
    check_array,
    check_count,
    check_finite,
    check_history,
    check_integer,
    check_length,
    check_point,
    check_polyline,
    check_seed,
    check_unique_ids,
)
from learch.errors import FormatError, InputError
from learch.fileio import load_npz, parse_json, read_json, save_npz
from learch.grid import check_cell_size, check_cells, first_outside, inside, xy_to_cells

# -- exact cases -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("value", "expected"),
    [(3, 3), (np.int64(-2), -2), (4.0, 4), (np.uint8(7), 7), (2**70, 2**70)],
)
def test_integers_accepted(value, expected):
    assert check_integer(value, "n") == expected


@pytest.mark.parametrize("value", [True, np.True_, 3.5, math.nan, math.inf, "3", None, [3], 1j])
def test_non_integers_refused(value):
    with pytest.raises(InputError, match="n must be an integer"):
        check_integer(value, "n")


def test_seed_and_count_ranges():
    assert check_seed(0) == 0 and check_seed(2**63 - 1) == 2**63 - 1
    for bad in (-1, 2**63, -(2**63) - 1):
        with pytest.raises(InputError, match=r"--seed must be an integer in \[0, 2\*\*63 - 1\]"):
            check_seed(bad, "--seed")
    assert check_count(0, "n", limit=5, minimum=0) == 0
    with pytest.raises(InputError, match=r"--n must be an integer in \[1, 5\], got 6"):
        check_count(6, "--n", limit=5)


@pytest.mark.parametrize(
    "value", [True, False, "1", b"1", None, 1j, np.complex128(1), [1.0], {"m": 1}, np.bool_(1)]
)
def test_finite_refuses_what_is_not_a_real_number(value):
    with pytest.raises(InputError, match="x must be a real number"):
        check_finite(value, "x")


def test_finite_range_and_non_finite():
    assert check_finite(np.float32(0.5), "x", 0, 1) == 0.5
    for bad in (math.nan, math.inf, -math.inf, 1.5):
        with pytest.raises(InputError, match=r"x must be a finite number in \[0, 1\]"):
            check_finite(bad, "x", 0, 1)


@pytest.mark.parametrize(
    "value", [0, -1.0, math.nan, math.inf, 1e308, MAX_LENGTH_M * 2, True, "0.5", None, [0.5], 1j]
)
def test_lengths_and_cell_sizes_refused(value):
    for check in (check_length, check_cell_size):
        with pytest.raises(InputError, match=r"cell_size must be a finite number > 0 m, got"):
            check(value, "cell_size")


def test_lengths_accepted():
    assert check_cell_size(4) == 4.0 and isinstance(check_cell_size(4), float)
    assert check_length(np.float64(0.5), "resolution") == 0.5
    assert check_length(MAX_LENGTH_M, "size_m") == MAX_LENGTH_M
    assert check_length(5e-324, "resolution") == 5e-324  # tiny, but a length: counts are checked


@pytest.mark.parametrize(
    "value",
    ["ab", 5, None, {"x": 0, "y": 0}, [None, 0], [1.0], [1, 2, 3], [True, 0], [0, math.nan],
     np.zeros((2, 1)), [MAX_COORDINATE_M * 2, 0]],
)  # fmt: skip
def test_points_refused(value):
    with pytest.raises(InputError, match=r"origin must be two finite numbers \(x, y\)"):
        check_point(value, "origin")


def test_points_accepted():
    assert check_point((1, 2.5), "origin") == (1.0, 2.5)
    assert check_point(np.array([3.0, -4.0]), "origin") == (3.0, -4.0)


@pytest.mark.parametrize(
    ("value", "match"),
    [
        (np.array(["1", "2"]), "dtype <U1"),
        (np.array([True]), "dtype bool"),
        (np.array([1j]), "dtype complex128"),
        (np.array([None]), "dtype object"),
        ([[1.0], [2.0, 3.0]], "must be an array of real numbers"),
        ([2**70], "dtype object"),
        (np.zeros((3, 3)), r"shape \(N, 2\), got shape \(3, 3\)"),
        (np.array([[1.0, math.nan]]), "1 NaN or infinite"),
    ],
)
def test_arrays_refused(value, match):
    with pytest.raises(InputError, match=match):
        check_array(value, "a", shape=(None, 2))


def test_integer_arrays():
    out = check_array(np.array([1, 2], np.uint8), "seed", kind="integer")
    assert out.dtype == np.int64 and out.tolist() == [1, 2]
    with pytest.raises(InputError, match="must hold integers, got dtype float64"):
        check_array(np.array([1e30]), "seed", kind="integer")
    with pytest.raises(InputError, match="beyond 2"):
        check_array(np.array([2**64 - 1], np.uint64), "seed", kind="integer")


def test_array_is_a_copy():
    a = np.zeros((2, 2))
    assert not np.shares_memory(check_array(a, "a"), a)


def test_polylines():
    xy = check_polyline([[0, 0], [1, 2]], "path")
    assert xy.dtype == np.float64 and xy.shape == (2, 2)
    assert check_polyline([[1.0, 1.0]], "cells", min_points=1).shape == (1, 2)
    with pytest.raises(InputError, match=r"path must be a \(K >= 2, 2\).*at least 2 points; got 1"):
        check_polyline([[0.0, 0.0]], "path")
    with pytest.raises(InputError, match=r"xy must be a \(K >= 1, 2\).*got 0"):
        check_polyline(np.zeros((0, 2)), "xy", min_points=1)
    with pytest.raises(InputError, match="path: point 1 has a NaN or infinite coordinate"):
        check_polyline([[0, 0], [math.inf, 1]], "path")
    for bad in ([[True, False], [True, True]], [["10", "10"], ["12", "12"]], "path"):
        with pytest.raises(InputError, match="path must hold real numbers"):
            check_polyline(bad, "path")


def test_unique_ids():
    assert check_unique_ids(["a", "b"], "worlds") == ["a", "b"]
    with pytest.raises(InputError, match="worlds: world_id 'a' is given twice"):
        check_unique_ids(["a", "b", "a"], "worlds")
    with pytest.raises(InputError, match=r"world_id 'b' of 3\.npz is given twice.*id of 2\.npz"):
        check_unique_ids(["a", "b", "b"], "--world", ["1.npz", "2.npz", "3.npz"])


def test_history():
    records = [{"iteration": 1, "objective": 2.5, "val_precision": None, "fit_reason": "gtol"}]
    assert check_history(records, "h") == records
    for bad, match in [
        ("abc", "h must be a list of records"),
        (None, "h must be a list of records"),
        ({"eta": 1}, "h must be a list of records"),
        ([1, 2], r"h\[0\] must be a record"),
        ([["objective", 1.0]], r"h\[0\] must be a record"),
        ([{"objective": "low"}], r"h\[0\].objective must be a number or null"),
        ([{"objective": True}], r"h\[0\].objective must be a number or null"),
        ([{"fit_reason": 3}], r"h\[0\].fit_reason must be a string"),
    ]:
        with pytest.raises(InputError, match=match):
            check_history(bad, "h")


def test_cells():
    assert check_cells([[0, 1], [1, 1]], shape=(2, 2)).dtype == np.int64
    for bad, match in [
        (np.array([[0.0, 1.0]]), "must hold integers"),  # integral floats too
        (np.array([[True, False]]), "must hold integers"),
        (np.zeros((0, 2), int), r"\(K >= 1, 2\)"),
        (np.zeros((3,), int), r"\(K >= 1, 2\)"),
        ([[0, 0], [1]], r"\(K >= 1, 2\)"),
        (np.array([[2**64 - 1, 0]], np.uint64), "beyond"),
    ]:
        with pytest.raises(InputError, match=match):
            check_cells(bad, "cells")
    with pytest.raises(InputError, match=r"cells\[1\] = \(2, 0\) lies outside the 2x2 grid"):
        check_cells([[0, 0], [2, 0]], shape=(2, 2))
    assert check_cells(np.zeros((0, 2)), min_cells=0).shape == (0, 2)


def test_inside_and_first_outside():
    cells = np.array([[0, 0], [1, 2], [-1, 0], [0, 3]])
    assert inside(cells, (2, 3)).tolist() == [True, True, False, False]
    assert first_outside(cells, (2, 3)) == 2
    assert first_outside(cells[:2], (2, 3)) is None


def test_far_points_map_outside_without_a_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cells = xy_to_cells(np.array([[np.nan, 0.0], [1e308, -1e308], [np.inf, 1.0]]), 1e-6)
    assert not inside(cells, (10**6, 10**6)).any()


# -- files -------------------------------------------------------------------------------------


def test_json_failures_name_the_file(tmp_path):
    path = tmp_path / "deep.json"
    path.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(FormatError, match=r"deep\.json: not valid JSON \(nested too deeply\)"):
        read_json(path)
    path.write_bytes(b"\xff\xfe{}")
    with pytest.raises(FormatError, match=r"deep\.json: not valid JSON"):
        read_json(path)
    with pytest.raises(FormatError, match="here: not valid JSON"):
        parse_json("1" * 5000, "here")  # more digits than int() converts


def _npy(header_shape, dtype="<f8", data=b"\x00" * 64) -> bytes:
    out = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        out, {"descr": dtype, "fortran_order": False, "shape": header_shape}
    )
    return out.getvalue() + data


def _zip(name: str, data: bytes | str):
    def make(path):
        with zipfile.ZipFile(path, "w") as archive:
            archive.writestr(name, data)

    return make


def _plain_npy(path):
    with open(path, "wb") as handle:
        np.save(handle, np.zeros(3))


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (_plain_npy, "not a readable .npz"),
        (lambda p: p.write_bytes(b"\x80\x04not a zip"), "not a readable .npz"),
        (
            _zip("elevation.npy", _npy((10**5, 10**5))),
            rf"field elevation: its header declares shape \(100000, 100000\).*{MAX_NPZ_BYTES}",
        ),
        (_zip("elevation.npy", "not an array"), "member 'elevation.npy' is not an .npy array"),
        (_zip("notes.txt", "hello"), "member 'notes.txt' is not an .npy array"),
        (_zip("elevation.npy/", ""), "member 'elevation.npy/' is not an .npy array"),
        (_zip("a.npy", _npy((2,), "|O")), "field a: holds Python objects"),
        (_zip("a.npy", _npy((2,), "<U3")), "field a: an array of <U3, not of numbers"),
        (_zip("a.npy", _npy((2,), "<c16")), "field a: an array of complex128, not of numbers"),
    ],
)
def test_npz_containers_refused_from_their_headers(tmp_path, make, match):
    path = tmp_path / "bad.npz"
    make(path)
    with pytest.raises(FormatError, match=match):
        load_npz(path)


@pytest.mark.parametrize(
    ("meta", "match"),
    [
        ([1, 2], "the metadata must be a JSON object, got list"),
        (None, "the metadata must be a JSON object, got NoneType"),
        ("roughnav.world", "the metadata must be a JSON object, got str"),
    ],
)
def test_npz_metadata_must_be_an_object(tmp_path, meta, match):
    path = tmp_path / "m.npz"
    raw = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    with open(path, "wb") as handle:
        np.savez(handle, a=np.zeros(2), __meta__=raw)
    with pytest.raises(FormatError, match=f"field __meta__: {match}"):
        load_npz(path)


def test_npz_round_trip(tmp_path):
    save_npz(tmp_path / "ok.npz", {"a": np.arange(3)}, {"k": [1, 2]})
    arrays, meta = load_npz(tmp_path / "ok.npz")
    assert arrays["a"].tolist() == [0, 1, 2] and meta == {"k": [1, 2]}


# -- properties --------------------------------------------------------------------------------

ANY_ARRAY = st.sampled_from(
    [np.float64, np.float32, np.int64, np.int8, np.uint8, np.uint64, np.bool_, np.complex128, "U3"]
).flatmap(lambda dtype: hnp.arrays(dtype, hnp.array_shapes(min_dims=0, max_dims=3, max_side=5)))


@settings(max_examples=200, deadline=None)
@given(value=ANY_ARRAY, min_points=st.integers(1, 3))
def test_polyline_is_returned_exactly_or_refused_cleanly(value, min_points):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            out = check_polyline(value, "xy", min_points)
        except InputError:
            ok = (
                value.dtype.kind in "iuf"
                and value.ndim == 2
                and value.shape[1] == 2
                and len(value) >= min_points
                and np.all(np.isfinite(value.astype(np.float64)))
            )
            assert not ok, "a valid polyline was refused"
            return
    assert value.dtype.kind in "iuf" and out.shape == value.shape
    np.testing.assert_array_equal(out, value.astype(np.float64))


@settings(max_examples=200, deadline=None)
@given(value=ANY_ARRAY, shape=st.tuples(st.integers(1, 6), st.integers(1, 6)))
def test_cells_are_integers_on_the_grid_or_refused(value, shape):
    try:
        out = check_cells(value, "cells", shape)
    except InputError:
        return
    assert value.dtype.kind in "iu" and len(out) >= 1
    assert inside(out, shape).all() and first_outside(out, shape) is None


@given(
    st.floats(allow_nan=True, allow_infinity=True)
    | st.integers(-(10**300), 10**300)
    | st.booleans()
    | st.text(),
)
def test_finite_returns_exactly_the_number_or_refuses(value):
    try:
        out = check_finite(value, "x")
    except InputError:
        assert isinstance(value, bool | str) or not math.isfinite(float(value))
        return
    assert not isinstance(value, bool) and out == float(value) and math.isfinite(out)


@given(st.lists(st.sampled_from("abcde"), max_size=8))
def test_unique_ids_refused_exactly_when_repeated(ids):
    try:
        assert check_unique_ids(ids, "w") == ids
    except InputError:
        assert len(set(ids)) < len(ids)
        return
    assert len(set(ids)) == len(ids)


@settings(max_examples=100, deadline=None)
@given(
    xy=hnp.arrays(np.float64, (4, 2), elements=st.floats(allow_nan=True, allow_infinity=True)),
    h=st.floats(1e-6, 1e6),
)
def test_xy_to_cells_never_warns_and_agrees_with_the_convention(xy, h):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cells = xy_to_cells(xy, h)
    assert cells.dtype == np.int64
    with np.errstate(over="ignore", invalid="ignore"):
        small = np.all(np.isfinite(xy), axis=1) & np.all(np.abs(xy / h) < 2**40, axis=1)
    np.testing.assert_array_equal(cells[small], np.floor(xy[small] / h)[:, ::-1].astype(np.int64))


ANY_VALUE = st.recursive(
    st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=20),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=5), inner),
    max_leaves=30,
) | hnp.arrays(np.float64, hnp.array_shapes(max_dims=3, max_side=6))


@settings(max_examples=200, deadline=None)
@given(value=ANY_VALUE)
def test_every_refusal_is_one_short_line(value):
    checks = [
        lambda v: check_integer(v, "n"),
        lambda v: check_finite(v, "x"),
        lambda v: check_length(v, "cell_size"),
        lambda v: check_point(v, "origin"),
        lambda v: check_polyline(v, "xy"),
        lambda v: check_history(v, "history"),
        lambda v: check_cells(v, "cells"),
    ]
    for check in checks:
        try:
            check(value)
        except InputError as exc:
            assert "\n" not in str(exc) and len(str(exc)) < 300, str(exc)


@pytest.mark.parametrize("key", ["\n", "a b", "x" * 500, ""])
def test_a_history_field_that_is_not_a_name_is_quoted_on_one_line(key):
    with pytest.raises(InputError) as caught:
        check_history([{key: False}], "history")
    message = str(caught.value)
    assert "\n" not in message and len(message) < 200, message
    assert message.startswith("history[0][") and message.endswith("got False")
