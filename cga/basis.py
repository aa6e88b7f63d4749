"""The change of basis between (e1, e2, e3, e4, e5) and the null basis (e1, e2, e3, e∞, e0).

The algebra computes on the orthonormal basis, where e4² = +1 and e5² = −1. Geometry reads
better on the null vectors e∞ = e4 + e5 (the point at infinity) and e0 = (e5 − e4) / 2 (the
origin), with e∞² = e0² = 0 and e∞ · e0 = −1: a point is ``x + ½|x|² e∞ + e0``, a plane
``n + d e∞`` and a sphere ``c + ½(|c|² − r²) e∞ + e0``. A vector ``a e4 + b e5`` is
``(a + b)/2 e∞ + (b − a) e0``.

>>> import numpy as np
>>> from cga.entities import up
>>> to_null_basis(up(np.array([1.0, 2.0, 2.0])))  # x + ½|x|² e∞ + e0
array([1. , 2. , 2. , 4.5, 1. ])
"""

from __future__ import annotations

import numpy as np

from cga.algebra import BLADES

__all__ = ["NULL_BASIS", "from_null_basis", "to_null_basis"]

NULL_BASIS = ("e1", "e2", "e3", "einf", "e0")
"""Names of the five coefficients of a vector on the null basis, in order."""

_E12345 = np.array([BLADES.index(b) for b in ("e1", "e2", "e3", "e4", "e5")])


def to_null_basis(mv: np.ndarray) -> np.ndarray:
    """The vector part of ``(..., 32)`` multivectors as ``(..., 5)`` on (e1, e2, e3, e∞, e0).

    Parameters
    ----------
    mv : (..., 32) array_like, float64
        Multivectors on :data:`cga.BLADES`; parts of other grades are ignored.

    Returns
    -------
    (..., 5) float64
    """
    v = np.asarray(mv, dtype=np.float64)
    if v.shape[-1:] != (len(BLADES),):
        raise ValueError(f"mv must have shape (..., {len(BLADES)}), got {v.shape}")
    v = v[..., _E12345]
    a, b = v[..., 3], v[..., 4]
    return np.concatenate([v[..., :3], ((a + b) / 2)[..., None], (b - a)[..., None]], axis=-1)


def from_null_basis(coefficients: np.ndarray) -> np.ndarray:
    """Inverse of :func:`to_null_basis`: ``(..., 5)`` on (e1, e2, e3, e∞, e0) to ``(..., 32)``.

    >>> import numpy as np
    >>> mv = from_null_basis(np.array([0.0, 0.0, 0.0, 0.0, 1.0]))  # e0 = (e5 - e4) / 2
    >>> float(mv[BLADES.index("e4")]), float(mv[BLADES.index("e5")])
    (-0.5, 0.5)
    """
    c = np.asarray(coefficients, dtype=np.float64)
    if c.shape[-1:] != (5,):
        raise ValueError(f"coefficients must have shape (..., 5), got {c.shape}")
    mv = np.zeros((*c.shape[:-1], len(BLADES)))
    mv[..., _E12345[:3]] = c[..., :3]
    mv[..., _E12345[3]] = c[..., 3] - c[..., 4] / 2
    mv[..., _E12345[4]] = c[..., 3] + c[..., 4] / 2
    return mv
