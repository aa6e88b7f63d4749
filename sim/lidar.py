"""Simulated LiDAR: batched ray casts against a world's MuJoCo scene, returns as a point cloud.

The scene is the one the robot drives in (:func:`sim.scene.scene_spec`, built without the
robot): the height field, the rock meshes and the plant visuals (stems and canopies, geom group
:data:`sim.constants.VISUAL_GROUP`, non-colliding, but still hit by rays). Rays are cast with
``mujoco.mj_multiRay``, one call per fan of rays from one origin.

Sensor model (every ray, then every return, independently; randomness from ``config.seed``):

- **Canopies are porous.** A ray that meets a plant canopy (an ellipsoid) stops inside it with
  the plant's density as probability, at a depth drawn uniformly along its chord through the
  ellipsoid; otherwise it passes through and is cast again with the plants left out (a second
  canopy behind the first is not seen). So canopy returns scatter through the canopy's volume,
  and the share of a plant's rays that stop in it is its density. Stems return where hit.
- **Grass is a layer, not geometry.** A ground return where the world's grass density is ``g``
  (the sample it falls in) comes from the grass instead with probability ``g``: the point moves
  back along the ray to a height drawn uniformly in ``[0, GRASS_HEIGHT]`` above the hit (at most
  :data:`GRASS_DEPTH` back along the ray, for near-horizontal rays).
- **Range noise** of ``range_noise`` (Gaussian, along the ray), then **dropout**: each return is
  lost with probability ``dropout``. Rays that hit nothing within ``max_range`` return nothing.

Two modes:

- :func:`survey`: an aerial survey. Flight lines run north at ``altitude`` above the highest
  ground, spaced so their swaths (``2 altitude tan(half_scan_angle)``) tile the map; every
  scan line is a fan across track, spaced so that level ground at the mean height gets
  ``density`` returns per square metre (before canopies, grass and dropout).
- :func:`along`: a spinning LiDAR on a mast ``mast_height`` above the ground, at stations every
  ``station_spacing`` along a path, ``channels`` beams between ``elevation_min`` and
  ``elevation_max`` swept through 360 degrees in steps of ``angular_resolution``.

A third, :class:`MastScanner`, is the same mast sensor scanning one station at a time, where
the robot stands (receding-horizon navigation, :mod:`sim.navigate`). The mast sensor (both
:func:`along` and :class:`MastScanner`) meets the ground by **marching** each ray over the
elevation grid (steps of half a sample, the crossing found by the secant between the last step
above the ground and the first below; the surface between samples is bilinear) instead of
MuJoCo's height-field ray test, whose cost grows with the map rather than the range (about
0.4 ms a near-horizontal ray on a 200 m map; the survey's steep rays from above keep MuJoCo's
test): rocks and plants are still cast in MuJoCo. The two surfaces, bilinear and MuJoCo's two
triangles per sample square, differ by a few centimetres on rough ground.

Every return carries the class of what its ray hit (:data:`learch.terrain.pointcloud.HIT_CLASSES`),
for evaluation only.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from learch.errors import InputError
from learch.grid import inside, xy_to_cells
from learch.terrain.cells import GRASS_HEIGHT
from learch.terrain.pointcloud import HIT_GROUND, HIT_PLANT, HIT_ROCK, PointCloud
from learch.world.world import World
from sim import _march as _compiled
from sim import constants as C
from sim.configs import LidarConfig
from sim.scene import scene_spec

__all__ = ["GRASS_DEPTH", "LidarConfig", "MastScanner", "along", "stations", "survey"]

GRASS_DEPTH = 1.0
"""Farthest a grass return moves back along its ray from the ground hit, metres."""

_HIDDEN_GROUP = 5  # the terrain's geom group in a marching scanner: never cast by MuJoCo


class _Scanner:
    """The compiled scene of a world and what each geom is (class, canopy ellipsoid, density)."""

    def __init__(self, world: World, config: LidarConfig, march: bool = False) -> None:
        self.world, self.config, self.march = world, config, march
        self.model = scene_spec(world, robot=False).compile()
        self.data = mujoco.MjData(self.model)
        mujoco.mj_forward(self.model, self.data)
        n = self.model.ngeom
        self.klass = np.full(n, HIT_GROUND, np.uint8)
        self.canopy = np.full(n, -1.0)  # density of a canopy geom, -1 for any other
        for g in range(n):
            name = self.model.geom(g).name
            if name.startswith(C.ROCK_PREFIX):
                self.klass[g] = HIT_ROCK
            elif name.startswith(C.PLANT_PREFIX):
                self.klass[g] = HIT_PLANT
                if name.endswith("canopy"):
                    self.canopy[g] = world.plant_density[int(name[len(C.PLANT_PREFIX) :][:4])]
        self.centre = self.data.geom_xpos.copy()
        self.size = self.model.geom_size.copy()
        self.solid = np.ones(6, np.uint8)
        self.solid[C.VISUAL_GROUP] = 0
        self.everything: np.ndarray | None = None
        if march:
            self.terrain = self.model.geom(C.TERRAIN_GEOM).id
            self.model.geom_group[self.terrain] = _HIDDEN_GROUP
            self.everything = np.ones(6, np.uint8)
            self.everything[_HIDDEN_GROUP] = self.solid[_HIDDEN_GROUP] = 0
        self.rng = np.random.default_rng(config.seed)

    def _rays(self, origin: np.ndarray, dirs: np.ndarray, groups: np.ndarray | None):
        groups = self.everything if groups is None else groups
        gid, dist = self._mj_rays(origin, dirs, groups)
        if self.march:
            ground = _march(self.world, origin, dirs, self.config.max_range)
            nearer = (ground >= 0) & ((dist < 0) | (ground < dist))
            gid[nearer], dist[nearer] = self.terrain, ground[nearer]
        return gid, dist

    def _mj_rays(self, origin: np.ndarray, dirs: np.ndarray, groups: np.ndarray | None):
        n = len(dirs)
        gid = np.full(n, -1, np.int32)
        dist = np.full(n, -1.0)
        mujoco.mj_multiRay(
            self.model,
            self.data,
            origin,
            np.ascontiguousarray(dirs).ravel(),
            groups,
            1,
            -1,
            gid,
            dist,
            None,
            n,
            self.config.max_range,
        )
        # The cutoff culls geoms wholly beyond it, not hits: a geom that reaches into the range
        # (the height field always does) reports hits beyond it, which the sensor never sees.
        far = dist > self.config.max_range
        gid[far], dist[far] = -1, -1.0
        return gid, dist

    def cast(self, origin: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Returns of unit rays ``dirs`` (n, 3) from ``origin`` (3,): points (m, 3), hit (m,)."""
        rng, cfg = self.rng, self.config
        gid, dist = self._rays(origin, dirs, None)
        density = np.where(gid >= 0, self.canopy[gid], -1.0)
        canopy = np.flatnonzero(density >= 0)
        if canopy.size:
            stop = rng.random(canopy.size) < density[canopy]
            stopped = canopy[stop]
            if stopped.size:
                dist[stopped] += rng.random(stopped.size) * self._chord(
                    origin, dirs[stopped], dist[stopped], gid[stopped]
                )
            through = canopy[~stop]
            if through.size:
                gid[through], dist[through] = self._rays(origin, dirs[through], self.solid)
        hit = gid >= 0
        gid, dist, d = gid[hit], dist[hit], dirs[hit]
        klass = self.klass[gid]
        points = origin + dist[:, None] * d
        if self.world.grass is not None:
            ground = np.flatnonzero(klass == HIT_GROUND)
            cells = xy_to_cells(points[ground, :2], self.world.resolution, self.world.origin)
            ok = inside(cells, self.world.shape)
            g = np.zeros(ground.size)
            g[ok] = self.world.grass[cells[ok, 0], cells[ok, 1]]
            grass = ground[rng.random(ground.size) < g]
            if grass.size:
                up = rng.random(grass.size) * GRASS_HEIGHT
                back = np.minimum(up / np.maximum(-d[grass, 2], 1e-9), GRASS_DEPTH)
                dist[grass] -= back
                klass[grass] = HIT_PLANT
        dist += cfg.range_noise * rng.standard_normal(dist.size)
        keep = rng.random(dist.size) >= cfg.dropout
        return (origin + dist[keep, None] * d[keep]), klass[keep]

    def _chord(self, origin, dirs, dist, gid) -> np.ndarray:
        """Length of each ray's path through the (axis-aligned) ellipsoid it entered, m."""
        q = (origin + dist[:, None] * dirs - self.centre[gid]) / self.size[gid]
        w = dirs / self.size[gid]
        a = np.einsum("ij,ij->i", w, w)
        b = 2.0 * np.einsum("ij,ij->i", q, w)
        c = np.einsum("ij,ij->i", q, q) - 1.0
        root = np.sqrt(np.maximum(b * b - 4 * a * c, 0.0))
        return np.maximum((-b + root) / (2 * a), 0.0)


