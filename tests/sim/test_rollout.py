"""Physical truth of rollouts: what a Husky-like robot can and cannot drive."""

import json
import math
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import mujoco
import numpy as np
import pytest

import sim.rollout
from learch.errors import InputError
from learch.world.world import World
from sim.batch import drive_batch
from sim.outcomes import TRACE_KEYS, VERDICTS
from sim.rollout import DriveConfig, drive
from sim.scene import build_scene

N = 60  # 30 m at 0.5 m
STRAIGHT = np.array([[4.0, 15.0], [26.0, 15.0]])
FLAT = World(np.zeros((N, N)), world_id="flat")


def _incline(deg: float) -> World:
    x = (np.arange(N) + 0.5) * 0.5
    z = math.tan(math.radians(deg)) * np.clip(x - 8.0, 0, None)
    return World(np.tile(z, (N, 1)), world_id=f"incline{deg:g}")


def _plants(density: float, height: float) -> World:
    xs, ys = np.meshgrid(np.arange(10.0, 20.01, 1.0), np.arange(12.0, 18.01, 1.0))
    k = xs.size
    return FLAT.replace(
        plant_xy=np.column_stack([xs.ravel(), ys.ravel()]),
        plant_radius=np.full(k, 0.5),
        plant_height=np.full(k, height),
        plant_density=np.full(k, density),
    )


@pytest.fixture(scope="module")
def flat_run():
    return drive(FLAT, STRAIGHT)


def test_straight_path_on_flat_is_reached(flat_run):
    r = flat_run
    assert r.verdict == "reached", r.message
    assert np.hypot(*(r.trace["pos"][-1, :2] - STRAIGHT[-1])) <= 1.0
    # It drove the path at about its cruise speed of 1 m/s, and no further than the path.
    assert 20.0 < r.distance_m < 22.0
    assert r.time_s < 1.2 * 22.0
    assert r.trace["speed"].max() == pytest.approx(1.0, abs=0.05)


def test_trace_is_complete_and_consistent(flat_run):
    tr = flat_run.trace
    assert set(tr) == set(TRACE_KEYS)
    n = len(tr["t"])
    shapes = {"pos": (n, 3), "quat_wxyz": (n, 4), "wheel_torque": (n, 4)}
    for k, v in tr.items():
        assert v.shape == shapes.get(k, (n,)) and np.all(np.isfinite(v)), k
    np.testing.assert_allclose(np.diff(tr["t"][:-1]), 0.1, atol=1e-9)  # 10 Hz samples
    assert tr["t"][-1] == pytest.approx(flat_run.time_s)
    assert np.all(np.diff(tr["energy"]) >= 0) and np.all(np.diff(tr["distance"]) >= 0)
    assert tr["energy"][-1] == pytest.approx(flat_run.energy_j)
    assert tr["distance"][-1] == pytest.approx(flat_run.distance_m)
    np.testing.assert_allclose(np.linalg.norm(tr["quat_wxyz"], axis=1), 1.0, atol=1e-6)
    limit = build_scene(FLAT, visuals=False).actuator_forcerange[:, 1]
    assert np.all(np.abs(tr["wheel_torque"]) <= limit + 1e-9)  # the actuators' torque limit
    record = flat_run.to_json()
    assert set(record) == {"verdict", "time_s", "distance_m", "energy_j", "message"}
    assert json.loads(json.dumps(record)) == record


def test_ten_degree_incline_is_climbed():
    r = drive(_incline(10.0), STRAIGHT)
    assert r.verdict == "reached", r.message
    assert r.trace["pos"][-1, 2] > 2.5  # 17 m up a 10 deg slope: 3 m higher
    assert math.degrees(np.median(r.trace["tilt"][-50:])) == pytest.approx(10.0, abs=1.5)


@pytest.mark.parametrize("deg", [45.0, 55.0])
def test_steep_incline_is_never_climbed(deg):
    r = drive(_incline(deg), STRAIGHT)
    assert r.verdict in ("flipped", "stuck"), r.message
    assert r.trace["pos"][:, 0].max() < 10.0  # never much past the foot of the slope at x = 8


