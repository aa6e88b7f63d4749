"""World -> MuJoCo scene: a height field, convex rubble meshes, vegetation proxies and the robot.

The model, built through :class:`mujoco.MjSpec`:

- **Terrain.** One height field whose vertices sit exactly on the world's elevation samples:
  sample ``(r, c)`` is the centre of its square, ``(x0 + (c + ½)h, y0 + (r + ½)h)``, so the field
  spans ``(W - 1) h`` by ``(H - 1) h`` and is inset by ``h / 2`` from the world's bounds. The data
  are normalised to [0, 1], the elevation range goes in ``size[2]`` and the geom sits at the
  minimum height (otherwise MuJoCo silently misses contacts).
- **Rubble.** Each rock is the convex hull (:func:`convex_hull`, trimesh's mesh) of random
  points seeded by its ``rock_seed``, scaled to its radius and height. It stands at its world
  position with its top ``rock_height`` above the ground and its base sunk to below the lowest
  ground of its footprint.
  A fraction ``loose_rocks`` of them become free bodies of granite density.
- **Physics settings.** :class:`sim.configs.PhysicsConfig` (default: the reference) sets the
  timestep, the solver's iterations and tolerance, the sensors, and the wheels' contact with
  the terrain: the cylinders themselves, or spheres of the wheel radius at the wheel centres
  (the cylinders then touch only rocks).
- **Vegetation.** Plants are non-colliding visuals (a stem and a canopy each, geom group
  :data:`sim.constants.VISUAL_GROUP`). Their resistance to motion is a force field, see
  :class:`learch.terrain.vegetation.VegetationDrag`, which :func:`sim.rollout.drive` applies to
  the chassis through ``xfrc_applied``. Colliding stems would block the robot like posts, and
  jointed stems cost about 5x in speed; the force field costs nothing measurable.
"""

from __future__ import annotations

import functools
import struct
from pathlib import Path

import mujoco
import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError

from learch.errors import InputError
from learch.fileio import atomic_write, write_text
from learch.world.rocks import BASE_CLEARANCE, QHULL_OPTIONS, rock_placement, rock_points
from learch.world.world import World
from sim import constants as C
from sim.configs import PhysicsConfig
from sim.robot import attach_robot

TERRAIN_BASE = 1.0
"""Thickness of the height field below its lowest point, metres."""
MIN_RELIEF = 1e-3
"""Smallest elevation range given to MuJoCo (a flat world still needs ``size[2] > 0``), metres."""
ROCK_DENSITY = 2600.0
"""Density of loose rocks, kg/m^3 (granite)."""
FRICTION = (0.8, 0.005, 0.0001)
"""Sliding, torsional and rolling friction of the ground and the rocks."""


