"""The physics settings (sim.configs.PhysicsConfig): what each puts into the scene, and that the
fast settings drive the behaviour the tests of the reference check, the same way everywhere."""

import math

import mujoco
import numpy as np
import pytest

from learch.errors import InputError
from learch.world.world import World
from sim import constants as C
from sim.batch import drive_batch
from sim.configs import DriveConfig, PhysicsConfig
from sim.rollout import drive, scene_physics
from sim.scene import build_scene, export_scene

N = 60  # 30 m at 0.5 m
PATH = [[4.0, 15.0], [26.0, 15.0]]


def _rock_world(height: float = 0.12) -> World:
    """One rock under the left wheels of the straight path (as in test_rollout.py)."""
    return World(
        np.zeros((N, N)),
        rock_xy=[[14.0, 15.28]],
        rock_radius=[0.3],
        rock_height=[height],
        rock_seed=[0],
    )


def _collides(model: mujoco.MjModel, a: int, b: int) -> bool:
    """MuJoCo's contype/conaffinity rule for geoms ``a`` and ``b``."""
    t, f = model.geom_contype, model.geom_conaffinity
    return bool((t[a] & f[b]) or (t[b] & f[a]))


def test_reference_is_the_robots_own_mjcf_and_mujocos_solver_defaults():
    assert PhysicsConfig.reference() == PhysicsConfig(
        timestep=0.005, wheel_contact="cylinder", iterations=100, tolerance=1e-8, sensors=True
    )
    robot = mujoco.MjModel.from_xml_path(str(C.ROBOT_XML))
    model = build_scene(_rock_world(), physics=PhysicsConfig.reference())
    assert model.opt.timestep == robot.opt.timestep == 0.005
    assert model.opt.integrator == robot.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.iterations == 100 and model.opt.tolerance == 1e-8
    assert not model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_SENSOR
    terrain, rock = model.geom(C.TERRAIN_GEOM).id, model.geom(C.rock_name(0)).id
    for name in C.WHEEL_GEOMS:
        wheel = model.geom(name).id
        assert model.geom_type[wheel] == mujoco.mjtGeom.mjGEOM_CYLINDER
        assert _collides(model, wheel, terrain) and _collides(model, wheel, rock)
    with pytest.raises(KeyError):
        model.geom(C.WHEEL_SPHERES[0])
    assert scene_physics(model) == PhysicsConfig.reference()
    assert DriveConfig.reference().physics == PhysicsConfig.reference()
    assert DriveConfig.reference().control_period == 0.02


@pytest.mark.parametrize("loose", [0.0, 1.0])
def test_sphere_contacts_split_each_wheel_between_terrain_and_rocks(loose):
    physics = PhysicsConfig(wheel_contact="sphere", sensors=False)
    model = build_scene(_rock_world(), loose_rocks=loose, physics=physics)
    terrain, rock = model.geom(C.TERRAIN_GEOM).id, model.geom(C.rock_name(0)).id
    chassis = model.geom(C.CHASSIS_GEOM).id
    for cylinder_name, sphere_name, body in zip(
        C.WHEEL_GEOMS, C.WHEEL_SPHERES, C.WHEEL_BODIES, strict=True
    ):
        cylinder, sphere = model.geom(cylinder_name).id, model.geom(sphere_name).id
        assert model.geom_type[sphere] == mujoco.mjtGeom.mjGEOM_SPHERE
        assert model.geom_size[sphere][0] == pytest.approx(C.WHEEL_RADIUS)
        assert model.geom_bodyid[sphere] == model.geom_bodyid[cylinder] == model.body(body).id
        np.testing.assert_allclose(model.geom_pos[sphere], model.geom_pos[cylinder])
        assert model.geom_friction[sphere].tolist() == model.geom_friction[cylinder].tolist()
        # The sphere adds no mass: the robot weighs what it weighed.
        assert _collides(model, sphere, terrain) and not _collides(model, sphere, rock)
        assert _collides(model, cylinder, rock) and not _collides(model, cylinder, terrain)
    # The chassis and the rocks still meet the terrain and each other.
    assert _collides(model, chassis, terrain) and _collides(model, chassis, rock)
    assert _collides(model, rock, terrain) == (loose == 1.0)
    reference = build_scene(_rock_world(), loose_rocks=loose)
    base = model.body(C.BASE_BODY).id
    assert model.body_subtreemass[base] == pytest.approx(reference.body_subtreemass[base])
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_SENSOR
    assert scene_physics(model) == physics


def test_physics_options_reach_the_model():
    physics = PhysicsConfig(timestep=0.004, iterations=20, tolerance=1e-6)
    model = build_scene(World(np.zeros((8, 8))), physics=physics)
    assert (model.opt.timestep, model.opt.iterations, model.opt.tolerance) == (0.004, 20, 1e-6)
    assert scene_physics(model) == physics


