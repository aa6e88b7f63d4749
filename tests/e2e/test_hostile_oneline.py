"""Issue 21, one line, really: no warning, library message or multi-line text before the error.

NumPy ``RuntimeWarning``s, libpng and libtiff messages, OpenCV ``[ WARN ]`` lines and exception
texts that span lines all break the one-line promise; the CLI must fold them into its one line.
"""

from __future__ import annotations

import hashlib
import json
import struct
import zlib

import numpy as np
import pytest
from hostile_helpers import args, assert_refused, read_npz, write_npz, write_png

PLAN = ["plan", "--model", "M", "--world", "w.npz", "--out", "p.geojson"]


@pytest.mark.parametrize(
    ("start", "goal", "option"),
    [
        pytest.param("nan,nan", None, "--start", id="start-nan-nan"),
        pytest.param("inf,inf", None, "--start", id="start-inf-inf"),
        pytest.param("-inf,5", None, "--start", id="start-minus-inf"),
        pytest.param(None, "nan,0", "--goal", id="goal-nan"),
        pytest.param("1e308,1e308", None, "--start", id="start-1e308"),
        pytest.param("-1e300,-1e300", None, "--start", id="start-minus-1e300"),
        pytest.param("1e19,1e19", None, "--start", id="start-beyond-int64-cells"),
    ],
)
def test_plan_with_a_non_finite_or_absurd_point_is_one_line(cli, case, start, goal, option):
    start = start or case.inputs.start
    goal = goal or case.inputs.goal
    case.snap()
    result = cli(*PLAN, f"--start={start}", f"--goal={goal}", cwd=case.root)
    assert_refused(result, option)
    case.unchanged()


def _checkerboard(arrays):
    elevation = np.full(arrays["elevation"].shape, 1e300)
    elevation[::2, ::2] = -1e300
    return elevation


def _plateau(arrays):
    return arrays["elevation"] + 1e300


WORLD_COMMANDS = [
    pytest.param("world show high.npz --out v.png", id="world-show"),
    pytest.param(
        "demos generate --world high.npz --n 2 --min-separation 20 --out x.geojson",
        id="demos-generate",
    ),
    pytest.param(
        "plan --model M --world high.npz --start=START --goal=GOAL --out p.geojson", id="plan"
    ),
    pytest.param("simulate --world high.npz --path one.geojson --out S --workers 1", id="simulate"),
]


@pytest.mark.parametrize("command", WORLD_COMMANDS)
@pytest.mark.parametrize(
    "elevation",
    [
        pytest.param(_checkerboard, id="elevation-plus-minus-1e300"),
        pytest.param(_plateau, id="elevation-1e300-plateau"),
    ],
)
def test_world_with_an_absurd_elevation_is_refused_in_one_line(cli, case, command, elevation):
    arrays, meta = read_npz(case.root / "w.npz")
    arrays["elevation"] = elevation(arrays)
    write_npz(case.root / "high.npz", arrays, meta)
    command = command.replace("START", case.inputs.start).replace("GOAL", case.inputs.goal)
    case.snap()
    result = cli(*args(command), cwd=case.root)
    assert_refused(result, "high.npz", "elevation")
    case.unchanged()


def _truncated_png(path):
    write_png(path, 64, 64, value=7)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _bad_crc_png(path):
    write_png(path, 64, 64, value=7)
    data = bytearray(path.read_bytes())
    ihdr_crc = 8 + 4 + 4 + 13  # signature, length, type, IHDR data
    data[ihdr_crc] ^= 0xFF
    path.write_bytes(bytes(data))


def _zero_size_png(path):
    write_png(path, 0, 0)


def _zero_width_png(path):
    write_png(path, 0, 16)


def _garbage_tiff(path):
    path.write_bytes(b"II*\x00" + b"\xff" * 200)


def _png_of_garbage_pixels(path):
    header = struct.pack(">IIBBBBB", 64, 64, 8, 0, 0, 0, 0)

    def chunk(kind, data):
        crc = struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
        return struct.pack(">I", len(data)) + kind + data + crc

    blob = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", b"not zlib data")
    path.write_bytes(blob + chunk(b"IEND", b""))


IMAGES = [
    pytest.param(_zero_size_png, "map.png", id="png-of-0x0-pixels"),
    pytest.param(_zero_width_png, "map.png", id="png-of-0x16-pixels"),
    pytest.param(_truncated_png, "map.png", id="png-cut-in-half"),
    pytest.param(_bad_crc_png, "map.png", id="png-with-a-bad-header-crc"),
    pytest.param(_png_of_garbage_pixels, "map.png", id="png-whose-pixels-are-not-zlib"),
    pytest.param(_garbage_tiff, "map.tif", id="tiff-of-garbage"),
]


@pytest.mark.parametrize(("make", "name"), IMAGES)
def test_broken_image_is_one_line(cli, case, make, name):
    make(case.root / name)
    case.snap()
    result = cli("world", "import", name, "--resolution", "0.5", "--out", "o.npz", cwd=case.root)
    assert_refused(result, name)
    case.unchanged()


def _mismatched_hidden_layer(case):
    path = case.root / "bad-model" / "config.json"
    config = json.loads(path.read_text())
    config["regressors"][0]["mlp"]["hidden"] = [7]
    path.write_text(json.dumps(config))


def _truncated_weights(case):
    weights = case.root / "bad-model" / "model.safetensors"
    blob = weights.read_bytes()[:100]
    weights.write_bytes(blob)
    path = case.root / "bad-model" / "config.json"
    config = json.loads(path.read_text())
    config["weights_sha256"] = hashlib.sha256(blob).hexdigest()
    path.write_text(json.dumps(config))


def _config_with_a_multiline_string(case):
    path = case.root / "bad-model" / "config.json"
    config = json.loads(path.read_text())
    config["feature_space"] = "hybrid\nsecond line\nthird line"
    path.write_text(json.dumps(config))


@pytest.mark.parametrize(
    "make",
    [
        pytest.param(_mismatched_hidden_layer, id="hidden-layer-unlike-the-weights"),
        pytest.param(_truncated_weights, id="weights-cut-with-a-matching-digest"),
        pytest.param(_config_with_a_multiline_string, id="feature-space-spanning-lines"),
    ],
)
def test_malformed_model_is_one_line(cli, case, make):
    (case.root / "M").rename(case.root / "bad-model")
    make(case)
    case.snap()
    result = cli(
        "plan", "--model", "bad-model", "--world", "w.npz", f"--start={case.inputs.start}",
        f"--goal={case.inputs.goal}", "--out", "p.geojson", cwd=case.root,
    )  # fmt: skip
    assert_refused(result, "bad-model")
    case.unchanged()
