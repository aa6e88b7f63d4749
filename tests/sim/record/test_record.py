"""Tests of sim.record.recording: files verified by the rerun CLI and read back with rerun's chunk
reader."""

import shutil
import subprocess
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from hypothesis import given, settings
from hypothesis import strategies as st

from learch.errors import InputError
from learch.world.world import World
from sim.record._arrays import IMPASSABLE_COLOR, cost_to_rgb, lift_path, planner_colors
from sim.record.recording import RecordConfig, record_run

CELL = 4.0


@dataclass(frozen=True)
class FakeRollout:
    """The contract of sim.rollout.Rollout, built by hand."""

    verdict: str
    time_s: float
    distance_m: float
    energy_j: float
    message: str
    trace: dict


def make_rollout(verdict="reached", duration=6.0, hz=20.0, start=(6.0, 6.0), seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration + 1e-9, 1.0 / hz)
    n = len(t)
    yaw = 0.3 * np.sin(t)
    pos = np.column_stack([start[0] + t, start[1] + 0.5 * t, np.full(n, 1.2)])
    quat = np.column_stack([np.cos(yaw / 2), np.zeros(n), np.zeros(n), np.sin(yaw / 2)])
    trace = {
        "t": t,
        "pos": pos,
        "quat_wxyz": quat,
        "speed": np.full(n, 1.1),
        "tilt": np.full(n, 0.1),
        "wheel_torque": rng.normal(0.0, 3.0, (n, 4)),
        "energy": 4.0 * t,
        "distance": 1.1 * t,
    }
    return FakeRollout(verdict, float(t[-1]), 1.1 * t[-1], 4.0 * t[-1], "why it ended", trace)


def make_world(side_m=40.0, resolution=0.5):
    n = int(side_m / resolution)
    yy, xx = np.mgrid[0:n, 0:n] * resolution
    elevation = 2.0 * np.sin(xx / 7.0) + 0.05 * yy
    return World(
        elevation=elevation,
        resolution=resolution,
        rock_xy=[[10.0, 10.0], [20.0, 30.0]],
        rock_radius=[0.5, 0.8],
        rock_height=[0.4, 0.9],
        rock_seed=[1, 2],
        plant_xy=[[30.0, 8.0]],
        plant_radius=[2.0],
        plant_height=[3.0],
        plant_density=[0.6],
        world_id="test",
    )


def make_costs(world):
    rows, cols = int(world.size_m[1] / CELL), int(world.size_m[0] / CELL)
    hybrid = np.ones((rows, cols))
    hybrid[-1, :] = 50.0  # the northern row is expensive
    hybrid[0, 0] = np.inf
    return {"hybrid": hybrid, "true": np.linspace(1.0, 3.0, rows * cols).reshape(rows, cols)}


DEMO = np.array([[5.0, 5.0], [20.0, 12.0], [35.0, 35.0]])


def rerun_cli() -> list[str]:
    found = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    return [found]


def read_back(path) -> dict[str, pa.Table]:
    """Every entity's rows, one arrow table per entity, from rerun's own chunk reader."""
    batches: dict[str, list[pa.RecordBatch]] = {}
    for chunk in rr.chunk.RrdReader(path).stream():
        batches.setdefault(chunk.entity_path, []).append(chunk.to_record_batch())
    return {
        k: pa.concat_tables(
            [pa.Table.from_batches([b]).drop_columns(["rerun.controls.RowId"]) for b in v],
            promote_options="permissive",
        )
        for k, v in batches.items()
    }


def column(table: pa.Table, name: str) -> np.ndarray:
    """One component column as a float array, (rows, instances, ...), rows without it left out."""
    rows = [np.array(row) for row in table.column(name).to_pylist() if row is not None]
    return np.array(rows, dtype=np.float64)


