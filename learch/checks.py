"""Validators shared by every public boundary: one per concept, with the strictest behaviour.

Each raises :class:`learch.errors.InputError` naming the value, what it is, and the allowed
range. Grid concepts (cell size, cells, inside the grid) live in :mod:`learch.grid`; these are
the others: integers, seeds and bounded counts, real numbers, lengths and points, real arrays
and polylines, unique world ids, and the limits below.

Types are checked, not coerced: a boolean is not a number, a string of digits is not a number,
a complex number is not a real one, and a float is an integer only when it is integral. This
module imports numpy only inside the array checks, so that the configs (which must stay cheap
to import) can use the scalar ones.

>>> check_seed(3, "--seed")
3
>>> check_count(10, "--n", limit=1000)
10

Limits
------
Sizes derived from inputs (samples, pixels, cells, draws) are checked against these before
anything of that size is allocated; each refusal names the limit.
"""

from __future__ import annotations

import math
import numbers
import operator
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from learch.errors import InputError

__all__ = [
    "MAX_BOOTSTRAP",
    "MAX_COORDINATE_M",
    "MAX_DEMOS",
    "MAX_ELEVATION_M",
    "MAX_HIDDEN_LAYERS",
    "MAX_HIDDEN_UNITS",
    "MAX_IMPORT_SAMPLES",
    "MAX_LENGTH_M",
    "MAX_NPZ_BYTES",
    "MAX_PIXELS",
    "MAX_SAMPLES",
    "MAX_SAMPLES_PER_SIDE",
    "MAX_SEED",
    "check_array",
    "check_count",
    "check_finite",
    "check_history",
    "check_integer",
    "check_length",
    "check_point",
    "check_polyline",
    "check_seed",
    "check_unique_ids",
    "shown",
]

MAX_SEED = 2**63 - 1
"""Largest seed accepted (numpy's ``SeedSequence`` takes any non-negative integer; torch's
generators take 64-bit ones)."""
MAX_LENGTH_M = 1e6
"""Longest length (a cell size, a resolution, a map edge, a pixel size) accepted, metres: a
flat 8-connected grid of 1000 km cells means nothing, and larger values overflow the derived
distances."""
MAX_COORDINATE_M = 1e8
"""Largest absolute map coordinate (an origin, a point), metres: ten times any projected
(UTM) coordinate on Earth."""
MAX_ELEVATION_M = 1e5
"""Largest absolute elevation, metres: ten times the height of Mount Everest."""
MAX_SAMPLES_PER_SIDE = 8192
"""Longest side, in samples, of a generated world (4096 m at the default 0.5 m)."""
MAX_SAMPLES = MAX_SAMPLES_PER_SIDE**2
"""Most elevation samples of any world (generated, imported or read): 512 MiB of float64."""
MAX_IMPORT_SAMPLES = 4096 * 4096
"""Most samples of the grid a DEM or heightmap is resampled onto by an import."""
MAX_PIXELS = 8192 * 8192
"""Most pixels of a heightmap image, read from its header before it is decoded."""
MAX_NPZ_BYTES = 2 * 2**30
"""Most bytes the arrays of one ``.npz`` may declare (2 GiB), read from the member headers
before any member is read."""
MAX_DEMOS = 100_000
"""Most demonstrations generated in one call (an experiment's split, ``demos generate``)."""
MAX_BOOTSTRAP = 1_000_000
"""Most bootstrap resamples of one summary (:func:`learch.evaluation.metrics.summarize`)."""
MAX_HIDDEN_UNITS = 4096
"""Most units of one layer of a regressor: each hidden layer of an MLP, and its input width."""
MAX_HIDDEN_LAYERS = 16
"""Most hidden layers of an MLP regressor."""


# -- scalars -----------------------------------------------------------------------------------


def shown(value: object, limit: int = 60) -> str:
    """``repr(value)`` for an error message: on one line, and cut to about ``limit`` characters.

    >>> shown(list(range(100)), 20)
    '[0, 1, 2, 3, 4, 5...'
    """
    text = " ".join(repr(value).split())
    return text if len(text) <= limit else text[: limit - 3].rstrip(" ,") + "..."


def check_integer(value: object, name: str) -> int:
    """An integer: ``int`` or a numpy integer, or an integral float; never a boolean or a string.

    >>> check_integer(3.0, "n"), check_integer(4, "n")
    (3, 4)
    >>> check_integer(3.5, "n")
    Traceback (most recent call last):
    ...
    learch.errors.InputError: n must be an integer, got 3.5
    """
    if isinstance(value, bool) or getattr(getattr(value, "dtype", None), "kind", "") == "b":
        raise InputError(f"{name} must be an integer, got {shown(value)}")
    try:
        return operator.index(value)  # int, numpy integers; not floats or strings
    except TypeError:
        if isinstance(value, numbers.Real) and math.isfinite(value) and float(value).is_integer():
            return int(value)
        raise InputError(f"{name} must be an integer, got {shown(value)}") from None


