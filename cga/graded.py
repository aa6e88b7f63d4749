"""Grade-aware fast kernels on compact single-grade arrays.

A *compact* grade-k array holds only the C(5, k) coefficients of grade k, in the order of
:data:`cga.BLADES` within that grade: vectors are ``(..., 5)`` on (e1, e2, e3, e4, e5),
bivectors ``(..., 10)`` on (e12, e13, ..., e45), trivectors ``(..., 10)``, 4-vectors ``(..., 5)``
on (e1234, e1235, e1245, e1345, e2345). :func:`to_multivector` and :func:`from_multivector`
convert to and from full ``(..., 32)`` multivectors.

These kernels skip the dense 32-blade product: their tables hold only the terms between the
grades involved (25 for vector x vector, 30 for bivector ∧ vector, 20 for trivector ∧ vector),
and they run chunk by chunk with the coefficient axis leading, so that each numpy call sweeps a
long contiguous cache-resident row. They check shapes but not finiteness: NaN propagates.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from cga import _tables
from cga._checks import check_grade
from cga._tables import BilinearTable

_METRIC = np.array(_tables.METRIC)
_CHUNK = 2048  # items per chunk: every temporary of a chunk fits in L2
_WEDGE = {r: _tables.graded_outer_table(r, 1) for r in (1, 2, 3, 4)}
_SOURCE, _SIGN = _tables.dual_permutation()
WIDTHS: tuple[int, ...] = tuple(s.stop - s.start for s in _tables.GRADE_SLICES)
"""Number of blades of each grade 0..5: (1, 5, 10, 10, 5, 1)."""


def _signed_gather(table: BilinearTable, left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Evaluate ``table`` on component-major operands ``(n_left, n)`` and ``(n_right, n)``."""
    both = np.concatenate([left, -left])
    terms = both[table.left + left.shape[0] * (table.sign < 0)]
    terms *= right[table.right]
    return np.add.reduceat(terms, table.starts, axis=0)


def _compact(value: object, name: str, width: int) -> np.ndarray:
    array = np.asarray(value, dtype=np.float64)
    if array.ndim == 0 or array.shape[-1] != width:
        raise ValueError(f"{name} must have shape (..., {width}), got shape {array.shape}")
    return array


def _chunked(
    kernel: Callable[..., Sequence[np.ndarray]],
    arrays: Sequence[np.ndarray],
    widths: Sequence[int],
) -> list[np.ndarray]:
    """Run ``kernel`` on component-major chunks of the broadcast ``arrays``.

    ``kernel`` takes ``(m_i, n)`` views and returns ``(w_j, n)`` arrays, written into
    ``(..., w_j)`` outputs.
    """
    shape = np.broadcast_shapes(*(a.shape[:-1] for a in arrays))
    flat = [np.broadcast_to(a, (*shape, a.shape[-1])).reshape(-1, a.shape[-1]) for a in arrays]
    count = flat[0].shape[0]
    outs = [np.empty((count, w)) for w in widths]
    for s in range(0, count, _CHUNK):
        results = kernel(*(a[s : s + _CHUNK].T for a in flat))
        for out, res in zip(outs, results, strict=True):
            out[s : s + _CHUNK] = res.T
    return [o.reshape(*shape, o.shape[-1]) for o in outs]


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
    out = np.empty((*points.shape[:-1], 5))
    for i in range(3):
        out[..., i] = points[..., i]
    half = np.einsum("...i,...i->...", points, points)
    half *= 0.5
    np.subtract(half, 0.5, out=out[..., 3])
    np.add(half, 0.5, out=out[..., 4])
    return out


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


def _vector_gp_kernel(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    scalar = np.einsum("in,in->n", a * _METRIC[:, None], b)
    return scalar[None], _signed_gather(_WEDGE[1], a, b)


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
    scalar, bivector = _chunked(
        _vector_gp_kernel, [_compact(a, "a", 5), _compact(b, "b", 5)], [1, 10]
    )
    return scalar[..., 0], bivector


def _wedge_kernel(*vectors: np.ndarray) -> tuple[np.ndarray]:
    blade = vectors[0]
    for r, v in enumerate(vectors[1:], start=1):
        blade = _signed_gather(_WEDGE[r], blade, v)
    return (blade,)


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
    return _chunked(_wedge_kernel, arrays, [WIDTHS[len(vectors)]])[0]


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