def seconds(table: pa.Table) -> np.ndarray:
    """The ``sim_time`` of the timed rows, seconds."""
    times = table.column("sim_time").cast(pa.int64())
    return times.filter(pa.compute.is_valid(times)).to_numpy() / 1e9


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    world = make_world()
    rollouts = {
        "hybrid": [make_rollout("reached"), make_rollout("stuck", duration=3.0, seed=1)],
        "true": [make_rollout("reached", start=(8.0, 4.0))],
    }
    paths = {"demo": [DEMO], "planned/hybrid": [DEMO + 1.0], "planned/true": [DEMO - 1.0]}
    path = tmp_path_factory.mktemp("rec") / "run.rrd"
    out = record_run(
        path, world, cost_maps=make_costs(world), cell_size=CELL, paths=paths, rollouts=rollouts
    )
    return out, world, rollouts, read_back(out)


def test_recording_passes_rerun_verify(recorded):
    path = recorded[0]
    done = subprocess.run([*rerun_cli(), "rrd", "verify", str(path)], capture_output=True)
    assert done.returncode == 0, done.stderr.decode()
    assert rr.chunk.RrdReader(path).blueprints(), "the default blueprint travels with the file"


EXPECTED_ENTITIES = {
    "/world",
    "/world/terrain",
    "/world/rocks",
    "/world/vegetation",
    "/world/cost_layers/hybrid",
    "/world/cost_layers/true",
    "/maps/hybrid/image",
    "/maps/true/image",
    "/maps/aerial/image",
    "/legends/hybrid",
    "/world/paths/demo",
    "/world/paths/planned/hybrid",
    "/world/paths/planned/true",
    "/maps/hybrid/paths/demo",
    "/world/rollouts/hybrid/0",
    "/world/rollouts/hybrid/0/body",
    "/world/rollouts/hybrid/1",
    "/world/rollouts/true/0",
    "/world/driven/hybrid/1",
    "/scalars/speed/hybrid/0",
    "/scalars/tilt_deg/true/0",
    "/scalars/wheel_torque/hybrid/1",
    "/scalars/energy/hybrid/0",
    "/logs/hybrid/1",
}


def test_entity_paths_read_back_with_rerun_stats_and_chunk_reader(recorded):
    path = recorded[0]
    stats = subprocess.run([*rerun_cli(), "rrd", "stats", str(path)], capture_output=True)
    assert stats.returncode == 0
    text = stats.stdout.decode()
    section = text.split("Num chunks per entity")[1].split("Num chunks per index")[0]
    from_cli = {line.split(":")[0].strip() for line in section.splitlines() if ":" in line}
    assert from_cli >= EXPECTED_ENTITIES
    schema_paths = set(rr.chunk.RrdReader(path).store().schema().entity_paths())
    assert schema_paths >= EXPECTED_ENTITIES


def test_world_is_z_up(recorded):
    table = recorded[3]["/world"]
    name = next(c for c in table.column_names if c.startswith("ViewCoordinates:"))
    z_up = [d.value for d in rr.ViewCoordinates.RIGHT_HAND_Z_UP.coordinates]  # right, forward, up
    assert table.column(name).to_pylist()[0] == [z_up]


def test_robot_pose_is_the_trace_with_xyzw_quaternions(recorded):
    _, _, rollouts, data = recorded
    trace = rollouts["hybrid"][0].trace
    table = data["/world/rollouts/hybrid/0"]
    np.testing.assert_allclose(seconds(table), trace["t"], atol=1e-9)
    np.testing.assert_allclose(
        column(table, "Transform3D:translation")[:, 0], trace["pos"], rtol=1e-6
    )
    quat = column(table, "Transform3D:quaternion")[:, 0]
    np.testing.assert_allclose(quat, trace["quat_wxyz"][:, [1, 2, 3, 0]], atol=1e-7)
    body = data["/world/rollouts/hybrid/0/body"]
    np.testing.assert_allclose(column(body, "Boxes3D:half_sizes")[0, 0], [0.495, 0.335, 0.2])


def test_scalars_hold_speed_tilt_in_degrees_torque_and_energy(recorded):
    _, _, rollouts, data = recorded
    trace = rollouts["true"][0].trace
    tilt = data["/scalars/tilt_deg/true/0"]
    np.testing.assert_allclose(column(tilt, "Scalars:scalars")[:, 0], np.degrees(trace["tilt"]))
    torque = column(data["/scalars/wheel_torque/true/0"], "Scalars:scalars")
    np.testing.assert_allclose(torque, trace["wheel_torque"])
    energy = data["/scalars/energy/true/0"]
    np.testing.assert_allclose(column(energy, "Scalars:scalars")[:, 0], trace["energy"])


