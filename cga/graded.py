"""Grade-aware fast kernels on compact single-grade arrays.

A *compact* grade-k array holds only the C(5, k) coefficients of grade k, in the order of
:data:`cga.BLADES` within that grade: vectors are ``(..., 5)`` on (e1, e2, e3, e4, e5),
bivectors ``(..., 10)`` on (e12, e13, ..., e45), trivectors ``(..., 10)``, 4-vectors ``(..., 5)``
on (e1234, e1235, e1245, e1345, e2345). :func:`to_multivector` and :func:`from_multivector`
convert to and from full ``(..., 32)`` multivectors.

These kernels skip the dense 32-blade product. Their programs, generated from the metric at
import time, hold only the terms between the grades involved (5 + 20 for vector x vector, 30 for
bivector ∧ vector, 20 for trivector ∧ vector), one multiply and one add per term over a whole
row, as straight-line code would. They run chunk by chunk (8192 items) with the coefficient axis
leading, so every numpy call sweeps a contiguous cache-resident row, and the last operation of
each output writes straight into the ``(..., w)`` result. Batches of up to 2048 items instead
evaluate each term *plane* (the m-th term of every output) in one wide call, which needs far
fewer numpy calls. They check shapes but not finiteness: NaN propagates.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cga import _tables
from cga._checks import check_grade
from cga._tables import BilinearTable

_METRIC = np.array(_tables.METRIC)
_HALF = np.full(3, 0.5)
_CHUNK = 8192  # items per chunk: the rows of a chunk stay cache-resident
_SOURCE, _SIGN = _tables.dual_permutation()
WIDTHS: tuple[int, ...] = tuple(s.stop - s.start for s in _tables.GRADE_SLICES)
"""Number of blades of each grade 0..5: (1, 5, 10, 10, 5, 1)."""

#: A kernel program: for each output row k its terms (i, j, sign), out[k] = Σ sign x[i] y[j].
Program = tuple[tuple[int, tuple[tuple[int, int, float], ...]], ...]


def _program(table: BilinearTable) -> Program:
    counts = np.diff(np.r_[table.starts, len(table.left)])
    groups: dict[int, list[tuple[int, int, float]]] = {}
    for i, j, k, sign in zip(
        table.left, table.right, np.repeat(table.outputs, counts), table.sign, strict=True
    ):
        groups.setdefault(int(k), []).append((int(i), int(j), float(sign)))
    # A positive term first, so that only all-negative outputs need a final negation.
    return tuple((k, tuple(sorted(t, key=lambda term: term[2] < 0))) for k, t in groups.items())


def _planes(program: Program, n_left: int) -> tuple[np.ndarray, np.ndarray]:
    """``program`` as term planes ``(left, right)``, each ``(m, U)``, for outputs 0..U-1 that all
    have m terms; a negative term indexes the negated copy of the left operand (+ n_left)."""
    by_output = dict(program)
    terms = [by_output[k] for k in range(len(by_output))]
    left = np.array(
        [[t[p][0] + n_left * (t[p][2] < 0) for t in terms] for p in range(len(terms[0]))]
    )
    right = np.array([[t[p][1] for t in terms] for p in range(len(terms[0]))])
    return left, right


_INNER: Program = ((0, tuple((i, i, m) for i, m in enumerate(_tables.METRIC))),)
_WEDGE: dict[int, Program] = {r: _program(_tables.graded_outer_table(r, 1)) for r in (1, 2, 3, 4)}
_WEDGE_PLANES = {r: _planes(_WEDGE[r], WIDTHS[r]) for r in _WEDGE}
# Up to this many items, evaluate all the terms of a product at once (few wide numpy calls)
# instead of output by output (many calls on cache-resident rows, which wins on larger batches).
_SMALL = 2048


def _run(
    program: Program,
    x: Sequence[np.ndarray],
    y: Sequence[np.ndarray],
    out: np.ndarray,
    acc: np.ndarray,
    tmp: np.ndarray,
) -> None:
    """Evaluate ``program`` on rows ``x``, ``y`` (each ``(n,)``) into the rows of ``out``.

    Each term costs one multiply and one add over a whole row, as straight-line generated code
    would; ``acc`` and ``tmp`` are ``(n,)`` scratch rows, and the last operation of each output
    writes straight into its row of ``out`` (which may be a strided view).
    """
    for k, terms in program:
        dest = out[k]
        i, j, first = terms[0]
        if len(terms) == 1:
            np.multiply(x[i], y[j], out=dest)
            if first < 0:
                np.negative(dest, out=dest)
            continue
        np.multiply(x[i], y[j], out=acc)
        last = len(terms) - 2
        for n, (i, j, sign) in enumerate(terms[1:]):
            np.multiply(x[i], y[j], out=tmp)
            target = dest if n == last and first > 0 else acc
            (np.add if sign == first else np.subtract)(acc, tmp, out=target)
        if first < 0:
            np.negative(acc, out=dest)


def _run_planes(
    planes: tuple[np.ndarray, np.ndarray], x: np.ndarray, y: np.ndarray, out: np.ndarray
) -> None:
    """Evaluate a uniform program on ``(n_left, n)`` and ``(n_right, n)`` rows at once.

    Per term plane: gather the rows of the signed left operand and of the right one, multiply,
    accumulate; the last add writes into ``out`` ``(U, n)`` (which may be a strided view).
    """
    left, right = planes
    signed = np.concatenate([x, -x])
    acc = signed[left[0]]
    acc *= y[right[0]]
    for p in range(1, len(left)):
        term = signed[left[p]]
        term *= y[right[p]]
        np.add(acc, term, out=out if p == len(left) - 1 else acc)
    if len(left) == 1:
        out[...] = acc


def _compact(value: object, name: str, width: int) -> np.ndarray:
    array = np.asarray(value, dtype=np.float64)
    if array.ndim == 0 or array.shape[-1] != width:
        raise ValueError(f"{name} must have shape (..., {width}), got shape {array.shape}")
    return array


def _flat(arrays: Sequence[np.ndarray]) -> tuple[tuple[int, ...], list[np.ndarray]]:
    """Broadcast the leading axes of ``arrays`` and flatten them to ``(M, m_i)``."""
    shape = arrays[0].shape[:-1]
    if any(a.shape[:-1] != shape for a in arrays):
        shape = np.broadcast_shapes(*(a.shape[:-1] for a in arrays))
        arrays = [np.broadcast_to(a, (*shape, a.shape[-1])) for a in arrays]
    return shape, [a.reshape(-1, a.shape[-1]) for a in arrays]


def embed(x: np.ndarray) -> np.ndarray:
    """Conformal points x + ½|x|² e∞ + e0 as compact vectors on (e1, ..., e5).

    Parameters
    ----------
    x : (..., 3) float64
        Euclidean points, metres.

    Returns
    -------
    (..., 5) float64
        ``(x1, x2, x3, ½|x|² - ½, ½|x|² + ½)``.

    Examples
    --------
    >>> from cga import graded
    >>> graded.embed([1.0, 2.0, 2.0]).tolist()
    [1.0, 2.0, 2.0, 4.0, 5.0]
    """
    points = _compact(x, "x", 3)
    flat = points.reshape(-1, 3)
    out = np.empty((flat.shape[0], 5))
    for i in range(3):  # column by column: long strided loops beat a (n, 3) block copy
        out[:, i] = flat[:, i]
    half = np.square(flat) @ _HALF  # ½|x|², one contiguous pass and a matrix-vector product
    np.subtract(half, 0.5, out=out[:, 3])
    np.add(half, 0.5, out=out[:, 4])
    return out.reshape(*points.shape[:-1], 5)


def project(X: np.ndarray) -> np.ndarray:
    """Euclidean points of compact conformal vectors, normalised by ``-X·e∞``.

    Parameters
    ----------
    X : (..., 5) float64
        Conformal vectors on (e1, ..., e5) with ``X·e∞ != 0``.

    Returns
    -------
    (..., 3) float64
        ``X[..., :3] / (-X·e∞)``; for a conformal point this is the point itself.

    Examples
    --------
    >>> from cga import graded
    >>> graded.project(2 * graded.embed([1.0, -2.0, 0.5])).tolist()
    [1.0, -2.0, 0.5]
    """
    vectors = _compact(X, "X", 5)
    scale = vectors[..., 4] - vectors[..., 3]  # -X·e∞ = X5 - X4
    return vectors[..., :3] / scale[..., None]


def vector_inner(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Inner product ``a · b`` of compact vectors (the metric diag(1, 1, 1, 1, -1)).

    Parameters
    ----------
    a, b : (..., 5) float64
        Vectors on (e1, ..., e5); leading axes broadcast.

    Returns
    -------
    (...,) float64

    Examples
    --------
    >>> from cga import graded
    >>> float(graded.vector_inner(graded.embed([0, 0, 0]), graded.embed([3, 4, 0])))
    -12.5
    """
    return np.einsum("...i,...i->...", _compact(a, "a", 5) * _METRIC, _compact(b, "b", 5))


