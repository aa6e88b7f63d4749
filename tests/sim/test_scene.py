import math

import mujoco
import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from learch.errors import InputError
from learch.terrain.vegetation import VegetationDrag, vegetation_resistance
from learch.world.generate import generate_world
from learch.world.rocks import rock_surface
from learch.world.world import World
from sim import constants as C
from sim.robot import RobotIds, pose_on_ground
from sim.scene import build_scene, convex_hull, export_scene, rock_mesh, rock_points, terrain_extent

N = 60  # 30 m at 0.5 m


def _incline(deg: float) -> World:
    x = (np.arange(N) + 0.5) * 0.5
    return World(np.tile(math.tan(math.radians(deg)) * np.clip(x - 10.0, 0, None), (N, 1)))


def _rocks(n: int = 12, height: float = 0.8) -> World:
    ys = np.linspace(6.0, 24.0, n)
    return World(
        np.zeros((N, N)),
        rock_xy=np.column_stack([np.full(n, 15.0), ys]),
        rock_radius=np.full(n, 0.6),
        rock_height=np.full(n, height),
        rock_seed=np.arange(n),
    )


def _vegetation() -> World:
    xs, ys = np.meshgrid(np.arange(10.0, 20.0, 1.5), np.arange(10.0, 20.0, 1.5))
    k = xs.size
    return World(
        np.zeros((N, N)),
        plant_xy=np.column_stack([xs.ravel(), ys.ravel()]),
        plant_radius=np.full(k, 0.7),
        plant_height=np.full(k, 2.0),
        plant_density=np.full(k, 0.9),
        grass=np.full((N, N), 0.3),
    )


def _hills() -> World:
    rows, cols = np.mgrid[0:N, 0:N] * 0.5
    return World(3.0 * np.sin(cols / 4.0) * np.cos(rows / 5.0) + 10.0, origin=(-7.0, 3.0))


def _generated(kind: str):
    from learch.world.generate import generate_world

    return lambda: generate_world(3, size_m=30.0, kind=kind)


def _realized() -> World:
    """A bare hillside realised from codes: a rubble band and vegetation with plants."""
    from learch.terrain.annotation_io import CellCodes
    from learch.world.realize import realize

    bare = _hills()
    rubble = np.zeros((6, 6))
    rubble[:, 1] = rubble[4, 3:] = 1.0
    vegetation = np.linspace(0.0, 0.9, 36).reshape(6, 6)
    plants = np.where(vegetation > 0.5, 2.5, np.nan)
    return realize(bare, CellCodes(vegetation, rubble, plant_height=plants), 5.0, seed=3)


SCENES = {
    "flat": lambda: World(np.zeros((N, N))),
    "incline_10": lambda: _incline(10.0),
    "incline_45": lambda: _incline(45.0),
    "rock_wall": _rocks,
    "vegetation": _vegetation,
    "hills": _hills,
    "realized": _realized,
    **{
        f"generated_{k}": _generated(k) for k in ("flat", "slopes", "rubble", "vegetation", "mixed")
    },
}


def _place(model, data, world, xy=(15.0, 15.0)):
    ids = RobotIds.of(model)
    ground = np.array([*xy, float(world.height_at(np.array(xy)))])
    pos, quat = pose_on_ground(np.array([0.0, 0.0, 1.0]), ground, 0.0, clearance=0.05)
    data.qpos[ids.qpos : ids.qpos + 3] = pos
    data.qpos[ids.qpos + 3 : ids.qpos + 7] = quat
    return ids


@pytest.mark.parametrize("kind", sorted(SCENES))
@pytest.mark.parametrize("loose", [0.0, 0.5])
def test_every_scene_compiles_steps_and_stays_finite(kind, loose):
    world = SCENES[kind]()
    model = build_scene(world, loose_rocks=loose, seed=1)
    data = mujoco.MjData(model)
    ids = _place(model, data, world)
    data.ctrl[list(ids.actuators)] = 3.0
    mujoco.mj_step(model, data, nstep=300)
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
    assert not data.warning.number.any()
    # The robot stands on the ground (not fallen through it, not flying).
    base = data.qpos[ids.qpos : ids.qpos + 3]
    ground = float(world.height_at(base[:2]))
    assert ground - 0.1 < base[2] < ground + 1.5


