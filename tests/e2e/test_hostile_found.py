"""Issue 21, also found: CSV tracks, paths read from a run folder, lossy heightmaps, NaN models."""

from __future__ import annotations

import hashlib
import json
import os

import pytest
from hostile_helpers import args, assert_refused, assert_succeeded, deep_json, write_jpeg

# -- every command that reads demonstrations reads CSV tracks too ------------------------------

CSV_COMMANDS = [
    pytest.param(
        "train --world w.npz --demos track.csv --features hybrid --rule exponentiated "
        "--regressor mlp-lm --iterations 2 --out T",
        "T",
        id="train",
    ),
    pytest.param(
        "evaluate --model M --world w.npz --demos track.csv --out E --n-boot 10 --truth handset",
        "E",
        id="evaluate",
    ),
    pytest.param("simulate --world w.npz --path track.csv --out S --workers 1", "S", id="simulate"),
]


@pytest.mark.parametrize(("argv", "out"), CSV_COMMANDS)
def test_commands_read_a_csv_track(cli, case, argv, out):
    result = cli(*args(argv), cwd=case.root)
    assert_succeeded(result)
    assert (case.root / out).is_dir()


@pytest.mark.parametrize(
    ("text", "row"),
    [
        pytest.param("x,y\n10,10\n12,12,12\n", "row 3", id="three-values"),
        pytest.param("x,y\n10,10\nten,12\n", "row 3", id="a-word"),
        pytest.param("10;10\n12;12\n", "row 1", id="semicolons"),
    ],
)
def test_a_malformed_csv_track_names_its_row(cli, case, text, row):
    (case.root / "bad.csv").write_text(text)
    case.snap()
    result = cli(
        "train", "--world", "w.npz", "--demos", "bad.csv", "--features", "hybrid", "--rule",
        "exponentiated", "--out", "T", cwd=case.root,
    )  # fmt: skip
    assert_refused(result, "bad.csv", row)
    case.unchanged()


# -- review: paths read from a run folder resolve inside it ------------------------------------


def _metrics(**fields):
    def make(run):
        (run / "metrics.json").write_text(json.dumps({"learning": {}, "traversal": {}, **fields}))

    return make


def _recording_link(run):
    _metrics()(run)
    os.symlink("/etc/passwd", run / "run.rrd")


def _recording_link_to_a_sibling(run):
    _metrics()(run)
    (run.parent / "elsewhere.rrd").write_bytes(b"not this run's")
    os.symlink("../elsewhere.rrd", run / "run.rrd")


def _deep_metrics(run):
    (run / "metrics.json").write_text(deep_json())


REVIEW = [
    pytest.param(_metrics(recording="../../../../etc/passwd"), "recording", id="recording-up-out"),
    pytest.param(_metrics(recording="/etc/passwd"), "recording", id="recording-absolute"),
    pytest.param(
        _metrics(recording="sub/../../run-b/run.rrd"), "recording", id="recording-into-a-sibling"
    ),
    pytest.param(_recording_link, "run.rrd", id="run-rrd-links-outside"),
    pytest.param(_recording_link_to_a_sibling, "run.rrd", id="run-rrd-links-to-a-sibling"),
    pytest.param(_metrics(recording=5), "recording", id="recording-is-a-number"),
    pytest.param(_metrics(recording=["run.rrd"]), "recording", id="recording-is-a-list"),
    pytest.param(_metrics(learning=[1, 2]), "learning", id="learning-is-a-list"),
    pytest.param(_metrics(traversal="none"), "traversal", id="traversal-is-a-string"),
    pytest.param(_deep_metrics, "metrics.json", id="metrics-deeply-nested"),
]


@pytest.mark.parametrize(("make", "field"), REVIEW)
def test_review_refuses_what_a_run_folder_must_not_hold(cli, case, make, field):
    run = case.root / "run-a"
    run.mkdir()
    (case.root / "run-b").mkdir()
    (case.root / "run-b" / "run.rrd").write_bytes(b"another run's recording")
    make(run)
    case.snap()
    result = cli("review", "--no-viewer", "run-a", cwd=case.root)
    assert_refused(result, ("run-a", "metrics.json"), field)
    case.unchanged()


# -- lossy heightmaps ---------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["photo.png", "photo.tif", "photo.tiff"])
def test_a_jpeg_under_a_lossless_name_is_refused_as_a_heightmap(cli, case, name):
    write_jpeg(case.root / name)
    case.snap()
    result = cli("world", "import", name, "--resolution", "0.5", "--out", "o.npz", cwd=case.root)
    assert_refused(result, name, ("jpeg", "lossy"))
    case.unchanged()


# -- a model that gives NaN costs is a bad model -----------------------------------------------


def _nan_etas(case):
    path = case.root / "nan-model" / "config.json"
    config = json.loads(path.read_text())
    config["etas"] = [float("nan")] * len(config["etas"])
    path.write_text(json.dumps(config))


def _nan_weights(case):
    import torch
    from safetensors.torch import load, save

    folder = case.root / "nan-model"
    tensors = load((folder / "model.safetensors").read_bytes())
    blob = save({k: torch.full_like(v, float("nan")) for k, v in tensors.items()})
    (folder / "model.safetensors").write_bytes(blob)
    config = json.loads((folder / "config.json").read_text())
    config["weights_sha256"] = hashlib.sha256(blob).hexdigest()
    (folder / "config.json").write_text(json.dumps(config))


def _nan_normalizer(case):
    path = case.root / "nan-model" / "config.json"
    config = json.loads(path.read_text())
    config["normalizer"]["scale"] = [float("nan")] * len(config["normalizer"]["scale"])
    path.write_text(json.dumps(config))


NAN_MODELS = [
    pytest.param(_nan_etas, id="etas-nan"),
    pytest.param(_nan_weights, id="weights-nan"),
    pytest.param(_nan_normalizer, id="normalizer-scale-nan"),
]


@pytest.mark.parametrize("make", NAN_MODELS)
@pytest.mark.parametrize("command", ["plan", "evaluate"])
def test_a_model_of_nan_costs_is_reported_as_a_bad_model(cli, case, make, command):
    (case.root / "M").rename(case.root / "nan-model")
    make(case)
    case.snap()
    if command == "plan":
        argv = f"plan --model nan-model --world w.npz --start={case.inputs.start} "
        argv += f"--goal={case.inputs.goal} --out p.geojson"
    else:
        argv = "evaluate --model nan-model --world w.npz --demos one.geojson --out E --n-boot 10"
    result = cli(*args(argv), cwd=case.root)
    line = assert_refused(result, "nan-model")
    assert "impassable" not in line, line
    case.unchanged()