def test_wall_of_large_rocks_stops_the_robot():
    ys = np.arange(4.0, 26.5, 1.0)
    world = FLAT.replace(
        rock_xy=np.column_stack([np.full(len(ys), 15.0), ys]),
        rock_radius=np.full(len(ys), 0.6),
        rock_height=np.full(len(ys), 0.8),
        rock_seed=np.arange(len(ys)),
    )
    r = drive(world, STRAIGHT)
    assert r.verdict == "stuck", r.message
    assert r.trace["pos"][:, 0].max() < 15.0


def test_driving_over_a_rock_lifts_and_rolls_the_robot(flat_run):
    # A 12 cm rock under the left wheels' track (0.28 m left of the centre line).
    world = FLAT.replace(
        rock_xy=[[14.0, 15.28]], rock_radius=[0.3], rock_height=[0.12], rock_seed=[0]
    )
    r = drive(world, STRAIGHT)
    assert r.verdict == "reached", r.message
    lift = r.trace["pos"][:, 2].max() - flat_run.trace["pos"][:, 2].max()
    assert lift > 0.03
    assert math.degrees(r.trace["tilt"].max()) > 4.0 > math.degrees(flat_run.trace["tilt"].max())


def test_dense_tall_vegetation_stops_the_robot():
    r = drive(_plants(1.0, 2.0), STRAIGHT)
    assert r.verdict == "stuck", r.message
    assert r.trace["pos"][:, 0].max() < 12.0


def test_vegetation_slows_the_robot_in_proportion(flat_run):
    medium = drive(_plants(0.5, 1.0), STRAIGHT)  # 500 N of resistance over 10 m
    light = drive(_plants(0.3, 0.6), STRAIGHT)  # 180 N
    grass = drive(FLAT.replace(grass=np.full((N, N), 0.3)), STRAIGHT)  # 12 N everywhere
    for r in (medium, light, grass):
        assert r.verdict == "reached", r.message
    assert medium.time_s > 1.3 * flat_run.time_s
    assert grass.time_s < 1.03 * flat_run.time_s and light.time_s < 1.05 * flat_run.time_s
    # Work done against the vegetation: about resistance x distance.
    assert flat_run.energy_j < grass.energy_j < light.energy_j < medium.energy_j
    assert light.energy_j - flat_run.energy_j == pytest.approx(180.0 * 10.0, rel=0.35)


def test_timeout_and_unstable_verdicts():
    r = drive(FLAT, STRAIGHT, DriveConfig(time_limit=3.0))
    assert r.verdict == "timeout" and r.time_s == pytest.approx(3.0, abs=0.03)
    scene = build_scene(FLAT, visuals=False)
    scene.actuator_gainprm[0, 0] = np.nan  # a broken model: NaN wheel torque
    r = drive(FLAT, STRAIGHT, scene=scene)
    assert r.verdict == "unstable"
    # Which warning MuJoCo raises for a NaN torque is the engine's choice (BADQACC in 3.x,
    # BADQPOS in 4.x); the verdict's message must name one of its "bad state" warnings.
    bad_state = [n for n in dir(mujoco.mjtWarning) if n.startswith("mjWARN_BAD")]
    assert any(name in r.message for name in bad_state), r.message
    assert set(VERDICTS) >= {"reached", "stuck", "flipped", "timeout", "left_map", "unstable"}


def test_leaving_the_map_is_a_verdict():
    # The path runs 5 cm inside the drivable margin; the robot overshoots its corner.
    r = drive(FLAT, [[15.0, 15.0], [15.0, 0.8], [25.0, 0.8]])
    assert r.verdict == "left_map", r.message
    assert r.trace["pos"][-1, 1] < 0.75


def test_bad_inputs_are_rejected():
    with pytest.raises(InputError, match="World"):
        drive(np.zeros((4, 4)), STRAIGHT)
    with pytest.raises(InputError, match=r"DriveConfig\.control"):
        DriveConfig(control=None)
    with pytest.raises(InputError, match="another world"):
        drive(FLAT, STRAIGHT, scene=build_scene(World(np.zeros((40, 40))), visuals=False))
    with pytest.raises(InputError, match="outside the drivable map"):
        drive(FLAT, [[4.0, 15.0], [40.0, 15.0]])
    with pytest.raises(InputError, match="path_xy"):
        drive(FLAT, [[4.0, 15.0]])
    with pytest.raises(InputError, match="stuck_time"):
        DriveConfig(stuck_time=0.0)
    with pytest.raises(InputError, match=r"paths\[1\]"):
        drive_batch(FLAT, [STRAIGHT, [[1.0, 1.0], [np.nan, 2.0]]])


