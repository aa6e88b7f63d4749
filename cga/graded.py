"""Grade-aware fast kernels on compact single-grade arrays.

A *compact* grade-k array holds only the C(5, k) coefficients of grade k, in the order of
:data:`cga.BLADES` within that grade: vectors are ``(..., 5)`` on (e1, e2, e3, e4, e5),
bivectors ``(..., 10)`` on (e12, e13, ..., e45), trivectors ``(..., 10)``, 4-vectors ``(..., 5)``
on (e1234, e1235, e1245, e1345, e2345). :func:`to_multivector` and :func:`from_multivector`
convert to and from full ``(..., 32)`` multivectors.

These kernels skip the dense 32-blade product. Their programs, generated from the metric by
:mod:`cga._codegen`, hold only the terms between the grades involved (5 + 20 for vector x
vector, 20 + 30 + 20 + 5 for the outer products), and are compiled by numba as straight-line
code (:mod:`cga._kernels`): one loop over the items of the ``(M, w)`` rows, each item's
coefficients loaded once, combined in registers and stored once into the ``(..., w)`` result,
with no temporary array. They run on one thread and round exactly as the terms are written out
(no fast-math). They check shapes but not finiteness: NaN propagates.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cga import _kernels, _tables
from cga._checks import check_grade

_METRIC = np.array(_tables.METRIC)
_SOURCE, _SIGN = _tables.dual_permutation()
WIDTHS: tuple[int, ...] = tuple(s.stop - s.start for s in _tables.GRADE_SLICES)
"""Number of blades of each grade 0..5: (1, 5, 10, 10, 5, 1)."""

_WEDGES = {2: _kernels.wedge2, 3: _kernels.wedge3, 4: _kernels.wedge4, 5: _kernels.wedge5}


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
    out = np.empty((*points.shape[:-1], 5))
    _kernels.embed(points.reshape(-1, 3), out.reshape(-1, 5))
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
    scalar, bivector = np.empty(fa.shape[0]), np.empty((fa.shape[0], 10))
    _kernels.vector_gp(fa, fb, scalar, bivector)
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
    out = np.empty((flat[0].shape[0], WIDTHS[len(vectors)]))
    _WEDGES[len(vectors)](*flat, out)
    return out.reshape(*shape, out.shape[1])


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
