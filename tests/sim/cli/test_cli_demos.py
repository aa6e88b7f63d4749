import subprocess
import sys

import pytest

from learch.demonstrations.tracks import load_geojson
from learch.world.generate import generate_world
from learch.world.world import save_world
from sim.cli import main


@pytest.fixture(scope="module")
def worlds(tmp_path_factory):
    folder = tmp_path_factory.mktemp("worlds")
    paths = []
    for seed, kind in ((1, "mixed"), (2, "rubble")):
        path = folder / f"w{seed}.npz"
        save_world(generate_world(seed, size_m=96.0, kind=kind), path)
        paths.append(path)
    return paths


def _args(worlds, out, *extra):
    argv = ["demos", "generate", "--n", "5", "--seed", "3", "--min-separation", "40"]
    for w in worlds:
        argv += ["--world", str(w)]
    return [*argv, "--out", str(out), *extra]


def test_generate_subprocess_smoke(worlds, tmp_path):
    out = tmp_path / "demos.geojson"
    cmd = [sys.executable, "-m", "sim.cli", *_args(worlds, out, "--noise", "human")]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "wrote 5 demonstrations on 2 world(s)" in done.stdout
    demos = load_geojson(out)
    assert [d.world_id for d in demos] == ["mixed-1"] * 3 + ["rubble-2"] * 2


def test_same_seed_same_file(worlds, tmp_path, capsys):
    a, b = tmp_path / "a.geojson", tmp_path / "b.geojson"
    assert main(_args(worlds, a)) == 0
    assert main(_args(worlds, b)) == 0
    assert a.read_bytes() == b.read_bytes()
    c = tmp_path / "c.geojson"
    assert main([*_args(worlds, c)[:5], "4", *_args(worlds, c)[6:]]) == 0
    assert c.read_bytes() != a.read_bytes()


def test_bad_inputs_exit_2_and_write_nothing(worlds, tmp_path, capsys):
    out = tmp_path / "demos.geojson"
    assert main(_args([tmp_path / "missing.npz"], out)) == 2
    assert "missing.npz: file does not exist" in capsys.readouterr().err
    assert main(_args(worlds, out, "--min-separation", "900")) == 2
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1].split("\r")[-1]  # after the progress bar
    assert last.startswith("roughnav: error: world 'mixed-1'") and "900 m" in last
    assert "Traceback" not in err
    assert not out.exists()
    out.write_text("keep")
    assert main(_args(worlds, out)) == 2
    assert "pass --force" in capsys.readouterr().err
    assert out.read_text() == "keep"
    assert main(_args(worlds, out, "--force")) == 0
    assert len(load_geojson(out)) == 5
