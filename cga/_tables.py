"""Blade bookkeeping and product tables of G(4,1), generated from the metric at import time.

A basis blade is a bitmask over the basis vectors: bit ``i`` set means ``e(i+1)`` is a factor.
Blades are *stored* by grade, then lexicographically (``itertools.combinations`` order), which
is the order of ``cga.BLADES`` and of both the ``clifford`` and ``kingdon`` libraries.

Nothing here is public; :mod:`cga.algebra` and :mod:`cga.graded` build on these tables.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

#: Squares of the basis vectors e1..e5: e1..e4 square to +1, e5 to -1.
METRIC: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, -1.0)
DIM = len(METRIC)
N_BLADES = 1 << DIM


def _storage_masks() -> list[int]:
    masks = []
    for k in range(DIM + 1):
        for combo in itertools.combinations(range(DIM), k):
            masks.append(sum(1 << i for i in combo))
    return masks


MASKS: tuple[int, ...] = tuple(_storage_masks())
INDEX_OF_MASK: dict[int, int] = {m: i for i, m in enumerate(MASKS)}
GRADES: np.ndarray = np.array([bin(m).count("1") for m in MASKS], dtype=np.int64)
NAMES: tuple[str, ...] = tuple(
    "1" if m == 0 else "e" + "".join(str(i + 1) for i in range(DIM) if m >> i & 1) for m in MASKS
)
#: ``GRADE_SLICES[k]`` selects the grade-k blades of a ``(..., 32)`` array.
GRADE_SLICES: tuple[slice, ...] = tuple(
    slice(int(np.searchsorted(GRADES, k)), int(np.searchsorted(GRADES, k, side="right")))
    for k in range(DIM + 1)
)


def blade_product(a: int, b: int) -> tuple[float, int]:
    """Geometric product of the basis blades with bitmasks ``a`` and ``b``: (sign, mask)."""
    swaps = 0
    shifted = a >> 1
    while shifted:
        swaps += bin(shifted & b).count("1")
        shifted >>= 1
    sign = -1.0 if swaps & 1 else 1.0
    common = a & b
    for i in range(DIM):
        if common >> i & 1:
            sign *= METRIC[i]
    return sign, a ^ b


@dataclass(frozen=True)
class BilinearTable:
    """A sparse bilinear product ``out[k] = sum s * a[i] * b[j]`` over its terms.

    The terms are sorted by output index, so that one ``np.add.reduceat`` over the term
    products at ``starts`` yields the nonzero outputs ``outputs``.
    """

    left: np.ndarray
    """(T,) int64, index into the left operand of each term."""
    right: np.ndarray
    """(T,) int64, index into the right operand of each term."""
    sign: np.ndarray
    """(T,) float64, +1 or -1 (the metric and reordering sign of each term)."""
    starts: np.ndarray
    """(U,) int64, first term of each nonzero output."""
    outputs: np.ndarray
    """(U,) int64, output index of each run of terms."""
    n_out: int
    """Length of the output axis."""


def make_table(terms: list[tuple[int, int, int, float]], n_out: int) -> BilinearTable:
    """Build a :class:`BilinearTable` from ``(i, j, k, sign)`` terms."""
    terms = sorted(terms, key=lambda t: (t[2], t[0], t[1]))
    k = np.array([t[2] for t in terms], dtype=np.int64)
    starts = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
    return BilinearTable(
        left=np.array([t[0] for t in terms], dtype=np.int64),
        right=np.array([t[1] for t in terms], dtype=np.int64),
        sign=np.array([t[3] for t in terms], dtype=np.float64),
        starts=starts.astype(np.int64),
        outputs=k[starts],
        n_out=n_out,
    )


def cayley(kind: str) -> tuple[np.ndarray, np.ndarray]:
    """Cayley table of ``"gp"``, ``"op"`` (outer) or ``"lc"`` (left contraction).

    Returns ``(right, sign)``, both ``(32, 32)``, with
    ``(a * b)[k] = Σ_i sign[i, k] a[i] b[right[i, k]]``.
    Blade i times blade j is ± blade (i XOR j) as bitmasks, so each (i, k) pair has exactly one
    partner j; ``sign`` is 0 where the product ``kind`` drops that pair.
    """
    right = np.empty((N_BLADES, N_BLADES), dtype=np.int64)
    sign = np.zeros((N_BLADES, N_BLADES))
    for i, a in enumerate(MASKS):
        for k, c in enumerate(MASKS):
            b = a ^ c
            right[i, k] = INDEX_OF_MASK[b]
            if (kind == "op" and a & b) or (kind == "lc" and a & b != a):
                continue
            sign[i, k] = blade_product(a, b)[0]
    return right, sign


def graded_outer_table(r: int, s: int) -> BilinearTable:
    """Outer product of a grade-r and a grade-s compact array into a grade-(r+s) compact array.

    Compact arrays hold only one grade's coefficients, in storage order within that grade.
    """
    sl_r, sl_s, sl_out = GRADE_SLICES[r], GRADE_SLICES[s], GRADE_SLICES[r + s]
    terms = []
    for i in range(sl_r.start, sl_r.stop):
        for j in range(sl_s.start, sl_s.stop):
            a, b = MASKS[i], MASKS[j]
            if a & b:
                continue
            sign, m = blade_product(a, b)
            terms.append((i - sl_r.start, j - sl_s.start, INDEX_OF_MASK[m] - sl_out.start, sign))
    return make_table(terms, sl_out.stop - sl_out.start)


def dual_permutation() -> tuple[np.ndarray, np.ndarray]:
    """``dual(A)[k] = sign[k] * A[source[k]]`` for the dual A I^-1, as (source, sign)."""
    pseudo = N_BLADES - 1
    sign_ii, _ = blade_product(pseudo, pseudo)  # I^2 = sign_ii, so I^-1 = sign_ii * I
    source = np.empty(N_BLADES, dtype=np.int64)
    sign = np.empty(N_BLADES, dtype=np.float64)
    for i, a in enumerate(MASKS):
        s, m = blade_product(a, pseudo)
        k = INDEX_OF_MASK[m]
        source[k] = i
        sign[k] = s * sign_ii
    return source, sign


#: Reverse sign of each stored blade: (-1)^(k(k-1)/2) for grade k.
REVERSE_SIGN: np.ndarray = np.where((GRADES * (GRADES - 1) // 2) % 2 == 1, -1.0, 1.0)
