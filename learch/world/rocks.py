"""The shape of a world's rocks: the seeded convex hulls the physics drives against.

A rock of :class:`learch.world.world.World` is given by its position, radius, height and seed.
Its solid is the convex hull of :func:`rock_points`: random points on a squashed dome of that
radius and height, seeded by ``rock_seed``, and a ring of base points. A fixed rock stands with
its top ``rock_height`` above the ground at its centre and its base sunk below the lowest ground
of its rim (:func:`rock_placement`). The MuJoCo scene (:mod:`sim.scene`) builds its meshes from
these points, and the calibrated truth (:mod:`learch.terrain.truecost`) reads the same solids'
top surface (:func:`rock_surface`), so the two agree on where a rock stands.

The rasterised cap of :func:`learch.terrain.cells.surface_layers` is the perception layer's
model of a rock (a spherical cap over its whole radius); the hull fills less of that disc.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import ConvexHull

from learch.errors import InputError
from learch.world.world import World

__all__ = [
    "BASE_CLEARANCE",
    "QHULL_OPTIONS",
    "ROCK_POINTS",
    "rock_placement",
    "rock_points",
    "rock_surface",
]

ROCK_POINTS = 24
"""Random points on the dome of a rock (eight base points come on top of them)."""
QHULL_OPTIONS = "QbB Pp Qt"
"""The qhull options of every rock hull (those of ``trimesh.convex.convex_hull``)."""
BASE_CLEARANCE = 0.03
"""How far a fixed rock's base sits below the lowest ground of its rim, metres."""


def rock_points(radius: float, height: float, seed: int, sink: float = 0.0) -> np.ndarray:
    """The seeded random points whose convex hull is a rock, ``(32, 3)`` m, relative to the
    ground at its centre: 24 on a dome of ``radius`` and ``height``, 8 on a base ring
    ``sink`` below.

    >>> p = rock_points(0.5, 0.4, seed=3)
    >>> p.shape, float(p[:, 2].max()), bool(np.hypot(p[:, 0], p[:, 1]).max() <= 0.5)
    ((32, 3), 0.4, True)
    """
    for name, value in (("radius", radius), ("height", height)):
        if not (math.isfinite(value) and value > 0):
            raise InputError(f"rock {name} must be a finite number > 0 m, got {value!r}")
    if not (math.isfinite(sink) and sink >= 0):
        raise InputError(f"rock sink must be a finite number >= 0 m, got {sink!r}")
    rng = np.random.default_rng(int(seed))
    az = rng.uniform(0.0, 2.0 * math.pi, ROCK_POINTS)
    el = rng.uniform(0.05, 0.5 * math.pi, ROCK_POINTS)
    r = rng.uniform(0.7, 1.0, ROCK_POINTS)
    top = np.column_stack(
        [r * np.cos(el) * np.cos(az), r * np.cos(el) * np.sin(az), r * np.sin(el)]
    )
    top[:, :2] *= radius / np.hypot(top[:, 0], top[:, 1]).max()
    top[:, 2] *= height / top[:, 2].max()
    ring_az = np.linspace(0.0, 2.0 * math.pi, 8, endpoint=False) + rng.uniform(0, 0.7)
    ring_r = radius * rng.uniform(0.75, 0.95, 8)
    base = np.column_stack([ring_r * np.cos(ring_az), ring_r * np.sin(ring_az), np.full(8, -sink)])
    return np.vstack([top, base])