def test_verdict_is_logged_when_it_is_decided(recorded):
    _, _, rollouts, data = recorded
    stuck = rollouts["hybrid"][1]
    log = data["/logs/hybrid/1"]
    assert seconds(log).tolist() == [stuck.time_s]
    text = log.column("TextLog:text").to_pylist()[0][0]
    assert "stuck" in text and stuck.message in text
    assert log.column("TextLog:level").to_pylist()[0] == ["WARN"]
    marker = data["/world/rollouts/hybrid/1/verdict"]
    assert seconds(marker).tolist() == [stuck.time_s]
    assert marker.column("Points3D:labels").to_pylist()[0] == ["stuck"]


def test_driven_trace_grows_to_the_whole_path(recorded):
    _, _, rollouts, data = recorded
    trace = rollouts["hybrid"][1].trace
    table = data["/world/driven/hybrid/1"]
    timed = table.filter(pa.compute.is_valid(table.column("sim_time")))
    strips = timed.column("LineStrips3D:strips").to_pylist()
    lengths = [len(s[0]) for s in strips]
    assert lengths == list(range(1, len(strips) + 1))
    np.testing.assert_allclose(strips[-1][0][-1], trace["pos"][-1], rtol=1e-6)
    np.testing.assert_allclose(strips[-1][0][0], trace["pos"][0], rtol=1e-6)


def test_paths_are_lifted_to_the_terrain_and_share_their_planner_colour(recorded):
    _, world, _, data = recorded
    cfg = RecordConfig()
    demo = data["/world/paths/demo"]
    points = np.array(demo.column("LineStrips3D:strips").to_pylist()[0][0])
    np.testing.assert_allclose(
        points[:, 2], world.height_at(points[:, :2]) + cfg.path_lift_m, atol=1e-4
    )
    planned = data["/world/paths/planned/hybrid"].column("LineStrips3D:colors").to_pylist()[0]
    driven = data["/world/driven/hybrid/0"].column("LineStrips3D:colors").to_pylist()
    plot = data["/scalars/speed/hybrid/0"].column("SeriesLines:colors").to_pylist()
    demo_color = demo.column("LineStrips3D:colors").to_pylist()[0]
    assert [c for c in driven if c] == [planned] and [c for c in plot if c] == [planned]
    assert planned != demo_color
    other = data["/world/paths/planned/true"].column("LineStrips3D:colors").to_pylist()[0]
    assert other != planned


def image_pixels(table: pa.Table, name: str) -> np.ndarray:
    fmt = table.column(f"{name}:format").to_pylist()[0][0]
    buffer = np.array(table.column(f"{name}:buffer").to_pylist()[0][0], dtype=np.uint8)
    return buffer.reshape(fmt["height"], fmt["width"], -1)


def test_cost_image_is_north_up_with_impassable_colour(recorded):
    _, world, _, data = recorded
    costs = make_costs(world)["hybrid"]
    img = image_pixels(data["/maps/hybrid/image"], "Image")
    assert img.shape[:2] == costs.shape
    expensive = (np.array(matplotlib.colormaps["viridis"](1.0)[:3]) * 255).round()
    np.testing.assert_array_equal(img[0, 3], expensive)  # the northern row is at the top
    np.testing.assert_array_equal(img[-1, 0], IMPASSABLE_COLOR)  # south-west cell
    legend = image_pixels(data["/legends/hybrid"], "Image")
    assert legend.shape[2] == 4 and legend.shape[1] > 200


def test_cost_layer_drapes_the_terrain(recorded):
    _, world, _, data = recorded
    terrain = column(data["/world/terrain"], "Mesh3D:vertex_positions")[0]
    layer = column(data["/world/cost_layers/hybrid"], "Mesh3D:vertex_positions")[0]
    np.testing.assert_allclose(layer[:, :2], terrain[:, :2])
    np.testing.assert_allclose(layer[:, 2] - terrain[:, 2], RecordConfig().cost_lift_m, atol=1e-5)
    np.testing.assert_allclose(terrain[:, 2], world.height_at(terrain[:, :2]), atol=1e-5)
    colors = data["/world/cost_layers/hybrid"].column("Mesh3D:vertex_colors").to_pylist()[0]
    sw = int(np.argmin(terrain[:, 0] + terrain[:, 1]))  # in the impassable south-west cell
    assert colors[sw] == int.from_bytes(bytes([*IMPASSABLE_COLOR, 255]), "big")