def test_hfield_normalisation_and_placement():
    world = _hills()
    model = build_scene(world)
    z = world.elevation
    hf = model.hfield(C.TERRAIN_HFIELD)
    data = model.hfield_data.reshape(hf.nrow[0], hf.ncol[0])
    assert data.min() == 0.0 and data.max() == pytest.approx(1.0)
    relief = z.max() - z.min()
    np.testing.assert_allclose(hf.size, [14.75, 14.75, relief, 1.0])
    geom = model.geom(C.TERRAIN_GEOM)
    np.testing.assert_allclose(geom.pos, [-7.0 + 15.0, 3.0 + 15.0, z.min()])
    np.testing.assert_allclose(data * relief + z.min(), z, atol=1e-5 * relief)
    np.testing.assert_allclose(terrain_extent(world), (-6.75, 3.25, 22.75, 32.75))


def _ray_down(model, data, xy):
    geomid = np.zeros(1, np.int32)
    top = 100.0
    dist = mujoco.mj_ray(
        model, data, np.array([*xy, top]), np.array([0.0, 0.0, -1.0]), None, 1, -1, geomid
    )
    assert geomid[0] == model.geom(C.TERRAIN_GEOM).id
    return top - dist


def test_ray_cast_onto_the_hfield_returns_the_world_elevation():
    world = _hills()
    model = build_scene(world)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    rng = np.random.default_rng(0)
    z, h = world.elevation, world.resolution
    # At sample centres, the hfield's vertices: exact up to float32 storage.
    rc = rng.integers(0, N, (50, 2))
    xy = np.column_stack(
        [world.origin[0] + (rc[:, 1] + 0.5) * h, world.origin[1] + (rc[:, 0] + 0.5) * h]
    )
    hits = np.array([_ray_down(model, data, p) for p in xy])
    np.testing.assert_allclose(hits, z[rc[:, 0], rc[:, 1]], atol=1e-5 * np.ptp(z) + 1e-9)
    # At random points: MuJoCo's triangles and the world's bilinear surface differ by at most a
    # quarter of the cell's twist |z00 - z01 - z10 + z11|; a half-cell misalignment would cost
    # the slope times h / 2, far more on these hills.
    xmin, ymin, xmax, ymax = terrain_extent(world)
    xy = rng.uniform([xmin, ymin], [xmax, ymax], (300, 2))
    hits = np.array([_ray_down(model, data, p) for p in xy])
    c = np.minimum(((xy[:, 0] - world.origin[0]) / h - 0.5).astype(int), N - 2)
    r = np.minimum(((xy[:, 1] - world.origin[1]) / h - 0.5).astype(int), N - 2)
    twist = np.abs(z[r, c] - z[r, c + 1] - z[r + 1, c] + z[r + 1, c + 1])
    err = np.abs(hits - world.height_at(xy))
    assert np.all(err <= twist / 4 + 1e-4), err.max()
    assert np.max(twist / 4) < 0.03 < np.max(np.abs(np.gradient(z, h)[1])) * h / 2


def test_rock_mesh_is_convex_seeded_and_scaled():
    a, b, c = rock_mesh(0.5, 0.3, 7), rock_mesh(0.5, 0.3, 7), rock_mesh(0.5, 0.3, 8)
    np.testing.assert_array_equal(a.vertices, b.vertices)
    assert a.volume != pytest.approx(c.volume, rel=1e-3)  # another seed, another rock
    for m in (a, c):
        assert m.is_convex and m.is_watertight
        assert np.hypot(m.vertices[:, 0], m.vertices[:, 1]).max() == pytest.approx(0.5)
        assert m.vertices[:, 2].max() == pytest.approx(0.3)
        assert m.vertices[:, 2].min() == pytest.approx(0.0)