def _march(world: World, origin: np.ndarray, dirs: np.ndarray, max_range: float) -> np.ndarray:
    """Distance (m) along each unit ray ``dirs`` (n, 3) from ``origin`` (3,) to the bilinear
    ground of ``world`` (module docstring), -1 where it meets none within ``max_range``.

    Each ray is marched until it meets the ground, leaves the map or rises above its highest
    ground (:func:`sim._march.march`, compiled), so downward beams cost a few steps.
    """
    origin = np.ascontiguousarray(origin, dtype=np.float64)
    start = float(origin[2] - world.height_at(origin[:2]))
    x0, y0 = (float(v) for v in world.origin)
    dirs = np.ascontiguousarray(dirs, dtype=np.float64)
    h = float(world.resolution)
    return _compiled.march(world.elevation, x0, y0, h, origin, dirs, float(max_range), start)


class MastScanner:
    """The mast LiDAR of :func:`along`, scanning one station at a time (module docstring).

    Parameters
    ----------
    world : World
    config : LidarConfig, optional
        The defaults when None; uses the ``mast_height`` ... ``angular_resolution`` fields,
        ``max_range`` (the sensor's range), ``range_noise``, ``dropout`` and ``seed``. The
        draws of one scanner follow each other, so the same stations in the same order give
        the same returns.

    Examples
    --------
    >>> w = World(np.zeros((80, 80)))
    >>> cfg = LidarConfig(max_range=10.0, range_noise=0.0, channels=2,
    ...                   angular_resolution=math.radians(90.0))
    >>> xyz, hit = MastScanner(w, cfg).scan(np.array([20.0, 20.0]))
    >>> np.round(np.hypot(xyz[:, 0] - 20.0, xyz[:, 1] - 20.0), 2).tolist()
    [2.14, 2.14, 2.14, 2.14]
    """

    def __init__(self, world: World, config: LidarConfig | None = None) -> None:
        world = _check_world(world)
        cfg = LidarConfig() if config is None else config
        if not isinstance(cfg, LidarConfig):
            raise InputError(f"config must be a LidarConfig, got {type(cfg).__name__}")
        self._scanner = _Scanner(world, cfg, march=True)
        azimuth = np.arange(0.0, 2 * math.pi, cfg.angular_resolution)
        elevation = np.linspace(cfg.elevation_min, cfg.elevation_max, cfg.channels)
        az, el = (a.ravel() for a in np.meshgrid(azimuth, elevation))
        self.dirs = np.column_stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        """(n, 3) float64: the unit directions of one scan's rays."""

    def scan(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The returns of one scan from the mast above the ground at ``xy`` (2,), metres.

        Returns
        -------
        xyz : (m, 3) float64, metres
        hit : (m,) uint8, the hit class of each return
        """
        return self._scanner.cast(self.station(xy), self.dirs)

    def station(self, xy: np.ndarray) -> np.ndarray:
        """The sensor's position (3,) when the robot stands at ``xy`` (2,): ``mast_height``
        above the ground there, metres."""
        world = self._scanner.world
        x, y = (float(v) for v in np.asarray(xy, dtype=np.float64).reshape(2))
        xmin, ymin, xmax, ymax = world.bounds
        if not (xmin <= x <= xmax and ymin <= y <= ymax):
            raise InputError(f"scan station ({x:g}, {y:g}) lies off the map")
        z = float(world.height_at(np.array([x, y]))) + self._scanner.config.mast_height
        return np.array([x, y, z])


def _check_world(world: object) -> World:
    if not isinstance(world, World):
        raise InputError(f"world must be a learch.world.world.World, got {type(world).__name__}")
    return world


def _cloud(world: World, parts: list[tuple[np.ndarray, np.ndarray]]) -> PointCloud:
    xyz = np.concatenate([p for p, _ in parts]) if parts else np.zeros((0, 3))
    hit = np.concatenate([h for _, h in parts]) if parts else np.zeros(0, np.uint8)
    return PointCloud(xyz, hit, world.crs)


def survey(world: World, config: LidarConfig | None = None) -> PointCloud:
    """An aerial LiDAR survey of the whole map (flight lines as in the module docstring).

    Parameters
    ----------
    world : World
    config : LidarConfig, optional
        The defaults when None; the survey uses ``density``, ``altitude``, ``half_scan_angle``,
        ``max_range``, ``range_noise``, ``dropout`` and ``seed``.

    Returns
    -------
    PointCloud
        Returns in world coordinates with the world's CRS and their hit classes.
    """
    world = _check_world(world)
    cfg = LidarConfig() if config is None else config
    xmin, ymin, xmax, ymax = world.bounds
    top = float(world.elevation.max()) + cfg.altitude
    height = top - float(world.elevation.mean())
    lines = max(1, math.ceil((xmax - xmin) / cfg.swath))
    strip = (xmax - xmin) / lines
    step = 1.0 / math.sqrt(cfg.density)
    across = max(1, round(strip / step))
    offset = (np.arange(across) + 0.5) * (strip / across) - strip / 2
    dirs = np.column_stack([offset, np.zeros(across), np.full(across, -height)])
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    scanner = _Scanner(world, cfg)
    along_track = ymin + (np.arange(max(1, round((ymax - ymin) / step))) + 0.5) * step
    parts = []
    for line in range(lines):
        x = xmin + (line + 0.5) * strip
        for y in along_track:
            parts.append(scanner.cast(np.array([x, y, top]), dirs))
    return _cloud(world, parts)


def stations(path_xy: np.ndarray, spacing: float) -> np.ndarray:
    """Points every ``spacing`` metres along the polyline ``path_xy`` (n, 2), both ends kept.

    Examples
    --------
    >>> stations(np.array([[0.0, 0.0], [5.0, 0.0]]), 2.0).tolist()
    [[0.0, 0.0], [2.0, 0.0], [4.0, 0.0], [5.0, 0.0]]
    """
    xy = np.asarray(path_xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2 or len(xy) < 1 or not np.isfinite(xy).all():
        raise InputError(f"path_xy must be finite with shape (n, 2), n >= 1, got {xy.shape}")
    arc = np.r_[0.0, np.cumsum(np.hypot(*np.diff(xy, axis=0).T))]
    at = np.unique(np.r_[np.arange(0.0, arc[-1], spacing), arc[-1]])
    return np.column_stack([np.interp(at, arc, xy[:, 0]), np.interp(at, arc, xy[:, 1])])


def along(world: World, path_xy: np.ndarray, config: LidarConfig | None = None) -> PointCloud:
    """Scans from a mast on the robot at stations along ``path_xy`` (module docstring).

    Parameters
    ----------
    world : World
    path_xy : (n, 2) float64, or a sequence of them
        The path(s), world metres; stations off the map are refused.
    config : LidarConfig, optional
        The defaults when None; uses the ``mast_height`` ... ``station_spacing`` fields, and
        ``max_range``, ``range_noise``, ``dropout``, ``seed``.

    Returns
    -------
    PointCloud
    """
    world = _check_world(world)
    cfg = LidarConfig() if config is None else config
    if isinstance(path_xy, np.ndarray) and path_xy.ndim == 2:
        paths = [path_xy]
    else:  # a sequence of paths, of any lengths (np.ndim of a ragged list would raise)
        paths = [np.asarray(p, dtype=np.float64).reshape(-1, 2) for p in path_xy]
    if not paths:
        raise InputError("along needs at least one path")
    where = np.vstack([stations(p, cfg.station_spacing) for p in paths])
    xmin, ymin, xmax, ymax = world.bounds
    off = (where[:, 0] < xmin) | (where[:, 0] > xmax) | (where[:, 1] < ymin)
    off |= where[:, 1] > ymax
    if off.any():
        x, y = where[np.argmax(off)]
        raise InputError(f"path point ({x:g}, {y:g}) lies off the map")
    azimuth = np.arange(0.0, 2 * math.pi, cfg.angular_resolution)
    elevation = np.linspace(cfg.elevation_min, cfg.elevation_max, cfg.channels)
    az, el = (a.ravel() for a in np.meshgrid(azimuth, elevation))
    dirs = np.column_stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    scanner = _Scanner(world, cfg, march=True)
    ground = world.height_at(where)
    parts = [
        scanner.cast(np.array([x, y, z + cfg.mast_height]), dirs)
        for (x, y), z in zip(where, ground, strict=True)
    ]
    return _cloud(world, parts)
