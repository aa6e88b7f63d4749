"""Compiled hole filling for :mod:`learch.terrain.sensed`: NaN pixels filled inwards from their
rims, ring by ring, each pixel of a ring the mean of its known 3 x 3 neighbours (edges clamped).

Private to :mod:`learch.terrain.sensed`. It does what the first version did with two
``scipy.ndimage.convolve`` calls over the whole raster per ring, summing each pixel's neighbours
in the same order (row by row, the unknown ones as zeros), so the results are the same to the
last bit (``tests/learch/terrain/test_sensed_fill.py`` keeps that version as the oracle); it
visits only the unknown pixels, and is several times faster on the mostly empty rasters of a
navigation's tiles.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def fill(out: np.ndarray) -> np.ndarray:
    """Fill the non-finite pixels of the float64 raster ``out`` in place and return it; all zeros
    where no pixel is finite."""
    rows, cols = out.shape
    known = np.empty((rows, cols), np.bool_)
    n_known = 0
    for r in range(rows):
        for c in range(cols):
            known[r, c] = np.isfinite(out[r, c])
            n_known += known[r, c]
    ring_r = np.empty(rows * cols, np.int64)
    ring_c = np.empty(rows * cols, np.int64)
    values = np.empty(rows * cols)
    while 0 < n_known < rows * cols:
        n = 0
        for r in range(rows):
            for c in range(cols):
                if known[r, c]:
                    continue
                total = 0.0
                count = 0.0
                for dr in range(-1, 2):
                    rr = min(max(r + dr, 0), rows - 1)
                    for dc in range(-1, 2):
                        cc = min(max(c + dc, 0), cols - 1)
                        if known[rr, cc]:
                            total += out[rr, cc]
                            count += 1.0
                        else:
                            total += 0.0  # as the convolution adds the zeros it was given
                if count > 0:
                    ring_r[n], ring_c[n], values[n] = r, c, total / count
                    n += 1
        if n == 0:  # cannot happen on a grid with a known pixel; never loop for ever
            break
        for i in range(n):
            out[ring_r[i], ring_c[i]] = values[i]
            known[ring_r[i], ring_c[i]] = True
        n_known += n
    for r in range(rows):
        for c in range(cols):
            if not known[r, c]:
                out[r, c] = 0.0
    return out