@settings(max_examples=300, deadline=None)
@given(
    radius=st.floats(0.05, 1.5),
    height=st.floats(0.05, 1.5),
    seed=st.integers(0, 2**32 - 1),
    sink=st.one_of(st.just(0.0), st.floats(0.0, 1.0)),
)
def test_rock_hull_is_trimeshs_hull(radius, height, seed, sink):
    # The peer: trimesh's own convex hull of the same points, vertex for vertex, face for face.
    points = rock_points(radius, height, seed, sink)
    vertices, faces = convex_hull(points)
    peer = trimesh.convex.convex_hull(points)
    np.testing.assert_array_equal(vertices, peer.vertices)
    np.testing.assert_array_equal(faces, peer.faces)


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(4, 40))
def test_convex_hull_of_any_cloud_is_trimeshs_hull(seed, n):
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(n, 3)) * rng.uniform(0.01, 10.0, 3)
    vertices, faces = convex_hull(points)
    peer = trimesh.convex.convex_hull(points)
    np.testing.assert_array_equal(vertices, peer.vertices)
    np.testing.assert_array_equal(faces, peer.faces)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # trimesh: a flat hull has no volume
def test_a_flat_cloud_gets_trimeshs_repaired_hull():
    # qhull refuses coplanar points; trimesh then joggles them, and so does convex_hull.
    xy = np.random.default_rng(0).uniform(size=(12, 2))
    points = np.column_stack([xy, np.zeros(12)])
    vertices, faces = convex_hull(points)
    peer = trimesh.convex.convex_hull(points)
    np.testing.assert_array_equal(vertices, peer.vertices)
    np.testing.assert_array_equal(faces, peer.faces)


def test_rocks_stand_on_the_ground_at_their_height():
    world = _incline(10.0).replace(
        rock_xy=[[8.0, 10.0], [20.0, 20.0]],
        rock_radius=[0.4, 0.9],
        rock_height=[0.3, 1.1],
        rock_seed=[1, 2],
    )
    model = build_scene(world)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    for i in range(2):
        g = model.geom(C.rock_name(i))
        mesh = model.mesh(C.rock_name(i))
        v = model.mesh_vert[mesh.vertadr[0] : mesh.vertadr[0] + mesh.vertnum[0]]
        world_v = data.geom_xpos[g.id] + v @ data.geom_xmat[g.id].reshape(3, 3).T
        ground = float(world.height_at(world.rock_xy[i]))
        assert world_v[:, 2].max() == pytest.approx(ground + world.rock_height[i], abs=1e-5)
        # The base is buried below the lowest ground of the footprint: no gap under the rock.
        low = world.height_at(world_v[:, :2]).min()
        assert world_v[:, 2].min() < low
        assert model.geom_contype[g.id] == C.STATIC_CONTYPE


def test_the_truths_rock_surface_is_the_top_of_the_scenes_rocks():
    # Rays cast straight down in the built scene against learch.world.rocks.rock_surface, the
    # solids the calibrated truth reads: on a tilted plane (where MuJoCo's triangles and the
    # bilinear ground agree), over every pixel near four rocks, one of them overlapping another.
    world = _incline(10.0).replace(
        rock_xy=[[12.0, 10.0], [16.3, 15.1], [16.9, 15.6], [21.0, 20.0]],
        rock_radius=[0.4, 0.9, 0.5, 1.2],
        rock_height=[0.3, 1.1, 0.6, 0.2],
        rock_seed=[1, 2, 3, 4],
    )
    model = build_scene(world)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    s = 5
    surface = rock_surface(world, s)
    px = world.resolution / s
    checked = on_rock = 0
    for (cx, cy), radius in zip(world.rock_xy, world.rock_radius, strict=True):
        for i in range(int((cy - radius - 0.3) / px), int((cy + radius + 0.3) / px) + 1):
            for j in range(int((cx - radius - 0.3) / px), int((cx + radius + 0.3) / px) + 1):
                xy = np.array([world.origin[0] + (j + 0.5) * px, world.origin[1] + (i + 0.5) * px])
                geomid = np.zeros(1, np.int32)
                top = 100.0
                dist = mujoco.mj_ray(
                    model,
                    data,
                    np.array([*xy, top]),
                    np.array([0.0, 0.0, -1.0]),
                    None,
                    1,
                    -1,
                    geomid,
                )
                above = top - dist - float(world.height_at(xy))
                if geomid[0] == model.geom(C.TERRAIN_GEOM).id:
                    assert surface[i, j] <= 1e-4
                else:
                    on_rock += 1
                    assert surface[i, j] == pytest.approx(above, abs=1e-4)
                checked += 1
    assert on_rock > 200 and checked > on_rock
    # Rocks not taller than min_height are left out, the others are kept whole.
    three = world.replace(
        rock_xy=world.rock_xy[:3],
        rock_radius=world.rock_radius[:3],
        rock_height=world.rock_height[:3],
        rock_seed=world.rock_seed[:3],
    )
    np.testing.assert_array_equal(rock_surface(world, s, 0.25), rock_surface(three, s))


