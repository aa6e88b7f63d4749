"""Compiled ray marching over a world's elevation grid, for :class:`sim.lidar.MastScanner`.

Private to :mod:`sim.lidar`, which checks its inputs. Each ray is marched on its own, in steps
of half a sample, and the arithmetic is that of the vectorised march it replaced, operation for
operation (the bilinear height of :meth:`learch.world.world.World.height_at`, the secant between
the last step above the ground and the first below), so the two give the same distances to the
last bit: ``tests/sim/test_lidar.py`` keeps the vectorised one as its oracle. A ray ends as soon
as it meets the ground, leaves the map, or rises above the highest ground.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, inline="always")
def _height(z, fx, fy, rows, cols):
    """``World.height_at`` at the fractional sample position ``(fx, fy)``."""
    fx = min(max(fx, 0.0), cols - 1.0)
    fy = min(max(fy, 0.0), rows - 1.0)
    c0 = min(math.floor(fx), cols - 2)
    r0 = min(math.floor(fy), rows - 2)
    tx, ty = fx - c0, fy - r0
    return (
        z[r0, c0] * (1 - tx) * (1 - ty)
        + z[r0, c0 + 1] * tx * (1 - ty)
        + z[r0 + 1, c0] * (1 - tx) * ty
        + z[r0 + 1, c0 + 1] * tx * ty
    )


@njit(cache=True, nogil=True)
def march(z, x0, y0, h, origin, dirs, max_range, start_height):
    """Distance along each unit ray ``dirs`` (n, 3) from ``origin`` (3,) to the bilinear ground
    of the elevation grid ``z`` (south-west corner ``(x0, y0)``, sample edge ``h``), -1 where it
    meets none within ``max_range``; ``start_height`` is the origin's height above the ground."""
    rows, cols = z.shape
    step = h / 2
    top = z.max()
    n_steps = math.ceil(max_range / step)
    out = np.full(len(dirs), -1.0)
    for i in range(len(dirs)):
        dx, dy, dz = dirs[i, 0], dirs[i, 1], dirs[i, 2]
        prev_s, prev_f = 0.0, start_height
        for k in range(1, n_steps + 1):
            s = min(k * step, max_range)
            px, py, pz = origin[0] + s * dx, origin[1] + s * dy, origin[2] + s * dz
            fx = (px - x0) / h - 0.5
            fy = (py - y0) / h - 0.5
            if fx < 0 or fx > cols - 1 or fy < 0 or fy > rows - 1:
                break  # a ray that leaves the terrain meets nothing behind it
            f = pz - _height(z, fx, fy, rows, cols)
            if f <= 0:
                frac = min(max(prev_f / max(prev_f - f, 1e-12), 0.0), 1.0)
                out[i] = prev_s + frac * (s - prev_s)
                break
            if pz > top and dz >= 0:
                break
            prev_s, prev_f = s, f
    return out