@pytest.mark.parametrize(
    "changes",
    [
        {"timestep": 0.0},
        {"timestep": 0.1},
        {"timestep": math.nan},
        {"wheel_contact": "box"},
        {"iterations": 0},
        {"iterations": True},
        {"iterations": 2.5},
        {"tolerance": -1.0},
        {"sensors": "no"},
    ],
)
def test_bad_physics_settings_are_rejected(changes):
    with pytest.raises(InputError, match="PhysicsConfig"):
        PhysicsConfig(**changes)


def test_a_scene_built_with_other_physics_is_refused():
    world = World(np.zeros((N, N)))
    scene = build_scene(world, visuals=False, physics=PhysicsConfig.reference())
    with pytest.raises(InputError, match=r"physics=config\.physics"):
        drive(world, PATH, DriveConfig.fast(), scene=scene)
    with pytest.raises(InputError, match="PhysicsConfig"):
        build_scene(world, physics="fast")
    with pytest.raises(InputError, match=r"DriveConfig\.physics"):
        DriveConfig(physics=None)


@pytest.fixture(scope="module")
def fast_flat():
    return drive(World(np.zeros((N, N))), PATH, DriveConfig.fast())


def test_fast_settings_drive_flat_ground_like_the_reference(fast_flat):
    reference = drive(World(np.zeros((N, N))), PATH, DriveConfig.reference())
    assert fast_flat.verdict == reference.verdict == "reached"
    assert fast_flat.time_s == pytest.approx(reference.time_s, rel=0.03)
    assert fast_flat.distance_m == pytest.approx(reference.distance_m, rel=0.03)
    np.testing.assert_allclose(fast_flat.trace["pos"][-1], reference.trace["pos"][-1], atol=0.3)


def test_fast_settings_drive_over_a_small_rock_and_feel_it(fast_flat):
    r = drive(_rock_world(0.12), PATH, DriveConfig.fast(local=None))
    assert r.verdict == "reached", r.message
    assert r.trace["pos"][:, 2].max() - fast_flat.trace["pos"][:, 2].max() > 0.03
    assert math.degrees(r.trace["tilt"].max()) > 4.0 > math.degrees(fast_flat.trace["tilt"].max())


def test_fast_settings_are_deterministic_and_batches_equal_single_drives():
    world = _rock_world(0.12)
    config = DriveConfig.fast()
    paths = [np.array(PATH), np.array([[4.0, 10.0], [26.0, 20.0]])]
    batch = drive_batch(world, paths, config, executor=None)
    for path, rollout in zip(paths, batch, strict=True):
        alone = drive(world, path, config)
        assert alone.to_json() == rollout.to_json()
        for key, values in alone.trace.items():
            np.testing.assert_array_equal(values, rollout.trace[key])


def test_exported_fast_scene_keeps_its_physics(tmp_path):
    world = _rock_world(0.12)
    physics = PhysicsConfig.fast()
    exported = mujoco.MjModel.from_xml_path(str(export_scene(world, tmp_path, physics=physics)))
    assert scene_physics(exported) == physics
    a = drive(world, PATH, DriveConfig.fast(), scene=exported)
    b = drive(world, PATH, DriveConfig.fast())
    assert a.verdict == b.verdict == "reached"
    assert a.time_s == pytest.approx(b.time_s, abs=0.2)


@pytest.mark.parametrize(
    ("options", "contact", "period"),
    [([], "sphere", 0.05), (["--physics", "reference"], "cylinder", 0.02)],
)
def test_simulate_cli_drives_with_the_named_settings(tmp_path, options, contact, period):
    import json
    import os
    import subprocess
    import sys

    from learch.world.world import save_world

    save_world(World(np.zeros((N, N))), tmp_path / "w.npz")
    line = {"type": "LineString", "coordinates": [[4.0, 15.0], [12.0, 15.0]]}
    feature = {"type": "Feature", "properties": {}, "geometry": line}
    (tmp_path / "p.geojson").write_text(
        json.dumps({"type": "FeatureCollection", "features": [feature]})
    )
    out = tmp_path / "run"
    argv = ["--world", str(tmp_path / "w.npz"), "--path", str(tmp_path / "p.geojson")]
    done = subprocess.run(
        [sys.executable, "-m", "sim.cli", "simulate", *argv, "--out", str(out), *options],
        capture_output=True,
        text=True,
        env={**os.environ, "MUJOCO_GL": "egl"},
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "simulate.json").read_text())
    assert summary["verdicts"] == {"reached": 1}
    assert summary["config"]["physics"]["wheel_contact"] == contact
    assert summary["config"]["control_period"] == period
    scene = mujoco.MjModel.from_xml_path(str(out / "scene" / "scene.xml"))
    assert scene_physics(scene).wheel_contact == contact
    wrong = ["--out", str(tmp_path / "x"), "--physics-wheel-contact", "box"]
    bad = subprocess.run(
        [sys.executable, "-m", "sim.cli", "simulate", *argv, *wrong],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert bad.returncode == 2 and not (tmp_path / "x").exists()