def test_loose_rocks_are_free_bodies_that_come_to_rest_on_the_ground():
    world = _rocks(10, 0.4)
    assert model_free_joints(build_scene(world, loose_rocks=0.0)) == 1
    model = build_scene(world, loose_rocks=1.0)
    assert model_free_joints(model) == 11
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=400)
    for i in range(10):
        body = model.body(C.rock_name(i)).id
        assert abs(data.xpos[body, 2]) < 0.5
        assert np.linalg.norm(data.cvel[body]) < 0.05
    some = build_scene(world, loose_rocks=0.5, seed=3)
    assert 1 < model_free_joints(some) < 11
    assert model_free_joints(build_scene(world, loose_rocks=0.5, seed=3)) == model_free_joints(some)


def model_free_joints(model) -> int:
    return int(np.sum(model.jnt_type == mujoco.mjtJoint.mjJNT_FREE))


def test_vegetation_field_adds_plants_and_grass_and_caps_height():
    drag = VegetationDrag(footprint=0.1)
    world = World(
        np.zeros((10, 10)),
        plant_xy=[[2.0, 2.0], [2.25, 1.9]],
        plant_radius=[1.0, 0.3],
        plant_height=[3.0, 0.5],
        plant_density=[0.5, 1.0],
        grass=np.full((10, 10), 0.25),
    )
    field = vegetation_resistance(world, drag)
    # Sample (3, 4) is centred at (2.25, 1.75): inside both discs.
    assert field[3, 4] == pytest.approx(0.5 * 1000 * 1.2 + 1.0 * 1000 * 0.5 + 0.25 * 40)
    assert field[3, 2] == pytest.approx(0.5 * 1000 * 1.2 + 10.0)  # (1.25, 1.75): the big one
    assert field[9, 9] == pytest.approx(10.0)  # grass only
    assert vegetation_resistance(World(np.zeros((4, 4)))).max() == 0.0


def test_vegetation_visuals_do_not_collide():
    model = build_scene(_vegetation())
    canopy = model.geom(C.plant_name(0, "canopy"))
    assert canopy.contype[0] == 0 and canopy.conaffinity[0] == 0
    assert canopy.group[0] == C.VISUAL_GROUP
    assert build_scene(_vegetation(), visuals=False).ngeom < model.ngeom


def test_export_opens_as_the_same_scene(tmp_path):
    world = _hills().replace(
        rock_xy=[[0.0, 8.0], [3.0, 12.0]],
        rock_radius=[0.5, 0.7],
        rock_height=[0.4, 0.9],
        rock_seed=[4, 5],
    )
    path = export_scene(world, tmp_path, loose_rocks=0.5, seed=2)
    assert path == tmp_path / "scene.xml"
    assert (tmp_path / "terrain.bin").is_file() and len(
        list((tmp_path / "meshes").glob("*.stl"))
    ) == 2
    exported = mujoco.MjModel.from_xml_path(str(path))
    built = build_scene(world, loose_rocks=0.5, seed=2)
    np.testing.assert_allclose(exported.hfield_data, built.hfield_data, atol=1e-6)
    np.testing.assert_allclose(exported.hfield_size, built.hfield_size, rtol=1e-5)
    assert exported.nbody == built.nbody and exported.nu == built.nu
    for name in (C.TERRAIN_GEOM, C.rock_name(0), C.rock_name(1), C.CHASSIS_GEOM):
        np.testing.assert_allclose(exported.geom(name).pos, built.geom(name).pos, atol=1e-5)
    for i in range(built.nmesh):
        a, b = (
            m.mesh_vert[m.mesh_vertadr[i] : m.mesh_vertadr[i] + m.mesh_vertnum[i]]
            for m in (exported, built)
        )
        a, b = (v[np.lexsort(np.round(v, 4).T)] for v in (a, b))
        np.testing.assert_allclose(a, b, atol=1e-5)