def test_terrain_is_decimated_and_poses_thinned(tmp_path):
    world = make_world(side_m=60.0, resolution=0.25)  # 240 x 240 samples
    config = RecordConfig(max_terrain_side=50, pose_rate_hz=4.0)
    rollout = make_rollout(duration=2.5, hz=8.0)  # samples every 0.125 s
    path = record_run(tmp_path / "r.rrd", world, rollouts={"a": [rollout]}, config=config)
    data = read_back(path)
    vertices = column(data["/world/terrain"], "Mesh3D:vertex_positions")[0]
    assert len(vertices) == 50 * 50
    assert vertices[:, 0].min() == pytest.approx(0.125) and vertices[:, 0].max() == pytest.approx(
        59.875
    )
    kept = seconds(data["/world/rollouts/a/0"])
    np.testing.assert_allclose(kept, np.arange(0.0, 2.51, 0.25))


def test_size_grows_linearly_with_rollout_time(tmp_path):
    world = make_world(side_m=20.0)
    sizes = []
    for duration in (0.0, 40.0, 80.0):
        rollouts = {"a": [make_rollout(duration=duration, hz=200.0)]} if duration else {}
        path = record_run(tmp_path / f"{duration}.rrd", world, rollouts=rollouts)
        sizes.append(path.stat().st_size)
    per_40s, per_80s = sizes[1] - sizes[0], sizes[2] - sizes[0]
    assert per_80s < 2.2 * per_40s  # linear: the growing trace is capped by trail_keyframes
    # ten 300 s rollouts stay well under the 50 MB budget (docs/recording.md has the 200 m case)
    assert 10 * 300 * per_80s / 80 < 40e6


def test_recordings_are_reentrant(tmp_path):
    world = make_world(side_m=20.0)
    errors = []

    def write(name):
        try:
            costs = {name: np.ones((5, 5))}
            record_run(tmp_path / f"{name}.rrd", world, cost_maps=costs, cell_size=CELL)
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=write, args=(n,)) for n in ("alpha", "beta")]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors
    for name, other in (("alpha", "beta"), ("beta", "alpha")):
        paths = set(read_back(tmp_path / f"{name}.rrd"))
        assert f"/maps/{name}/image" in paths and f"/maps/{other}/image" not in paths


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"paths": {"demo": [np.zeros((3, 3))]}}, r"paths\['demo'\]\[0\]"),
        ({"cost_maps": {"hybrid": np.ones((5, 5))}}, "cell_size"),
        ({"cost_maps": {"hybrid": np.ones((3, 5))}, "cell_size": CELL}, r"cost_maps\['hybrid'\]"),
        (
            {"rollouts": {"a": [make_rollout().__class__("reached", 1, 1, 1, "", {"t": [0]})]}},
            r"rollouts\['a'\]\[0\].trace lacks",
        ),
        ({"aerial": np.zeros((4, 4), np.uint8)}, "aerial"),
        ({"paths": {"a b": [DEMO], "a_b": [DEMO]}}, r"paths: the names \['a b', 'a_b'\]"),
    ],
)
def test_bad_inputs_name_the_field_and_write_nothing(tmp_path, kwargs, match):
    with pytest.raises(InputError, match=match):
        record_run(tmp_path / "bad.rrd", make_world(side_m=20.0), **kwargs)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("max_terrain_side", 1),
        ("trail_keyframes", 2.5),
        ("path_lift_m", -0.1),
        ("pose_rate_hz", 0.0),
        ("cost_colormap", "no-such-map"),
    ],
)
def test_record_config_validates_its_fields(field, value):
    with pytest.raises(InputError, match=field):
        RecordConfig(**{field: value})


