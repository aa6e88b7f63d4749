"""Issue 21, tracebacks instead of one line: finite numbers that overflow, negative seeds, and
resource bombs.

Options are checked before any work starts, and so are the sizes derived from them (samples,
cells, draws): a finite but absurd value is refused in one line that names the option. What
would not fit in memory is refused before it is allocated, with the limit in the message: the
bomb cases run with their address space capped at 2 GiB beyond their start, and must not grow
by more than :data:`MAX_GROWTH_MB`.
"""

from __future__ import annotations

import io
import json
import zipfile

import numpy as np
import pytest
from hostile_helpers import GIB, args, assert_names_a_limit, assert_refused, read_npz, write_png

TINY_DEMO = (
    "--size-m 48 --train-worlds 1 --test-worlds 1 --train-demos 3 --test-demos 2 --iterations 1 "
    "--features hybrid --rollouts 1 --record-rollouts 0 --workers 1"
)
TRAIN = (
    "train --world w.npz --demos d.geojson --features hybrid --rule exponentiated "
    "--regressor linear --iterations 1 --out T"
)
EVALUATE = "evaluate --model M --world w.npz --demos one.geojson --out E"
DEMOS = "demos generate --world w.npz"
SIMULATE = "simulate --world w.npz --path one.geojson --out S"

SIZE = ("--size", "size")
RESOLUTION = ("--resolution", "resolution")
CELL = ("--cell-size", "cell_size", "cell size")

OVERFLOW = [
    pytest.param(
        "world generate --seed 1 --size 1e308 --resolution 1e-10 --out g.npz",
        SIZE + RESOLUTION,
        id="world-generate-size-1e308-resolution-1e-10",
    ),
    pytest.param(
        "world generate --seed 1 --size 1e308 --out g.npz", SIZE, id="world-generate-size-1e308"
    ),
    pytest.param(
        "world generate --seed 1 --size 48 --resolution 1e-320 --out g.npz",
        RESOLUTION,
        id="world-generate-resolution-1e-320",
    ),
    pytest.param(
        "world show w.npz --cell-size 1e308 --out v.png", CELL, id="world-show-cell-size-1e308"
    ),
    pytest.param(
        "world import w.npz --pixel-size 1e308 --out o.npz",
        ("--pixel-size", "pixel_size", "pixel size"),
        id="world-import-pixel-size-1e308",
    ),
    pytest.param(
        "world import w.npz --resolution 1e-320 --out o.npz",
        RESOLUTION,
        id="world-import-resolution-1e-320",
    ),
    pytest.param(
        "world import w.npz --crop-to 1e308 --out o.npz",
        ("--crop-to", "crop_to"),
        id="world-import-crop-to-1e308",
    ),
    pytest.param(
        f"{DEMOS} --n 2 --min-separation 20 --cell-size 1e308 --out x.geojson",
        CELL,
        id="demos-generate-cell-size-1e308",
    ),
    pytest.param(
        f"{DEMOS} --n 2 --min-separation 1e308 --out x.geojson",
        ("--min-separation", "min_separation"),
        id="demos-generate-min-separation-1e308",
    ),
    pytest.param(f"{TRAIN} --cell-size 1e308", CELL, id="train-cell-size-1e308"),
    pytest.param(
        f"demo {TINY_DEMO} --size-m 1e308 --out run", ("--size-m", "size_m"), id="demo-size-m-1e308"
    ),
    pytest.param(f"demo {TINY_DEMO} --cell-size 1e308 --out run", CELL, id="demo-cell-size-1e308"),
]


@pytest.mark.parametrize(("argv", "option"), OVERFLOW)
def test_overflowing_finite_number_is_one_line(cli, case, argv, option):
    case.snap()
    result = cli(*args(argv), cwd=case.root)
    assert_refused(result, option)
    case.unchanged()


SEED = ("--seed", "seed")
SEEDS = [
    pytest.param("world generate --size 16 --out g.npz", id="world-generate"),
    pytest.param(f"{DEMOS} --n 2 --min-separation 20 --out x.geojson", id="demos-generate"),
    pytest.param(TRAIN, id="train"),
    pytest.param(EVALUATE, id="evaluate"),
    pytest.param(SIMULATE, id="simulate"),
    pytest.param(f"demo {TINY_DEMO} --out run", id="demo"),
]