def test_bad_arguments_are_rejected(tmp_path):
    with pytest.raises(InputError, match="loose_rocks"):
        build_scene(World(np.zeros((4, 4))), loose_rocks=1.5)
    with pytest.raises(InputError, match="World"):
        build_scene(np.zeros((4, 4)))
    with pytest.raises(InputError, match="does not exist"):
        export_scene(World(np.zeros((4, 4))), tmp_path / "missing")
    with pytest.raises(InputError, match="viscous_fraction"):
        VegetationDrag(viscous_fraction=2.0)


def test_exported_scene_drives_like_the_built_one(tmp_path):
    from sim.rollout import drive

    world = _rocks(6, 0.12)
    path = [[5.0, 10.0], [25.0, 12.0]]
    exported = mujoco.MjModel.from_xml_path(str(export_scene(world, tmp_path)))
    a, b = drive(world, path, scene=exported), drive(world, path)
    assert a.verdict == b.verdict == "reached"
    assert a.time_s == pytest.approx(b.time_s, abs=0.2)
    np.testing.assert_allclose(a.trace["pos"][-1], b.trace["pos"][-1], atol=0.1)


def test_every_constant_names_an_element_of_the_scene():
    model = build_scene(
        _vegetation().replace(
            rock_xy=[[5.0, 5.0]], rock_radius=[0.3], rock_height=[0.2], rock_seed=[0]
        )
    )
    assert model.joint(C.ROOT_JOINT).type[0] == mujoco.mjtJoint.mjJNT_FREE
    model.body(C.BASE_BODY), model.geom(C.CHASSIS_GEOM), model.site(C.IMU_SITE)
    model.camera(C.CHASE_CAMERA), model.geom(C.TERRAIN_GEOM), model.geom(C.rock_name(0))
    for name in (*C.WHEEL_JOINTS,):
        assert model.joint(name).type[0] == mujoco.mjtJoint.mjJNT_HINGE
    for name in C.WHEEL_GEOMS:
        assert model.geom(name).size[0] == pytest.approx(C.WHEEL_RADIUS)
    for name in C.WHEEL_ACTUATORS:
        assert model.actuator(name).ctrlrange[1] == pytest.approx(C.MAX_WHEEL_SPEED)
    sizes = {C.IMU_ACCEL: 3, C.IMU_GYRO: 3, C.IMU_QUAT: 4, C.IMU_VEL: 3}
    sizes |= {n: 1 for n in (*C.WHEEL_VEL_SENSORS, *C.WHEEL_TORQUE_SENSORS)}
    for name, dim in sizes.items():
        assert model.sensor(name).dim[0] == dim
    # The robot's geometry constants match its MJCF.
    fl, fr, rl = (model.body(model.geom(g).bodyid[0]).pos for g in C.WHEEL_GEOMS[:3])
    assert fl[1] - fr[1] == pytest.approx(C.TRACK) and fl[0] - rl[0] == pytest.approx(C.WHEELBASE)
    data = mujoco.MjData(model)
    ids = _place(model, data, World(np.zeros((N, N))))
    mujoco.mj_step(model, data, nstep=200)
    assert data.qpos[ids.qpos + 2] == pytest.approx(C.BASE_HEIGHT, abs=0.005)


def test_a_scene_built_again_from_the_kept_rock_meshes_is_the_same():
    import sim.scene as scene

    world = generate_world(1, size_m=48.0, kind="mixed")
    scene._rock_arrays.cache_clear()
    first = build_scene(world)
    assert scene._rock_arrays.cache_info().misses == len(world.rock_xy) > 0
    again = build_scene(world)
    assert scene._rock_arrays.cache_info().hits >= len(world.rock_xy)
    for field in ("mesh_vert", "mesh_face", "geom_pos", "geom_size", "body_pos"):
        assert np.array_equal(getattr(first, field), getattr(again, field)), field
    vertices, faces = scene._rock_arrays(0.5, 0.4, 3, 0.1)
    mesh = scene.rock_mesh(0.5, 0.4, 3, sink=0.1)
    assert np.array_equal(vertices, mesh.vertices.astype(np.float32).ravel())
    assert not vertices.flags.writeable and not faces.flags.writeable