def test_missing_folder_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        record_run(tmp_path / "nowhere" / "run.rrd", make_world(side_m=20.0))


def test_cost_colours_linear_and_log():
    rgb, scale = cost_to_rgb(np.array([[1.0, 2.0], [3.0, -1.0]]))
    cmap = matplotlib.colormaps["viridis"]
    assert scale == {"lo": 1.0, "hi": 3.0, "log": False, "colormap": "viridis"}
    np.testing.assert_array_equal(rgb[0, 0], (np.array(cmap(0.0)[:3]) * 255).round())
    np.testing.assert_array_equal(rgb[0, 1], (np.array(cmap(0.5)[:3]) * 255).round())
    np.testing.assert_array_equal(rgb[1, 1], IMPASSABLE_COLOR)
    rgb, scale = cost_to_rgb(np.array([[1.0, 10.0, 100.0]]))
    assert scale["log"]
    np.testing.assert_array_equal(rgb[0, 1], (np.array(cmap(0.5)[:3]) * 255).round())


def test_planner_colours_are_stable_and_distinct():
    a = planner_colors(["true", "hybrid", "geometric", "demo"])
    b = planner_colors(["geometric", "hybrid", "true"])
    assert a["hybrid"] == b["hybrid"] and a["true"] == b["true"]
    assert len(set(a.values())) == 4


@settings(max_examples=30, deadline=None)
@given(
    st.lists(st.tuples(st.floats(0.5, 39.5), st.floats(0.5, 39.5)), min_size=1, max_size=6),
    st.floats(0.2, 3.0),
)
def test_lift_path_keeps_vertices_and_follows_the_ground(points, step):
    world = make_world()
    xy = np.array(points)
    lifted = lift_path(world, xy, 0.3, step).astype(np.float64)
    for p in xy:  # every original vertex survives
        assert np.min(np.linalg.norm(lifted[:, :2] - p, axis=1)) < 1e-4
    np.testing.assert_allclose(lifted[:, 2], world.height_at(lifted[:, :2]) + 0.3, atol=1e-4)
    if len(lifted) > 1:
        assert np.linalg.norm(np.diff(lifted[:, :2], axis=0), axis=1).max() <= step + 1e-4


def test_recording_a_real_rollout_keeps_its_verdict_and_trace(tmp_path):
    """What recording costs against the drive is measured in ``tools/bench/record.py``."""
    from learch.world.generate import generate_world
    from sim.rollout import drive

    world = generate_world(seed=1, size_m=40, kind="flat")
    path_xy = np.array([[5.0, 5.0], [20.0, 12.0], [34.0, 30.0]])
    rollout = drive(world, path_xy, seed=0)
    before = {key: np.array(v, copy=True) for key, v in rollout.trace.items()}
    out = record_run(tmp_path / "run.rrd", world, rollouts={"flat": [rollout]})
    for key, value in before.items():
        np.testing.assert_array_equal(rollout.trace[key], value)
    assert rollout.verdict == "reached"
    again = drive(world, path_xy, seed=0)
    assert again.verdict == rollout.verdict and again.time_s == rollout.time_s
    marker = read_back(out)["/world/rollouts/flat/0/verdict"]
    assert marker.column("Points3D:labels").to_pylist()[0] == [rollout.verdict]
    assert seconds(marker).tolist() == [pytest.approx(rollout.time_s)]


def test_rollout_without_samples_logs_only_its_verdict(tmp_path):
    trace = {k: np.zeros((0, 3 if k == "pos" else 4)) for k in ("pos", "quat_wxyz", "wheel_torque")}
    trace.update({k: np.zeros(0) for k in ("t", "speed", "tilt", "energy", "distance")})
    failed = FakeRollout("error", 0.0, 0.0, 0.0, "scene did not compile", trace)
    data = read_back(record_run(tmp_path / "e.rrd", make_world(20.0), rollouts={"a": [failed]}))
    assert "/world/rollouts/a/0" not in data and "/world/driven/a/0" not in data
    log = data["/logs/a/0"]
    assert log.column("TextLog:level").to_pylist()[0] == ["ERROR"]
    assert "scene did not compile" in log.column("TextLog:text").to_pylist()[0][0]