def convex_hull(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The convex hull of ``points`` (n, 3) as the vertices (m, 3) and outward-wound faces
    (k, 3) that ``trimesh.convex.convex_hull`` gives, about 5x faster.

    The same qhull call and the same steps (hull vertices in input order, each face turned to
    face away from the area-weighted centroid of the faces), without building a
    ``trimesh.Trimesh``. Where that leaves a face of no area or a winding that is not closed
    and consistent, trimesh's own repair decides: its hull is returned.
    """
    points = np.asarray(points, dtype=np.float64)
    try:
        hull = ConvexHull(points, qhull_options=QHULL_OPTIONS)
    except QhullError:
        hull = None
    if hull is not None:
        vid = np.sort(hull.vertices)
        index = np.zeros(len(points), dtype=np.int64)
        index[vid] = np.arange(len(vid))
        faces = index[hull.simplices]
        vertices = points[vid]
        tri = vertices[faces]
        cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        area = 0.5 * np.sqrt((cross * cross).sum(axis=1))
        centre = tri.mean(axis=1)
        if area.min() > 1e-12:
            centroid = (centre * area[:, None]).sum(axis=0) / area.sum()
            backwards = (cross * (centre - centroid)).sum(axis=1) < 0.0
            faces[backwards] = faces[backwards, ::-1]
            if _closed_outward(vertices, faces):
                return vertices, faces
    mesh = trimesh.convex.convex_hull(points)
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


def _closed_outward(vertices: np.ndarray, faces: np.ndarray) -> bool:
    """Whether every directed edge of ``faces`` occurs once and its reverse once (closed and
    consistently wound) and the enclosed volume is positive (wound outward)."""
    n = len(vertices)
    a, b = faces.ravel(), np.roll(faces, -1, axis=1).ravel()
    edges = np.sort(a * n + b)
    if np.any(edges[1:] == edges[:-1]) or not np.array_equal(edges, np.sort(b * n + a)):
        return False
    v = vertices[faces]
    return float(np.einsum("ij,ij->", v[:, 0], np.cross(v[:, 1], v[:, 2]))) > 0.0


def rock_mesh(radius: float, height: float, seed: int, sink: float = 0.0) -> trimesh.Trimesh:
    """A convex rock: the hull of seeded random points scaled to ``radius`` and ``height``.

    Parameters
    ----------
    radius : float, metres
        Horizontal half-extent: the farthest vertex lies exactly this far from the z axis.
    height : float, metres
        Height of the top above the rock's origin (the ground).
    seed : int
        Seed of the points; the same seed gives the same rock.
    sink : float, metres
        Depth of the base below the origin, to bury the rock on uneven ground.

    Returns
    -------
    trimesh.Trimesh
        A watertight convex mesh in the rock's frame (z up, origin on the ground): the hull of
        :func:`rock_points` (:func:`convex_hull`, the same mesh as trimesh's own hull).

    Examples
    --------
    >>> m = rock_mesh(0.5, 0.4, seed=3, sink=0.1)
    >>> m.is_convex, m.is_watertight, m.bounds[:, 2].round(6).tolist()
    (True, True, [-0.1, 0.4])
    """
    vertices, faces = convex_hull(rock_points(radius, height, seed, sink))
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=False)


def scene_spec(
    world: World,
    *,
    loose_rocks: float = 0.0,
    seed: int = 0,
    visuals: bool = True,
    robot: bool = True,
    physics: PhysicsConfig | None = None,
) -> mujoco.MjSpec:
    """The scene of ``world`` as an uncompiled :class:`mujoco.MjSpec` (see :func:`build_scene`);
    without ``robot``, the terrain, rocks and plants alone (what :mod:`sim.lidar` scans)."""
    if not isinstance(world, World):
        raise InputError(f"world must be a learch.world.world.World, got {type(world).__name__}")
    physics = PhysicsConfig() if physics is None else physics
    if not isinstance(physics, PhysicsConfig):
        raise InputError(f"physics must be a sim.configs.PhysicsConfig, got {physics!r}")
    loose_rocks = float(loose_rocks)
    if not 0.0 <= loose_rocks <= 1.0:
        raise InputError(f"loose_rocks must be a fraction in [0, 1], got {loose_rocks!r}")
    spec = mujoco.MjSpec()
    spec.modelname = f"roughnav_{world.world_id}"
    # Sleeping lets MuJoCo compute the poses of static geoms (the rocks) once instead of at
    # every step, and lets resting loose rocks sleep; the robot itself never sleeps.
    spec.option.enableflags |= mujoco.mjtEnableBit.mjENBL_SLEEP
    if robot:
        attach_robot(spec)
    _add_terrain(spec, world)
    loose = np.random.default_rng(seed).random(len(world.rock_radius)) < loose_rocks
    _add_rocks(spec, world, loose)
    _apply_physics(spec, physics, robot)
    if visuals:
        _add_plants(spec, world)
    xmin, ymin, xmax, ymax = world.bounds
    spec.stat.center = [(xmin + xmax) / 2, (ymin + ymax) / 2, float(world.elevation.mean())]
    spec.stat.extent = max(xmax - xmin, ymax - ymin) / 2
    spec.worldbody.add_light(
        name="sun",
        pos=[0, 0, 50],
        dir=[0.3, 0.2, -1],
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        castshadow=False,
    )
    return spec


def build_scene(
    world: World,
    *,
    loose_rocks: float = 0.0,
    seed: int = 0,
    visuals: bool = True,
    physics: PhysicsConfig | None = None,
) -> mujoco.MjModel:
    """Compile the MuJoCo scene of ``world`` with the robot attached (see the module docstring).

    Parameters
    ----------
    world : learch.world.world.World
        The ground truth: elevation, rocks, plants and grass.
    loose_rocks : float in [0, 1]
        Fraction of the rocks, drawn with ``seed``, that are free bodies instead of fixed ones.
    seed : int
        Seed of the choice of loose rocks.
    visuals : bool
        Add the non-colliding plant visuals. They do not change the physics.
    physics : sim.configs.PhysicsConfig, optional
        Timestep, solver, sensors and wheel contacts; the reference settings when None.

    Returns
    -------
    mujoco.MjModel
        Names as in :mod:`sim.constants`; the robot's free joint is at the origin until placed.

    Examples
    --------
    >>> m = build_scene(World(np.zeros((4, 6)), resolution=0.5, origin=(10.0, 0.0)))
    >>> m.geom(C.TERRAIN_GEOM).pos.tolist(), m.hfield_size[0].tolist()
    ([11.5, 1.0, 0.0], [1.25, 0.75, 0.001, 1.0])
    """
    spec = scene_spec(world, loose_rocks=loose_rocks, seed=seed, visuals=visuals, physics=physics)
    return spec.compile()


def _apply_physics(spec: mujoco.MjSpec, physics: PhysicsConfig, robot: bool) -> None:
    """Put ``physics`` into ``spec``: options, and the wheels' contact with the terrain."""
    spec.option.timestep = physics.timestep
    spec.option.iterations = physics.iterations
    spec.option.tolerance = physics.tolerance
    if not physics.sensors:
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_SENSOR
    if not robot or physics.wheel_contact == "cylinder":
        return
    # Sphere contacts: the terrain meets a sphere of the wheel's radius at each wheel centre
    # (a far cheaper pair against a height field than the cylinder), the rocks still meet
    # the cylinder, so that a rock between the wheels stays between them.
    spec.geom(C.TERRAIN_GEOM).conaffinity |= C.TERRAIN_PROBE_BIT
    for geom in spec.geoms:
        if geom.name.startswith(C.ROCK_PREFIX):
            geom.conaffinity |= C.ROCK_PROBE_BIT
    for wheel, body, sphere in zip(C.WHEEL_GEOMS, C.WHEEL_BODIES, C.WHEEL_SPHERES, strict=True):
        cylinder = spec.geom(wheel)
        cylinder.contype, cylinder.conaffinity = C.ROCK_PROBE_BIT, 0
        spec.body(body).add_geom(
            name=sphere,
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[C.WHEEL_RADIUS, 0, 0],
            pos=cylinder.pos,
            mass=0,
            contype=C.TERRAIN_PROBE_BIT,
            conaffinity=0,
            condim=cylinder.condim,
            friction=cylinder.friction,
            group=C.WHEEL_SPHERE_GROUP,
            rgba=[0.1, 0.1, 0.1, 0.3],
        )


def terrain_extent(world: World) -> tuple[float, float, float, float]:
    """(xmin, ymin, xmax, ymax) of the height field: the world's sample centres, metres."""
    xmin, ymin, xmax, ymax = world.bounds
    half = world.resolution / 2
    return (xmin + half, ymin + half, xmax - half, ymax - half)


def _add_terrain(spec: mujoco.MjSpec, world: World) -> None:
    z = world.elevation
    zmin = float(z.min())
    relief = max(float(z.max()) - zmin, MIN_RELIEF)
    rows, cols = world.shape
    xmin, ymin, xmax, ymax = terrain_extent(world)
    spec.add_hfield(
        name=C.TERRAIN_HFIELD,
        size=[(xmax - xmin) / 2, (ymax - ymin) / 2, relief, TERRAIN_BASE],
        nrow=rows,
        ncol=cols,
        userdata=((z - zmin) / relief).astype(np.float32).ravel(),
    )
    spec.worldbody.add_geom(
        name=C.TERRAIN_GEOM,
        type=mujoco.mjtGeom.mjGEOM_HFIELD,
        hfieldname=C.TERRAIN_HFIELD,
        pos=[(xmin + xmax) / 2, (ymin + ymax) / 2, zmin],
        contype=C.STATIC_CONTYPE,
        conaffinity=C.STATIC_CONAFFINITY,
        friction=list(FRICTION),
        rgba=[0.55, 0.47, 0.36, 1],
    )


@functools.lru_cache(maxsize=4096)
def _rock_arrays(radius: float, height: float, seed: int, sink: float):
    """:func:`rock_mesh`'s vertices (float32) and faces (int32), read-only and kept per process:
    a navigation builds the same world's scene twice (its LiDAR's and its drive's)."""
    vertices, faces = convex_hull(rock_points(radius, height, seed, sink))
    vertices = vertices.astype(np.float32).ravel()
    faces = faces.astype(np.int32).ravel()
    vertices.flags.writeable = faces.flags.writeable = False
    return vertices, faces


def _add_rocks(spec: mujoco.MjSpec, world: World, loose: np.ndarray) -> None:
    grounds, lows, highs = rock_placement(world)
    for i, (xy, radius, height, seed) in enumerate(
        zip(world.rock_xy, world.rock_radius, world.rock_height, world.rock_seed, strict=True)
    ):
        ground = float(grounds[i])
        name = C.rock_name(i)
        sink = 0.0 if loose[i] else ground - lows[i] + BASE_CLEARANCE
        vertices, faces = _rock_arrays(float(radius), float(height), int(seed), float(sink))
        spec.add_mesh(name=name, uservert=vertices, userface=faces)
        geom = dict(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname=name,
            friction=list(FRICTION),
            rgba=[0.5, 0.5, 0.52, 1],
        )
        if loose[i]:
            body = spec.worldbody.add_body(name=name, pos=[*xy, max(ground, highs[i]) + 0.02])
            body.add_freejoint()
            body.add_geom(
                **geom,
                density=ROCK_DENSITY,
                contype=C.SOLID_CONTYPE,
                conaffinity=C.SOLID_CONAFFINITY,
            )
        else:
            spec.worldbody.add_geom(
                **geom,
                pos=[*xy, ground],
                contype=C.STATIC_CONTYPE,
                conaffinity=C.STATIC_CONAFFINITY,
            )


def _add_plants(spec: mujoco.MjSpec, world: World) -> None:
    ground = world.height_at(world.plant_xy) if len(world.plant_xy) else np.zeros(0)
    for i, (xy, radius, height, density, z) in enumerate(
        zip(
            world.plant_xy,
            world.plant_radius,
            world.plant_height,
            world.plant_density,
            ground,
            strict=True,
        )
    ):
        half = min(radius, height / 2)
        stem = height - half
        green = [0.2, 0.45 + 0.2 * (1 - density), 0.15, 0.35 + 0.5 * density]
        visual = dict(contype=0, conaffinity=0, group=C.VISUAL_GROUP, density=0)
        if stem > 0.05:
            spec.worldbody.add_geom(
                name=C.plant_name(i, "stem"),
                type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                size=[0.03 + 0.05 * radius, stem / 2, 0],
                pos=[*xy, z + stem / 2],
                rgba=[0.4, 0.3, 0.2, 1],
                **visual,
            )
        spec.worldbody.add_geom(
            name=C.plant_name(i, "canopy"),
            type=mujoco.mjtGeom.mjGEOM_ELLIPSOID,
            size=[radius, radius, half],
            pos=[*xy, z + height - half],
            rgba=green,
            **visual,
        )


def export_scene(
    world: World,
    folder: str | Path,
    *,
    loose_rocks: float = 0.0,
    seed: int = 0,
    physics: PhysicsConfig | None = None,
) -> Path:
    """Write the scene as ``folder/scene.xml`` plus its assets, for ``python -m mujoco.viewer``.

    The height field goes to ``terrain.bin`` in MuJoCo's binary format (int32 nrow, int32 ncol,
    then float32 data, row 0 at -y, already normalised to [0, 1]); each rock mesh goes to
    ``meshes/rock_XXXX.stl``. Every file is written atomically. The exported model compiles to
    the same physics as :func:`build_scene`'s.

    Returns
    -------
    pathlib.Path
        The path of ``scene.xml``.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: export folder does not exist")
    spec = scene_spec(world, loose_rocks=loose_rocks, seed=seed, visuals=True, physics=physics)
    (folder / "meshes").mkdir(exist_ok=True)
    for mesh in spec.meshes:
        vertices = np.asarray(mesh.uservert, dtype=np.float64).reshape(-1, 3)
        faces = np.asarray(mesh.userface, dtype=np.int64).reshape(-1, 3)
        with atomic_write(folder / "meshes" / f"{mesh.name}.stl") as handle:
            handle.write(trimesh.Trimesh(vertices, faces, process=False).export(file_type="stl"))
        mesh.file = f"meshes/{mesh.name}.stl"
        mesh.uservert = []
        mesh.userface = []
    hfield = spec.hfield(C.TERRAIN_HFIELD)
    data = np.asarray(hfield.userdata, dtype="<f4")
    with atomic_write(folder / "terrain.bin") as handle:
        handle.write(struct.pack("<ii", hfield.nrow, hfield.ncol))
        handle.write(data.tobytes())
    hfield.file = "terrain.bin"
    hfield.userdata = []
    hfield.nrow = hfield.ncol = 0
    spec.modelfiledir = str(folder.resolve())
    spec.compile()
    path = folder / "scene.xml"
    write_text(path, spec.to_xml())
    return path