def check_seed(value: object, name: str = "seed") -> int:
    """A seed: an integer in ``[0, MAX_SEED]``."""
    seed = check_integer(value, name)
    if not 0 <= seed <= MAX_SEED:
        raise InputError(f"{name} must be an integer in [0, 2**63 - 1], got {seed}")
    return seed


def check_count(value: object, name: str, limit: int, minimum: int = 1) -> int:
    """A count in ``[minimum, limit]``; the limit is named in the message.

    >>> check_count(10**9, "--n", limit=100_000)
    Traceback (most recent call last):
    ...
    learch.errors.InputError: --n must be an integer in [1, 100000], got 1000000000
    """
    count = check_integer(value, name)
    if not minimum <= count <= limit:
        raise InputError(f"{name} must be an integer in [{minimum}, {limit}], got {count}")
    return count


def check_finite(value: object, name: str, low: float = -math.inf, high: float = math.inf) -> float:
    """A finite real number in ``[low, high]``; booleans, strings and complex numbers are refused.

    >>> check_finite(2, "x", 0, 5)
    2.0
    >>> check_finite(True, "x")
    Traceback (most recent call last):
    ...
    learch.errors.InputError: x must be a real number, got True
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"{name} must be a real number, got {shown(value)}")
    try:
        number = float(value)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{name} must be a real number, got {shown(value)}") from None
    if not (math.isfinite(number) and low <= number <= high):
        raise InputError(
            f"{name} must be a finite number in [{low:g}, {high:g}], got {shown(value)}"
        )
    return number


def check_length(value: object, name: str) -> float:
    """A length in metres: a real number in ``(0, MAX_LENGTH_M]``.

    :func:`learch.grid.check_cell_size` is this check for cell sizes and resolutions.

    >>> check_length(0.5, "resolution")
    0.5
    >>> check_length(1e308, "size_m")
    Traceback (most recent call last):
    ...
    learch.errors.InputError: size_m must be a finite number > 0 m, got 1e+308; at most 1e+06 m
    """
    number = float(value) if isinstance(value, numbers.Real) else math.nan
    if isinstance(value, bool) or not (math.isfinite(number) and 0 < number <= MAX_LENGTH_M):
        raise InputError(
            f"{name} must be a finite number > 0 m, got {shown(value)}; at most {MAX_LENGTH_M:g} m"
        )
    return number


def check_point(value: object, name: str) -> tuple[float, float]:
    """Two finite coordinates ``(x, y)`` in metres, each of absolute value ``<= MAX_COORDINATE_M``.

    A list, a tuple or a one-dimensional array of two real numbers; nothing else (not a string,
    not a mapping).

    >>> check_point([1, 2.5], "origin")
    (1.0, 2.5)
    """
    message = f"{name} must be two finite numbers (x, y) in metres, got {shown(value)}"
    if isinstance(value, str | bytes) or not isinstance(value, Sequence | _ndarray()):
        raise InputError(message)
    if getattr(value, "ndim", 1) != 1 or len(value) != 2:
        raise InputError(message)
    try:
        return tuple(  # type: ignore[return-value]
            check_finite(v, name, -MAX_COORDINATE_M, MAX_COORDINATE_M) for v in value
        )
    except InputError:
        raise InputError(f"{message}; each within +-{MAX_COORDINATE_M:g} m") from None


def _ndarray() -> type:
    import numpy as np

    return np.ndarray


# -- arrays ------------------------------------------------------------------------------------

_KINDS = {"real": ("iuf", "real numbers"), "integer": ("iu", "integers")}


def check_array(
    value: Any,
    name: str,
    *,
    kind: str = "real",
    shape: tuple[int | None, ...] | None = None,
    finite: bool = True,
) -> Any:
    """An array of real numbers (``kind="real"``, as float64) or of integers (``"integer"``,
    as int64), of ``shape`` (``None`` entries are free), all finite unless ``finite=False``.

    Booleans, strings, bytes, complex numbers and objects are refused whatever they hold; an
    integer array is not accepted as floats silently, nor floats as integers.

    Returns
    -------
    ndarray
        A new float64 or int64 array (never a view of ``value``).

    Examples
    --------
    >>> check_array([[1, 2]], "xy", shape=(None, 2)).dtype.name
    'float64'
    >>> check_array([True, False], "mask")
    Traceback (most recent call last):
    ...
    learch.errors.InputError: mask must hold real numbers, got dtype bool
    """
    import numpy as np

    kinds, what = _KINDS[kind]
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{name} must be an array of {what}, got {type(value).__name__}") from None
    if arr.dtype.kind not in kinds:
        raise InputError(f"{name} must hold {what}, got dtype {arr.dtype}")
    if shape is not None and (
        arr.ndim != len(shape)
        or any(want is not None and got != want for got, want in zip(arr.shape, shape, strict=True))
    ):
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape)
        want += ",)" if len(shape) == 1 else ")"
        raise InputError(f"{name} must be an array of shape {want}, got shape {arr.shape}")
    if kind == "integer":
        if arr.dtype.kind == "u" and arr.size and int(arr.max()) > np.iinfo(np.int64).max:
            raise InputError(f"{name} holds integers beyond 2**63 - 1")
        return arr.astype(np.int64)
    out = arr.astype(np.float64)
    if finite and not np.all(np.isfinite(out)):
        bad = int(np.count_nonzero(~np.isfinite(out)))
        raise InputError(f"{name} holds {bad} NaN or infinite values; all must be finite")
    return out


def check_polyline(xy: Any, name: str, min_points: int = 2) -> Any:
    """A polyline: a ``(K, 2)`` float64 array of finite ``(x, y)`` metres, ``K >= min_points``.

    The one polyline check: tracks, demonstrations, driven paths and recorded paths need
    ``K >= 2``; a set of cell centres (a planned path may be one cell) passes ``min_points=1``.

    Examples
    --------
    >>> check_polyline([[0, 0], [1, 2]], "path").tolist()
    [[0.0, 0.0], [1.0, 2.0]]
    >>> check_polyline([[0.0, 0.0]], "path")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    learch.errors.InputError: path must be a (K >= 2, 2) array ..., at least 2 points; got 1
    """
    import numpy as np

    arr = check_array(xy, name, finite=False)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(
            f"{name} must be a (K >= {min_points}, 2) array of (x, y) metres, got shape {arr.shape}"
        )
    if len(arr) < min_points:
        points = "point" if min_points == 1 else "points"
        raise InputError(
            f"{name} must be a (K >= {min_points}, 2) array of (x, y) metres, at least "
            f"{min_points} {points}; got {len(arr)}"
        )
    bad = np.flatnonzero(~np.all(np.isfinite(arr), axis=1))
    if bad.size:
        raise InputError(f"{name}: point {bad[0]} has a NaN or infinite coordinate")
    return arr


# -- records -----------------------------------------------------------------------------------

HISTORY_TEXT = ("fit_reason",)
"""Fields of a training-history record that hold text; every other field holds a number or None."""


def check_history(records: Any, name: str) -> list[dict]:
    """A training history: a list of records (mappings) whose fields are real numbers or None,
    except :data:`HISTORY_TEXT` fields, which are strings.

    The one check of the per-iteration log of :func:`learch.learning.train.train`, as a model
    folder stores it and as the figures and reports read it.

    >>> check_history([{"objective": 2.0, "val_precision": None}], "history")
    [{'objective': 2.0, 'val_precision': None}]
    >>> check_history([{"objective": "low"}], "history")
    Traceback (most recent call last):
    ...
    learch.errors.InputError: history[0].objective must be a number or null, got 'low'
    """
    if isinstance(records, str | bytes) or not isinstance(records, Sequence):
        raise InputError(f"{name} must be a list of records (objects), got {shown(records)}")
    out = []
    for i, record in enumerate(records):
        if not isinstance(record, Mapping):
            raise InputError(f"{name}[{i}] must be a record (an object), got {shown(record)}")
        for key, value in record.items():
            if key in HISTORY_TEXT:
                ok, what = isinstance(value, str), "a string"
            else:
                ok = value is None or (
                    isinstance(value, numbers.Real) and not isinstance(value, bool)
                )
                what = "a number or null"
            if not ok:
                # a key that is not a short plain name (a newline, a long string) is quoted, cut
                plain = str(key).isidentifier() and len(str(key)) <= 40
                field = f".{key}" if plain else f"[{shown(key, 40)}]"
                raise InputError(f"{name}[{i}]{field} must be {what}, got {shown(value)}")
        out.append(dict(record))
    return out


# -- identities --------------------------------------------------------------------------------


def check_unique_ids(
    ids: Iterable[str], where: str, sources: Sequence[object] | None = None
) -> list[str]:
    """``ids`` as a list, refusing any id given twice (never silently keeping the last).

    ``sources`` (one per id, e.g. the files the worlds were read from) are named in the message.

    >>> check_unique_ids(["a", "b", "a"], "--world", ["x.npz", "y.npz", "z.npz"])
    Traceback (most recent call last):
    ...
    learch.errors.InputError: --world: world_id 'a' of z.npz is given twice: ... the id of x.npz
    """
    seen: dict[str, int] = {}
    out = []
    for i, world_id in enumerate(ids):
        if world_id in seen:
            if sources is None:
                raise InputError(f"{where}: world_id {world_id!r} is given twice")
            raise InputError(
                f"{where}: world_id {world_id!r} of {sources[i]} is given twice: it is also the "
                f"id of {sources[seen[world_id]]}"
            )
        seen[world_id] = i
        out.append(world_id)
    return out