@pytest.mark.parametrize("argv", SEEDS)
@pytest.mark.parametrize("seed", ["-1", "-9223372036854775809"], ids=["minus-1", "below-int64"])
def test_negative_seed_is_one_line_before_any_work(cli, case, argv, seed):
    case.snap()
    result = cli(*args(argv), f"--seed={seed}", cwd=case.root)
    assert_refused(result, SEED)
    case.unchanged()


# -- resource bombs ----------------------------------------------------------------------------

MAX_GROWTH_MB = 400
"""How much memory a refused bomb may take beyond what the command starts with, MiB."""


@pytest.fixture(scope="session")
def png_bomb(tmp_path_factory):
    """A PNG of about 400 KB that declares 20000 x 20000 8-bit pixels (400 MB, 3.2 GB as float)."""
    return write_png(tmp_path_factory.mktemp("bomb") / "bomb.png", 20000, 20000)


def _copy_bomb(png_bomb):
    def make(case):
        (case.root / "bomb.png").write_bytes(png_bomb.read_bytes())

    return make


def _npy_declaring(shape):
    """An ``.npy`` header declaring ``shape`` float64, followed by a few bytes of data only."""
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": shape}
    )
    return header.getvalue() + b"\x00" * 64


def _huge_elevation(case):
    _, meta = read_npz(case.root / "w.npz")
    with zipfile.ZipFile(case.root / "huge.npz", "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("elevation.npy", _npy_declaring((100_000, 100_000)))
        archive.writestr("__meta__.npy", _npy_bytes(json.dumps(meta).encode()))


def _npy_bytes(raw: bytes) -> bytes:
    out = io.BytesIO()
    np.save(out, np.frombuffer(raw, dtype=np.uint8))
    return out.getvalue()


def _model_config(**changes):
    def make(case):
        (case.root / "M").rename(case.root / "bad-model")
        path = case.root / "bad-model" / "config.json"
        config = json.loads(path.read_text())
        for dotted, value in changes.items():
            target = config
            keys = dotted.split(".")
            for key in keys[:-1]:
                target = target[int(key)] if key.isdigit() else target[key]
            target[keys[-1]] = value
        path.write_text(json.dumps(config))

    return make


def _nothing(case):
    pass


PLAN = "plan --model bad-model --world w.npz --out p.geojson --start=START --goal=GOAL"

BOMBS = [
    pytest.param(
        "png",
        "world import bomb.png --out o.npz",
        ("bomb.png",),
        (20000, 0.5),
        id="png-declaring-20000x20000-pixels",
    ),
    pytest.param(
        _nothing,
        f"{DEMOS} --n 1000000000 --min-separation 20 --out x.geojson",
        ("--n",),
        (1e9, 20),
        id="demos-generate-n-1e9",
    ),
    pytest.param(
        _nothing,
        f"{EVALUATE} --n-boot 1000000000",
        (("--n-boot", "n_boot"),),
        (1e9,),
        id="evaluate-n-boot-1e9",
    ),
    pytest.param(
        _nothing,
        f"demo {TINY_DEMO} --train-demos 1000000000 --out run",
        (("--train-demos", "train_demos"),),
        (1e9,),
        id="demo-train-demos-1e9",
    ),
    pytest.param(
        _nothing,
        "world show w.npz --cell-size 0.001 --out v.png",
        (CELL,),
        (0.001,),
        id="world-show-cell-size-1mm",
    ),
    pytest.param(
        _huge_elevation,
        "world show huge.npz --out v.png",
        ("huge.npz",),
        (100_000,),
        id="world-npz-declaring-an-80-GB-elevation",
    ),
    pytest.param(
        _model_config(**{"regressors.0.mlp.hidden": [10**12]}),
        PLAN,
        ("bad-model",),
        (10**12,),
        id="model-config-with-a-hidden-layer-of-1e12-units",
    ),
]


@pytest.mark.parametrize(("make", "argv", "names", "given"), BOMBS)
def test_resource_bomb_is_refused_with_its_limit_before_allocating(
    cli, case, png_bomb, make, argv, names, given
):
    (_copy_bomb(png_bomb) if make == "png" else make)(case)
    argv = argv.replace("START", case.inputs.start).replace("GOAL", case.inputs.goal)
    case.snap()
    result = cli(*args(argv), cwd=case.root, address_space=2 * GIB, timeout=120)
    line = assert_refused(result, *names)
    assert_names_a_limit(line, *given)
    assert result.grown_mb < MAX_GROWTH_MB, (
        f"took {result.grown_mb:.0f} MiB before refusing: {line}"
    )
    case.unchanged()
