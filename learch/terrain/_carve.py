"""Compiled free-space carving for :func:`learch.terrain.sensed.carve`: the lowest height at
which a LiDAR ray passed over each pixel of a raster, so the ground there lies below it.

Private to :mod:`learch.terrain.sensed`, which checks its inputs. Each ray, from the sensor's
position to its return, is sampled every quarter pixel of horizontal travel; a sample lowers
the ceiling of the pixel under it to the ray's height there. The samples within ``stop`` metres
(horizontally) of the return are left out: near its end a grazing ray runs within the range
noise of the ground it meets, and the return's own pixel holds that ground.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, nogil=True)
def carve(ceiling, x0, y0, pixel, station, ends, stop):
    """Lower ``ceiling`` (rows, cols; south-west corner ``(x0, y0)``, edge ``pixel``) in place
    under every ray from ``station`` (3,) to the rows of ``ends`` (n, 3); return it."""
    rows, cols = ceiling.shape
    step = pixel / 4
    sx, sy, sz = station[0], station[1], station[2]
    for i in range(ends.shape[0]):
        dx, dy, dz = ends[i, 0] - sx, ends[i, 1] - sy, ends[i, 2] - sz
        run = math.hypot(dx, dy)
        reach = run - stop
        if reach <= 0:
            continue
        for k in range(math.ceil(reach / step)):  # the samples short of ``stop``
            t = k * step / run
            c = math.floor((sx + t * dx - x0) / pixel)
            r = math.floor((sy + t * dy - y0) / pixel)
            if 0 <= r < rows and 0 <= c < cols:
                z = sz + t * dz
                if z < ceiling[r, c]:
                    ceiling[r, c] = z
    return ceiling
