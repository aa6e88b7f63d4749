"""``roughnav evaluate`` and ``roughnav plan`` on a tiny world with hand-made linear cost models."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import cv2
import numpy as np
import pytest

from learch.demonstrations.expert import generate_demos
from learch.demonstrations.tracks import Demo, load_geojson, save_geojson
from learch.grid import cells_to_xy, xy_to_cells
from learch.learning.costmodel import CostModel
from learch.learning.regressors import LinearRegressor
from learch.learning.train import FeatureMap, TrainConfig, train
from learch.terrain.features import Normalizer, n_features
from learch.terrain.truecost import true_cost
from learch.world.generate import generate_world
from learch.world.world import save_world
from sim.cli import main

H = 4.0


def _linear_model(space: str, weights, cell_size: float = H) -> CostModel:
    f = n_features(space)
    lin = LinearRegressor(f)
    lin.weight[:] = weights
    return CostModel(
        space, Normalizer((0.0,) * f, (1.0,) * f), "paper", 1.0, [1.0], [lin], cell_size
    )


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    root = tmp_path_factory.mktemp("eval")
    world = generate_world(5, size_m=64.0, kind="mixed")
    save_world(world, root / "w.npz")
    demos = generate_demos(world, 6, seed=0, cell_size=H, min_separation_m=30.0)
    save_geojson(demos, root / "d.geojson")
    _linear_model("hybrid", [1.0, 1.0, 1.0]).save(root / "hybrid")
    geo = n_features("geometric")
    _linear_model("geometric", np.linspace(-0.1, 0.1, geo)).save(root / "geometric")
    config = TrainConfig(features="hybrid", iterations=2, validation_fraction=0.34)
    train([FeatureMap.from_world(world, "hybrid", H)], demos, config).save(root / "trained")
    return root, world, demos


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _bad(capsys, *argv, words=()):
    code, _, err = _run(capsys, *argv)
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1, err
    for word in words:
        assert word.lower() in lines[0].lower(), lines[0]
    return lines[0]


def test_evaluate_writes_metrics_and_figures(setup, capsys):
    root, _, demos = setup
    out = root / "E"
    code, stdout, _ = _run(
        capsys,
        "evaluate",
        "--model", str(root / "hybrid"),
        "--model", str(root / "geometric"),
        "--model", str(root / "trained"),
        "--world", str(root / "w.npz"),
        "--demos", str(root / "d.geojson"),
        "--out", str(out),
        "--n-boot", "200",
    )  # fmt: skip
    assert code == 0 and "hybrid: precision" in stdout
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["format"] == "roughnav.evaluation" and metrics["n_demos"] == len(demos)
    assert set(metrics["learning"]) == {"hybrid", "geometric", "trained"}
    assert metrics["models"]["trained"]["iterations"] == 2
    summary = metrics["learning"]["hybrid"]
    assert summary["precision"]["n"] + metrics["no_path"]["hybrid"] == len(demos)
    lo, hi = summary["precision"]["ci95"]
    assert 0.0 <= lo <= summary["precision"]["median"] <= hi <= 1.0
    per = metrics["per_trajectory"]["geometric"]
    assert len(per["precision"]) == len(per["mismatch"]) == len(demos)
    assert metrics["models"]["geometric"]["feature_space"] == "geometric"
    assert {m["slope_scale"] for m in metrics["models"].values()} == {"robot"}
    expected = {
        "fig1_cost_maps.png",
        "fig2_cost_difference.png",
        "fig3_precision.png",
        "training_curves.png",  # only the trained model has a history
    }
    assert set(metrics["figures"]) == expected
    assert {p.name for p in out.iterdir()} == expected | {"metrics.json"}
    for name in expected:
        img = cv2.imread(str(out / name))
        assert img is not None and min(img.shape[:2]) > 200
    # Nothing but the run folder was left beside it.
    assert not [p for p in root.iterdir() if p.name.startswith(".E.")]


def test_evaluate_refuses_a_full_output_folder_and_keeps_it(setup, capsys):
    root, _, _ = setup
    out = root / "full"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    _bad(
        capsys,
        "evaluate", "--model", str(root / "hybrid"), "--world", str(root / "w.npz"),
        "--demos", str(root / "d.geojson"), "--out", str(out),
        words=("--force",),
    )  # fmt: skip
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


def test_evaluate_bad_inputs_leave_nothing(setup, capsys, tmp_path):
    root, _, demos = setup
    other = [Demo("another-world", d.xy) for d in demos[:2]]
    save_geojson(other, tmp_path / "other.geojson")
    base = ["evaluate", "--world", str(root / "w.npz"), "--out", str(tmp_path / "E")]
    _bad(
        capsys, *base, "--model", str(root / "hybrid"), "--demos", str(tmp_path / "other.geojson"),
        words=("another-world", "other.geojson"),
    )  # fmt: skip
    _bad(
        capsys, *base, "--model", str(root / "hybrid"), "--demos", str(root / "d.geojson"),
        "--features", "geometric",
        words=("hybrid", "geometric"),
    )  # fmt: skip
    # A model on 5 m cells cannot be laid on a 64 m world of 0.5 m samples.
    _linear_model("hybrid", [1.0, 1.0, 1.0], cell_size=5.0).save(tmp_path / "coarse")
    _bad(
        capsys, *base, "--model", str(tmp_path / "coarse"), "--demos", str(root / "d.geojson"),
        words=("cell_size",),
    )  # fmt: skip
    _bad(
        capsys, *base, "--model", str(tmp_path / "missing"), "--demos", str(root / "d.geojson"),
        words=("missing",),
    )  # fmt: skip
    assert {p.name for p in tmp_path.iterdir()} == {"other.geojson", "coarse"}


def test_plan_writes_a_path_between_the_cells_of_start_and_goal(setup, capsys):
    root, world, _ = setup
    out = root / "path.geojson"
    code, stdout, _ = _run(
        capsys,
        "plan", "--model", str(root / "hybrid"), "--world", str(root / "w.npz"),
        "--start", "2,62", "--goal", "62,62", "--out", str(out),
    )  # fmt: skip
    assert code == 0 and "wrote" in stdout
    (demo,) = load_geojson(out, world)
    assert demo.world_id == world.world_id
    cells = xy_to_cells(demo.xy, H, world.origin)
    assert cells[0].tolist() == [15, 0] and cells[-1].tolist() == [15, 15]
    assert np.abs(np.diff(cells, axis=0)).max() == 1
    # A second run does not overwrite the path without --force.
    before = out.read_bytes()
    _bad(
        capsys,
        "plan", "--model", str(root / "hybrid"), "--world", str(root / "w.npz"),
        "--start", "2,2", "--goal", "62,62", "--out", str(out),
        words=("--force",),
    )  # fmt: skip
    assert out.read_bytes() == before


def test_plan_bad_points(setup, capsys, tmp_path):
    root, world, _ = setup
    blocked = np.argwhere(~np.isfinite(true_cost(world, H)))[0]
    x, y = cells_to_xy(blocked, H, world.origin)
    base = ["plan", "--model", str(root / "hybrid"), "--world", str(root / "w.npz")]
    out = ["--out", str(tmp_path / "p.geojson")]
    _bad(capsys, *base, "--start=-5,3", "--goal", "30,30", *out, words=("--start", "outside"))
    _bad(capsys, *base, "--start", "2,2", "--goal", "30,64", *out, words=("--goal", "outside"))
    _bad(
        capsys, *base, "--start", "2,2", "--goal", f"{x},{y}", *out,
        words=("--goal", "impassable"),
    )  # fmt: skip
    _bad(capsys, *base, "--start", "2;2", "--goal", "30,30", *out, words=("--start",))
    _bad(
        capsys, *base, "--start", "2,2", "--goal", "30,30", "--features", "geometric5", *out,
        words=("geometric5",),
    )  # fmt: skip
    assert list(tmp_path.iterdir()) == []


def test_evaluate_smoke_as_a_subprocess(setup, tmp_path):
    root, _, _ = setup
    done = subprocess.run(
        [
            sys.executable, "-m", "sim.cli", "evaluate",
            "--model", str(root / "hybrid"), "--world", str(root / "w.npz"),
            "--demos", str(root / "d.geojson"), "--out", str(tmp_path / "E"), "--n-boot", "50",
        ],
        env={**os.environ, "MUJOCO_GL": "egl"},
        capture_output=True,
        text=True,
        timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    names = {p.name for p in (tmp_path / "E").iterdir()}
    # One hybrid model: no geometric counterpart, so no Fig. 2.
    assert names == {"metrics.json", "fig1_cost_maps.png", "fig3_precision.png"}
