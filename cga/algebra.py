"""The products of G(4,1) on full multivectors: ``(..., 32)`` float64 arrays that broadcast.

The coefficient axis is the last one, in the order of :data:`BLADES`: by grade, then
lexicographically (``"1", "e1", ..., "e5", "e12", ..., "e12345"``). e1..e4 square to +1 and
e5 to -1; e∞ = e4 + e5 and e0 = (e5 - e4) / 2.

The products are exact: each evaluates a Cayley table generated from the metric at import time.
Blade i times blade j is ± blade (i XOR j) as bitmasks, so the table is a signed gather of 32 x 32
partners (1024 terms for ``gp``; ``op`` and ``lc`` zero the pairs they drop, keeping 243).
Grade-aware kernels for vectors live in :mod:`cga.graded`.
"""

from __future__ import annotations

import numpy as np

from cga import _tables
from cga._checks import as_multivector, check_grade

#: Blade names in storage order: ``BLADES[i]`` is the blade of coefficient ``[..., i]``.
BLADES: tuple[str, ...] = _tables.NAMES

_GP = _tables.cayley("gp")
_OP = _tables.cayley("op")
_LC = _tables.cayley("lc")
_DUAL_SOURCE, _DUAL_SIGN = _tables.dual_permutation()
_CHUNK = 64  # items per chunk: a chunk's (64, 1024) term products stay in cache


def _bilinear(a: np.ndarray, b: np.ndarray, table: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Evaluate a Cayley table on broadcast operands, chunk by chunk along the batch.

    ``out[n, k] = Σ_i a[n, i] M[n, i, k]`` with ``M[n, i, k] = sign[i, k] b[n, right[i, k]]``:
    one gather of ``b`` and one batched (1 x 32) @ (32 x 32) contraction per chunk.
    """
    right, sign = table
    shape = np.broadcast_shapes(a.shape[:-1], b.shape[:-1])
    a2 = np.broadcast_to(a, (*shape, 32)).reshape(-1, 32)
    b2 = np.broadcast_to(b, (*shape, 32)).reshape(-1, 32)
    out = np.empty((a2.shape[0], 32))
    for s in range(0, a2.shape[0], _CHUNK):
        m = b2[s : s + _CHUNK][:, right]
        m *= sign
        np.einsum("ni,nik->nk", a2[s : s + _CHUNK], m, out=out[s : s + _CHUNK])
    return out.reshape(*shape, 32)


def gp(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Geometric product ``a b``.

    Parameters
    ----------
    a, b : (..., 32) float64
        Multivectors; leading axes broadcast.

    Returns
    -------
    (..., 32) float64
        The product, exact over all 1024 blade pairs.

    Examples
    --------
    >>> import numpy as np, cga
    >>> e5 = np.zeros(32); e5[cga.BLADES.index("e5")] = 1.0
    >>> float(cga.gp(e5, e5)[0])
    -1.0
    """
    return _bilinear(as_multivector(a, "a"), as_multivector(b, "b"), _GP)


def op(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Outer (wedge) product ``a ∧ b``.

    Parameters
    ----------
    a, b : (..., 32) float64
        Multivectors; leading axes broadcast.

    Returns
    -------
    (..., 32) float64

    Examples
    --------
    >>> import numpy as np, cga
    >>> e1, e2 = np.eye(32)[1], np.eye(32)[2]
    >>> cga.BLADES[int(np.flatnonzero(cga.op(e1, e2))[0])]
    'e12'
    """
    return _bilinear(as_multivector(a, "a"), as_multivector(b, "b"), _OP)


def lc(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Left contraction ``a ⌋ b`` (keeps scalars: ``lc(1, B) == B``).

    For a vector ``a`` and a vector ``b`` this is the inner product ``a · b`` as a scalar blade.

    Parameters
    ----------
    a, b : (..., 32) float64
        Multivectors; leading axes broadcast.

    Returns
    -------
    (..., 32) float64

    Examples
    --------
    >>> import numpy as np, cga
    >>> x, y = cga.up([1.0, 0.0, 0.0]), cga.up([0.0, 0.0, 0.0])
    >>> float(cga.lc(x, y)[0])  # -|x - y|^2 / 2
    -0.5
    """
    return _bilinear(as_multivector(a, "a"), as_multivector(b, "b"), _LC)


def reverse(a: np.ndarray) -> np.ndarray:
    """Reverse ``ã``: grade k is multiplied by (-1)^(k(k-1)/2).

    Parameters
    ----------
    a : (..., 32) float64

    Returns
    -------
    (..., 32) float64

    Examples
    --------
    >>> import numpy as np, cga
    >>> float(cga.reverse(np.eye(32)[cga.BLADES.index("e12")])[6])
    -1.0
    """
    return as_multivector(a, "a") * _tables.REVERSE_SIGN


def dual(a: np.ndarray) -> np.ndarray:
    """Dual ``a I⁻¹`` with the pseudoscalar I = e12345 (I² = -1, so I⁻¹ = -I).

    Parameters
    ----------
    a : (..., 32) float64

    Returns
    -------
    (..., 32) float64

    Examples
    --------
    >>> import numpy as np, cga
    >>> float(cga.dual(np.eye(32)[0])[31])  # 1 I^-1 = -e12345
    -1.0
    """
    return as_multivector(a, "a")[..., _DUAL_SOURCE] * _DUAL_SIGN


def grade(a: np.ndarray, k: int) -> np.ndarray:
    """The grade-k part of ``a``, as a full multivector (other grades zero).

    Parameters
    ----------
    a : (..., 32) float64
    k : int
        Grade in 0..5.

    Returns
    -------
    (..., 32) float64

    Examples
    --------
    >>> import numpy as np, cga
    >>> cga.grade(np.ones(32), 4).sum()
    np.float64(5.0)
    """
    array = as_multivector(a, "a")
    out = np.zeros_like(array)
    sl = _tables.GRADE_SLICES[check_grade(k)]
    out[..., sl] = array[..., sl]
    return out
