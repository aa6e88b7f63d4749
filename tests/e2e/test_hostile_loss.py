"""Issue 21, data loss: no command overwrites its own input, an existing file without --force,
or a folder another run is writing.

Every case runs in a folder of its own copies of the inputs (``w.npz``, ``d.geojson``, the model
``tiny-model/``) plus some precious files that exist already, and must leave every byte of that
folder as it was.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time

import pytest
from hostile_helpers import ENV, args, assert_refused, assert_unchanged, snapshot

MODEL = "tiny-model"


@pytest.fixture
def precious(case):
    """The case folder, with files that already exist and that no command may overwrite."""
    root = case.root
    (root / "M").rename(root / MODEL)
    (root / "existing.npz").write_bytes(b"an existing file, not to be replaced\n")
    (root / "existing.png").write_bytes(b"\x89PNG\r\n\x1a\nnot really, but precious\n")
    (root / "existing.geojson").write_text('{"note": "precious"}\n')
    (root / "sub").mkdir()
    os.link(root / "w.npz", root / "hard.npz")
    # A run folder holding a copy of every input, as a user may keep them together.
    (root / "E-run").mkdir()
    shutil.copy2(root / "w.npz", root / "E-run" / "w.npz")
    shutil.copy2(root / "d.geojson", root / "E-run" / "d.geojson")
    shutil.copy2(root / "one.geojson", root / "E-run" / "one.geojson")
    shutil.copytree(root / MODEL, root / "E-run" / MODEL)
    # A demonstrations file that happens to be named like a model's config.
    (root / "train-out").mkdir()
    shutil.copy2(root / "d.geojson", root / "train-out" / "config.json")
    case.snap()
    return case


PLAN = f"plan --model {MODEL} --world w.npz --start=START --goal=GOAL"
DEMOS = "demos generate --world w.npz --n 2 --min-separation 20"
TRAIN = (
    "train --features hybrid --rule exponentiated --regressor mlp-lm --iterations 1 --world w.npz"
)
EVALUATE = "evaluate --n-boot 10"

# (command line; what the one line must name)
LOSS = [
    pytest.param(
        "world import w.npz --resolution 0.5 --out w.npz",
        "w.npz",
        id="world-import-out-is-its-input",
    ),
    pytest.param(
        "world import w.npz --resolution 0.5 --out sub/../w.npz",
        "w.npz",
        id="world-import-out-is-its-input-spelled-otherwise",
    ),
    pytest.param(
        "world import hard.npz --resolution 0.5 --out w.npz",
        "w.npz",
        id="world-import-out-is-a-hard-link-of-its-input",
    ),
    pytest.param(
        "world import w.npz --resolution 0.5 --out existing.npz",
        "existing.npz",
        id="world-import-over-an-existing-file",
    ),
    pytest.param(
        "world generate --seed 1 --size 16 --out existing.npz",
        "existing.npz",
        id="world-generate-over-an-existing-file",
    ),
    pytest.param(
        "world generate --seed 1 --size 16 --out w.npz",
        "w.npz",
        id="world-generate-over-an-existing-world",
    ),
    pytest.param("world show w.npz --out w.npz", "w.npz", id="world-show-out-is-its-input"),
    pytest.param(
        "world show w.npz --out existing.npz", "existing.npz", id="world-show-over-an-existing-npz"
    ),
    pytest.param(
        "world show w.npz --out existing.png", "existing.png", id="world-show-over-an-existing-png"
    ),
    pytest.param(f"{PLAN} --out w.npz --force", "w.npz", id="plan-force-out-is-its-world"),
    pytest.param(
        f"{PLAN} --out {MODEL}/config.json --force",
        "config.json",
        id="plan-force-out-is-its-model-config",
    ),
    pytest.param(
        f"{PLAN} --out existing.geojson", "existing.geojson", id="plan-over-an-existing-file"
    ),
    pytest.param(
        f"{DEMOS} --out w.npz --force", "w.npz", id="demos-generate-force-out-is-its-world"
    ),
    pytest.param(
        f"{DEMOS} --out existing.geojson",
        "existing.geojson",
        id="demos-generate-over-an-existing-file",
    ),
    pytest.param(
        f"{EVALUATE} --model {MODEL} --world w.npz --demos d.geojson --out {MODEL} --force",
        MODEL,
        id="evaluate-force-out-is-its-model",
    ),
    pytest.param(
        f"{EVALUATE} --model {MODEL} --world E-run/w.npz --demos d.geojson --out E-run --force",
        "E-run",
        id="evaluate-force-out-holds-its-world",
    ),
    pytest.param(
        f"{EVALUATE} --model E-run/{MODEL} --world w.npz --demos E-run/d.geojson --out E-run "
        "--force",
        "E-run",
        id="evaluate-force-out-holds-its-model-and-demos",
    ),
    pytest.param(
        "simulate --world E-run/w.npz --path E-run/one.geojson --out E-run --force --workers 1",
        "E-run",
        id="simulate-force-out-holds-its-world-and-paths",
    ),
    pytest.param(
        f"{TRAIN} --demos train-out/config.json --out train-out --force",
        "config.json",
        id="train-force-out-holds-its-demos",
    ),
    pytest.param(
        f"{TRAIN} --demos d.geojson --out d.geojson --force",
        "d.geojson",
        id="train-force-out-is-its-demos-file",
    ),
    pytest.param(
        f"{TRAIN} --demos d.geojson --out w.npz", "w.npz", id="train-out-is-its-world-file"
    ),
]


@pytest.mark.parametrize(("argv", "names"), LOSS)
def test_no_command_overwrites_an_input_or_an_existing_file(cli, precious, argv, names):
    argv = argv.replace("START", precious.inputs.start).replace("GOAL", precious.inputs.goal)
    result = cli(*args(argv), cwd=precious.root)
    assert_refused(result, names)
    precious.unchanged()


# -- two train runs into one folder ------------------------------------------------------------


def _wait_for(condition, proc: subprocess.Popen, timeout: float = 90.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert proc.poll() is None, "the first train run ended before the second could start"
        assert time.monotonic() < deadline, "the first train run never got going"
        time.sleep(0.002)


@pytest.mark.parametrize(
    ("flags", "when"),
    [
        pytest.param([], "created", id="second-run-into-the-folder-the-first-just-created"),
        pytest.param(["--force"], "checkpoint", id="second-run-with-force"),
        pytest.param(["--resume"], "checkpoint", id="second-run-with-resume"),
    ],
)
def test_second_train_into_a_folder_in_use_is_refused(cli, case, flags, when):
    root = case.root
    out = root / "shared-model"
    # Both runs have the same settings, so that a --resume of the first run's checkpoint would
    # be accepted but for the lock.
    train = [*args(TRAIN.replace("--iterations 1", "--iterations 3")), "--demos", "d.geojson"]
    train += ["--out", out.name]
    first = subprocess.Popen(
        [sys.executable, "-m", "sim.cli", *train],
        cwd=root,
        env=ENV,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        checkpoint = out / "checkpoint.safetensors"
        if when == "created":
            _wait_for(lambda: out.is_dir(), first)
        else:
            _wait_for(checkpoint.is_file, first)
        os.kill(first.pid, signal.SIGSTOP)  # the first run holds the folder, mid-training
        if when == "created":
            assert not any(out.iterdir()), "missed the moment the first run created its folder"
        before = snapshot(out)
        second = cli(*train, *flags, cwd=root)
        assert_refused(second, out.name)
        assert_unchanged(before, out)
    finally:
        os.kill(first.pid, signal.SIGCONT)
        try:
            _, stderr = first.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            first.kill()
            _, stderr = first.communicate()
    assert first.returncode == 0, stderr[-3000:]
    from learch.learning.costmodel import CostModel

    CostModel.load(out)
