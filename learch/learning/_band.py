"""LU of a band matrix without pivoting, and its solves, in compiled numba kernels.

MaxEnt IRL (:mod:`learch.learning.maxent`) solves ``(I − Ã) z = b`` and its transpose, where
``I − Ã`` is a Z-matrix (off-diagonal entries <= 0). A Z-matrix is a nonsingular M-matrix if and
only if Gaussian elimination without pivoting meets only positive pivots; it then keeps every
entry's sign (no cancellation), so it is accurate where partial pivoting, which swaps in the
off-diagonal entries of magnitude 1 that ``Ã`` holds along the cheapest paths, is not. A pivot
<= 0 reports that the sum over walks diverges.

Storage: ``band[i, w + j − i] = M[i, j]`` for ``|j − i| <= w``, an ``(n, 2w + 1)`` float64 array,
factorised in place into the unit lower ``L`` (below the diagonal) and ``U``. Kernels are cached
on disk (``cache=True``) like the planner's.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["band_lu", "band_solve"]


@njit(cache=True, nogil=True)
def band_lu(band: np.ndarray, w: int) -> bool:  # pragma: no cover - compiled
    """Factorise ``band`` in place; False at the first pivot that is not > 0 (or not finite)."""
    n = band.shape[0]
    for k in range(n):
        pivot = band[k, w]
        if not (pivot > 0.0) or not np.isfinite(pivot):
            return False
        last = min(n, k + w + 1)
        for i in range(k + 1, last):
            l = band[i, w + k - i]
            if l == 0.0:
                continue
            l /= pivot
            band[i, w + k - i] = l
            for j in range(k + 1, last):
                band[i, w + j - i] -= l * band[k, w + j - k]
    return True


@njit(cache=True, nogil=True)
def band_solve(
    band: np.ndarray, w: int, rhs: np.ndarray, transposed: bool
) -> np.ndarray:  # pragma: no cover
    """``M⁻¹ rhs`` (or ``M⁻ᵀ rhs``) for ``rhs`` (n, k), from :func:`band_lu`'s factors."""
    n, k = rhs.shape
    x = rhs.copy()
    for c in range(k):
        if not transposed:  # L y = b, then U x = y
            for i in range(n):
                s = x[i, c]
                for j in range(max(0, i - w), i):
                    s -= band[i, w + j - i] * x[j, c]
                x[i, c] = s
            for i in range(n - 1, -1, -1):
                s = x[i, c]
                for j in range(i + 1, min(n, i + w + 1)):
                    s -= band[i, w + j - i] * x[j, c]
                x[i, c] = s / band[i, w]
        else:  # Uᵀ y = b, then Lᵀ x = y
            for i in range(n):
                s = x[i, c]
                for j in range(max(0, i - w), i):
                    s -= band[j, w + i - j] * x[j, c]
                x[i, c] = s / band[i, w]
            for i in range(n - 1, -1, -1):
                s = x[i, c]
                for j in range(i + 1, min(n, i + w + 1)):
                    s -= band[j, w + i - j] * x[j, c]
                x[i, c] = s
    return x
