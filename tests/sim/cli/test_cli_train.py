"""``roughnav train``: a tiny end-to-end run, resume, and one-line errors for bad inputs."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from learch.demonstrations.expert import generate_demos
from learch.demonstrations.tracks import Demo, save_geojson
from learch.learning.costmodel import CostModel
from learch.world.generate import generate_world
from learch.world.world import save_world
from sim.cli import main

H = 4.0


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    root = tmp_path_factory.mktemp("train")
    worlds = [generate_world(seed, size_m=64.0, kind="mixed") for seed in (1, 2)]
    demos = []
    for k, world in enumerate(worlds):
        save_world(world, root / f"w{k}.npz")
        demos += generate_demos(world, 5, seed=k, cell_size=H, min_separation_m=30.0)
    save_geojson(demos, root / "d.geojson")
    return root, worlds


def _args(root, out, *extra):
    return [
        "train", "--world", str(root / "w0.npz"), "--world", str(root / "w1.npz"),
        "--demos", str(root / "d.geojson"), "--features", "hybrid", "--rule", "exponentiated",
        "--out", str(out), "--regressor", "linear", *extra,
    ]  # fmt: skip


def _bad(capsys, argv, words):
    code = main(argv)
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip() and "it/s" not in line]
    assert code == 2 and len(lines) == 1, err
    for word in words:
        assert word in lines[0], lines[0]


def test_train_as_a_subprocess_writes_a_loadable_model(setup):
    root, worlds = setup
    out = root / "M"
    env = {**os.environ, "MUJOCO_GL": "egl"}
    cmd = [sys.executable, "-m", "sim.cli", *_args(root, out, "--iterations", "3")]
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "iterations" in done.stdout
    assert sorted(p.name for p in out.iterdir()) == [
        "checkpoint.safetensors", "config.json", "model.safetensors",
    ]  # fmt: skip
    model = CostModel.load(out, feature_space="hybrid")
    config = json.loads((out / "config.json").read_text())
    assert config["rule"] == "exponentiated" and config["training"]["iterations_run"] == 3
    cost = model.world_cost(worlds[0])
    assert cost.shape == (16, 16) and np.isfinite(cost).all() and (cost > 0).all()


def test_resume_continues_and_equals_an_uninterrupted_run(setup, capsys):
    root, _ = setup
    assert main(_args(root, root / "full", "--iterations", "4")) == 0
    assert main(_args(root, root / "part", "--iterations", "2")) == 0
    assert main(_args(root, root / "part", "--iterations", "4", "--resume")) == 0
    capsys.readouterr()
    full = json.loads((root / "full" / "config.json").read_text())
    part = json.loads((root / "part" / "config.json").read_text())
    assert full["weights_sha256"] == part["weights_sha256"]
    assert full["etas"] == part["etas"]


def test_the_slope_coding_is_an_option_the_model_keeps(setup, capsys):
    from learch.demonstrations.tracks import load_geojson
    from learch.learning.train import FeatureMap, TrainConfig, train

    root, worlds = setup
    out = root / "cell"
    assert main(_args(root, out, "--iterations", "2", "--slope-scale", "cell")) == 0
    model = CostModel.load(out)
    assert model.slope_scale == "cell" and model.training["config"]["slope_scale"] == "cell"
    # The same model as training on features of the cell coding.
    demos = load_geojson(root / "d.geojson", worlds)
    maps = [FeatureMap.from_world(w, "hybrid", H, slope_scale="cell") for w in worlds]
    again = train(maps, demos, TrainConfig.from_dict(model.training["config"]))
    again.save(root / "again")
    config = json.loads((out / "config.json").read_text())
    assert (
        config["weights_sha256"]
        == json.loads((root / "again" / "config.json").read_text())["weights_sha256"]
    )
    # A run cannot be resumed under the other coding, and an unknown coding is refused.
    resumed = _args(root, out, "--iterations", "3", "--resume", "--slope-scale", "robot")
    _bad(capsys, resumed, ["checkpoint", "other settings", "slope_scale"])
    _bad(capsys, _args(root, root / "plane", "--slope-scale", "plane"), ["--slope-scale", "cell"])
    assert not (root / "plane").exists()


def test_bad_inputs_are_one_line_errors(setup, capsys):
    root, _ = setup
    out = root / "busy"
    out.mkdir()
    (out / "x").write_text("")
    _bad(capsys, _args(root, out), ["not empty", "--resume", "--force"])
    stray = root / "stray.geojson"
    save_geojson([Demo("elsewhere", np.array([[2.0, 2.0], [30.0, 30.0]]))], stray)
    argv = _args(root, root / "new")
    argv[argv.index("--demos") + 1] = str(stray)
    _bad(capsys, argv, ["elsewhere", "not among the given worlds"])
    _bad(capsys, _args(root, root / "new2", "--hidden", "5,x"), ["--hidden"])
    _bad(capsys, _args(root, root / "new3", "--margin", "-1"), ["TrainConfig.margin"])
    assert not (root / "new").exists()


def test_maxent_writes_a_model_that_evaluate_loads(setup, tmp_path, capsys):
    root, worlds = setup
    out = root / "maxent"
    argv = _args(root, out, "--method", "maxent", "--maxent-steps", "4", "--maxent-batch", "3")
    env = {**os.environ, "MUJOCO_GL": "egl"}
    done = subprocess.run(
        [sys.executable, "-m", "sim.cli", *argv], capture_output=True, text=True, env=env,
        timeout=180,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "MaxEnt" in done.stdout and "4 steps" in done.stdout
    assert sorted(p.name for p in out.iterdir()) == ["config.json", "model.safetensors"]
    model = CostModel.load(out, feature_space="hybrid")
    config = json.loads((out / "config.json").read_text())
    assert config["training"]["method"] == "maxent" and config["training"]["iterations_run"] == 4
    assert config["training"]["config"]["maxent"]["batch"] == 3
    assert model.n_terms == 1 and np.isfinite(model.world_cost(worlds[0])).all()
    report = tmp_path / "E"
    argv = ["evaluate", "--model", str(out), "--world", str(root / "w0.npz"), "--world",
            str(root / "w1.npz"), "--demos", str(root / "d.geojson"), "--out", str(report),
            "--n-boot", "20"]  # fmt: skip
    assert main(argv) == 0
    metrics = json.loads((report / "metrics.json").read_text())
    (name,) = metrics["learning"]
    assert metrics["learning"][name]["nll"]["n"] == 10
    assert ", NLL " in capsys.readouterr().out
    # MaxEnt has no checkpoint to resume and takes no physics feedback
    _bad(capsys, [*_args(root, out, "--method", "maxent"), "--resume"], ["resume", "maxent"])
    _bad(capsys, _args(root, root / "fb", "--method", "maxent", "--feedback-every", "2"),
         ["feedback", "maxent"])  # fmt: skip
    _bad(capsys, _args(root, root / "m2", "--method", "bayes"), ["--method", "maxent"])