def rock_placement(world: World) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where each rock of ``world`` stands: ``(ground, low, high)``, ``(N,)`` m each.

    ``ground`` is the ground height at the rock's centre (its top stands ``rock_height``
    above it); ``low`` and ``high`` the lowest and highest ground at eight points of its rim. A
    fixed rock's base sinks ``ground - low + BASE_CLEARANCE`` below its centre's ground.
    """
    ring = np.linspace(0.0, 2.0 * math.pi, 8, endpoint=False)
    unit = np.column_stack([np.cos(ring), np.sin(ring)])
    ground = world.height_at(world.rock_xy)
    rims = world.height_at(world.rock_xy[:, None, :] + world.rock_radius[:, None, None] * unit)
    return ground, rims.min(axis=1), rims.max(axis=1)


def _face_planes(points: np.ndarray) -> np.ndarray:
    """The planes ``(n, d)`` of the hull's faces, ``n . p + d <= 0`` inside, ``(F, 4)``: from
    the faces' own vertices (qhull's ``equations`` are in its rescaled ``QbB`` coordinates)."""
    faces = points[ConvexHull(points, qhull_options=QHULL_OPTIONS).simplices]
    normal = np.cross(faces[:, 1] - faces[:, 0], faces[:, 2] - faces[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    offset = -np.einsum("ij,ij->i", normal, faces[:, 0])
    outward = np.where(normal @ points.mean(axis=0) + offset > 0, -1.0, 1.0)
    return np.column_stack([normal, offset]) * outward[:, None]


def rock_surface(world: World, supersample: int = 1, min_height: float = 0.0) -> np.ndarray:
    """Height of the fixed rocks' top surface above the local ground, on the elevation grid
    refined ``supersample`` times along each axis (``(H s, W s)``, metres; 0 off the rocks).

    Pixel ``(i, j)`` is the point ``(x0 + (j + ½) h / s, y0 + (i + ½) h / s)``; with an odd
    ``s`` the centre pixel of each sample's ``s x s`` block is the sample itself. The surface is
    the top of the rock's hull (:func:`rock_points`, placed by :func:`rock_placement`) minus the
    world's ground there; rocks not taller than ``min_height`` are left out (they cannot rise
    above it anywhere).
    """
    s = int(supersample)
    if s < 1:
        raise InputError(f"supersample must be an integer >= 1, got {supersample!r}")
    px = world.resolution / s
    rows, cols = world.shape[0] * s, world.shape[1] * s
    x0, y0 = world.origin
    out = np.zeros((rows, cols))
    tall = np.flatnonzero(world.rock_height > min_height)
    if not len(tall):
        return out
    ground, low, _ = rock_placement(world)
    for i in tall:
        (cx, cy), radius = world.rock_xy[i], float(world.rock_radius[i])
        c0 = max(math.floor((cx - radius - x0) / px), 0)
        c1 = min(math.ceil((cx + radius - x0) / px), cols - 1)
        r0 = max(math.floor((cy - radius - y0) / px), 0)
        r1 = min(math.ceil((cy + radius - y0) / px), rows - 1)
        if c1 < c0 or r1 < r0:
            continue
        sink = float(ground[i] - low[i]) + BASE_CLEARANCE
        points = rock_points(radius, float(world.rock_height[i]), int(world.rock_seed[i]), sink)
        n = _face_planes(points)
        xs = x0 + (np.arange(c0, c1 + 1) + 0.5) * px
        ys = y0 + (np.arange(r0, r1 + 1) + 0.5) * px
        gx, gy = np.meshgrid(xs, ys)
        planar = n[:, 0, None, None] * (gx - cx) + n[:, 1, None, None] * (gy - cy)
        planar += n[:, 3, None, None]
        nz = n[:, 2, None, None]
        up, down = nz > 1e-9, nz < -1e-9
        z = -planar / np.where(up | down, nz, 1.0)  # each face's plane at the pixel
        top = np.where(up, z, np.inf).min(axis=0)
        bottom = np.where(down, z, -np.inf).max(axis=0)
        beside = np.where(up | down, True, planar <= 1e-12).all(axis=0)
        inside = (top >= bottom) & beside
        local = world.height_at(np.stack([gx, gy], axis=-1))
        height = np.where(inside, ground[i] + top - local, 0.0)
        block = out[r0 : r1 + 1, c0 : c1 + 1]
        np.maximum(block, height, out=block)
    return out