def vector_gp(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Geometric product of two vectors: its scalar ``a · b`` and bivector ``a ∧ b``.

    Parameters
    ----------
    a, b : (..., 5) float64
        Vectors on (e1, ..., e5); leading axes broadcast.

    Returns
    -------
    scalar : (...,) float64
    bivector : (..., 10) float64
        On (e12, e13, e14, e15, e23, e24, e25, e34, e35, e45).

    Examples
    --------
    >>> import numpy as np
    >>> from cga import graded
    >>> s, B = graded.vector_gp(np.eye(5)[0], np.eye(5)[1])
    >>> float(s), B.tolist()
    (0.0, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    """
    shape, (fa, fb) = _flat([_compact(a, "a", 5), _compact(b, "b", 5)])
    count = fa.shape[0]
    scalar, bivector = np.empty(count), np.empty((count, 10))
    if count <= _SMALL:
        x, y = fa.T.copy(), fb.T.copy()
        np.dot(_METRIC, x * y, out=scalar)
        _run_planes(_WEDGE_PLANES[1], x, y, bivector.T)
        return scalar.reshape(shape), bivector.reshape(*shape, 10)
    # One arena per call for the chunk rows and scratch, reused by every chunk.
    arena = np.empty((12, _CHUNK))
    for s in range(0, count, _CHUNK):
        n = min(_CHUNK, count - s)
        x, y, (acc, tmp) = arena[:5, :n], arena[5:10, :n], arena[10:, :n]
        np.copyto(x, fa[s : s + n].T)
        np.copyto(y, fb[s : s + n].T)
        _run(_INNER, x, y, scalar[None, s : s + n], acc, tmp)
        _run(_WEDGE[1], x, y, bivector[s : s + n].T, acc, tmp)
    return scalar.reshape(shape), bivector.reshape(*shape, 10)


def wedge(*vectors: np.ndarray) -> np.ndarray:
    """Outer product ``v1 ∧ v2 ∧ ... ∧ vk`` of 2 to 5 compact vectors.

    Parameters
    ----------
    *vectors : (..., 5) float64
        Vectors on (e1, ..., e5); leading axes broadcast.

    Returns
    -------
    (..., C(5, k)) float64
        The compact grade-k blade.

    Examples
    --------
    >>> import numpy as np
    >>> from cga import graded
    >>> graded.wedge(*np.eye(5)[:4]).tolist()  # e1 ∧ e2 ∧ e3 ∧ e4
    [1.0, 0.0, 0.0, 0.0, 0.0]
    """
    if not 2 <= len(vectors) <= 5:
        raise ValueError(f"wedge takes 2 to 5 vectors, got {len(vectors)}")
    arrays = [_compact(v, f"vectors[{i}]", 5) for i, v in enumerate(vectors)]
    shape, flat = _flat(arrays)
    count, k = flat[0].shape[0], len(vectors)
    out = np.empty((count, WIDTHS[k]))
    if count <= _SMALL:
        rows = [f.T.copy() for f in flat]
        blade = rows[0]
        for r in range(1, k):
            dest = out.T if r == k - 1 else np.empty((WIDTHS[r + 1], count))
            _run_planes(_WEDGE_PLANES[r], blade, rows[r], dest)
            blade = dest
        return out.reshape(*shape, WIDTHS[k])
    # One arena per call: k input chunks of 5 rows, the intermediate blades, 2 scratch rows.
    sizes = [5] * k + [WIDTHS[r] for r in range(2, k)] + [2]
    arena = np.empty((sum(sizes), _CHUNK))
    bufs = np.split(arena, np.cumsum(sizes)[:-1])
    for s in range(0, count, _CHUNK):
        n = min(_CHUNK, count - s)
        rows = [b[:, :n] for b in bufs[:k]]
        for row, f in zip(rows, flat, strict=True):
            np.copyto(row, f[s : s + n].T)
        acc, tmp = bufs[-1][:, :n]
        blade = rows[0]
        for r in range(1, k):
            dest = out[s : s + n].T if r == k - 1 else bufs[k + r - 1][:, :n]
            _run(_WEDGE[r], blade, rows[r], dest, acc, tmp)
            blade = dest
    return out.reshape(*shape, WIDTHS[k])


def dual_compact(part: np.ndarray, k: int) -> np.ndarray:
    """Dual ``A I⁻¹`` of a compact grade-k array: a compact grade-(5 - k) array.

    Parameters
    ----------
    part : (..., C(5, k)) float64
    k : int
        Grade of ``part``, 0..5.

    Returns
    -------
    (..., C(5, 5 - k)) float64

    Examples
    --------
    >>> import numpy as np
    >>> from cga import graded
    >>> (graded.dual_compact(np.eye(5)[4], 4) + 0.0).tolist()  # e2345 I^-1 = e1
    [1.0, 0.0, 0.0, 0.0, 0.0]
    """
    k = check_grade(k)
    array = _compact(part, "part", WIDTHS[k])
    sl_in, sl_out = _tables.GRADE_SLICES[k], _tables.GRADE_SLICES[5 - k]
    source = _SOURCE[sl_out] - sl_in.start
    return array[..., source] * _SIGN[sl_out]


def to_multivector(part: np.ndarray, k: int) -> np.ndarray:
    """A full ``(..., 32)`` multivector holding the compact grade-k ``part``.

    Examples
    --------
    >>> from cga import graded
    >>> int(graded.to_multivector([1.0, 2, 3, 4, 5], 1).nonzero()[0][0])
    1
    """
    k = check_grade(k)
    array = _compact(part, "part", WIDTHS[k])
    out = np.zeros((*array.shape[:-1], 32))
    out[..., _tables.GRADE_SLICES[k]] = array
    return out


def from_multivector(mv: np.ndarray, k: int) -> np.ndarray:
    """The compact grade-k coefficients of a full ``(..., 32)`` multivector (a copy).

    Examples
    --------
    >>> import numpy as np
    >>> from cga import graded
    >>> graded.from_multivector(np.arange(32.0), 4).tolist()
    [26.0, 27.0, 28.0, 29.0, 30.0]
    """
    k = check_grade(k)
    return _compact(mv, "mv", 32)[..., _tables.GRADE_SLICES[k]].copy()