# --- batches ---------------------------------------------------------------------------------

SHORT = [np.array([[3.0, y], [12.0, y + 1.0]]) for y in (5.0, 10.0, 15.0)]


def test_rollouts_are_deterministic_in_and_across_processes():
    serial = [drive(FLAT, p) for p in SHORT]
    again = drive(FLAT, SHORT[0])
    for k in TRACE_KEYS:
        np.testing.assert_array_equal(again.trace[k], serial[0].trace[k])
    batch = drive_batch(FLAT, SHORT)  # the default process pool
    for a, b in zip(serial, batch, strict=True):
        assert a.to_json() == b.to_json()
        np.testing.assert_array_equal(a.trace["pos"], b.trace["pos"])


def _raises_on_second(world, path, config=None, seed=0, scene=None):
    if path[0, 1] == 10.0:
        raise RuntimeError("simulated worker failure")
    return _real_drive(world, path, config, seed, scene=scene)


def _dies_on_second(world, path, config=None, seed=0, scene=None):
    if path[0, 1] == 10.0:
        os._exit(3)
    return _real_drive(world, path, config, seed, scene=scene)


_real_drive = sim.rollout.drive


def test_a_failing_worker_becomes_an_error_verdict(monkeypatch):
    monkeypatch.setattr(sim.rollout, "drive", _raises_on_second)
    with ThreadPoolExecutor(2) as pool:
        results = drive_batch(FLAT, SHORT, executor=pool)
    assert [r.verdict for r in results] == ["reached", "error", "reached"]
    assert "simulated worker failure" in results[1].message
    assert results[1].trace["pos"].shape == (0, 3)


def test_a_dead_worker_process_does_not_kill_the_batch(monkeypatch):
    # Forked workers inherit the patched drive(), which kills the process for the second path.
    monkeypatch.setattr(sim.rollout, "drive", _dies_on_second)
    context = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(2, mp_context=context) as pool:
        results = drive_batch(FLAT, SHORT, executor=pool)
    assert [r.verdict for r in results] == ["reached", "error", "reached"]
    assert "BrokenProcessPool" in results[1].message


def test_simulate_cli_writes_the_run_folder(tmp_path):
    from learch.world.world import save_world
    from sim.cli import main

    save_world(FLAT, tmp_path / "w.npz")
    features = [
        {
            "type": "Feature",
            "properties": {},
            "geometry": {"type": "LineString", "coordinates": p.tolist()},
        }
        for p in (SHORT[0], STRAIGHT + np.array([0.0, 100.0]))
    ]
    (tmp_path / "p.geojson").write_text(
        json.dumps({"type": "FeatureCollection", "features": features[:1]})
    )
    out = tmp_path / "run"
    assert (
        main(
            [
                "simulate",
                "--world",
                str(tmp_path / "w.npz"),
                "--path",
                str(tmp_path / "p.geojson"),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    record = json.loads((out / "rollouts" / "000.json").read_text())
    assert record["verdict"] == "reached" and record["path_index"] == 0
    assert {"time_s", "energy_j", "distance_m", "message"} <= set(record)
    summary = json.loads((out / "simulate.json").read_text())
    assert summary["verdicts"] == {"reached": 1}
    assert mujoco.MjModel.from_xml_path(str(out / "scene" / "scene.xml")).nu == 4
    # A path off the map is a one-line error (exit 2), and the finished run folder is kept.
    (tmp_path / "off.geojson").write_text(
        json.dumps({"type": "FeatureCollection", "features": features[1:]})
    )
    argv = ["simulate", "--world", str(tmp_path / "w.npz"), "--path", str(tmp_path / "off.geojson")]
    assert main([*argv, "--out", str(out), "--force"]) == 2
    assert json.loads((out / "rollouts" / "000.json").read_text()) == record
