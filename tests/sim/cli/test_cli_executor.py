"""``--executor`` on ``simulate`` and ``train``: the same rollouts on a cluster, one-line errors."""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest

from learch.world.world import World, save_world
from sim.cli import main

N = 60  # 30 m at 0.5 m
PATHS = [[[3.0, y], [12.0, y + 1.0]] for y in (5.0, 10.0, 15.0)]


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    root = tmp_path_factory.mktemp("executor")
    save_world(World(np.zeros((N, N)), world_id="flat"), root / "w.npz")
    features = [
        {"type": "Feature", "properties": {}, "geometry": {"type": "LineString", "coordinates": p}}
        for p in PATHS
    ]
    (root / "p.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": features}))
    return root


def _simulate(root, out, *extra) -> list:
    args = ["simulate", "--world", str(root / "w.npz"), "--path", str(root / "p.geojson")]
    assert main([*args, "--out", str(out), *extra]) == 0
    summary = json.loads((out / "simulate.json").read_text())
    records = [json.loads((out / name).read_text()) for name in summary["rollouts"]]
    traces = [np.load(out / name.replace(".json", "_trace.npz")) for name in summary["rollouts"]]
    return [summary, records, [t["pos"] for t in traces]]


def _one_line_error(capsys, argv, words) -> None:
    code = main(argv)
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1, lines
    for word in words:
        assert word in lines[0], lines[0]


@pytest.mark.skipif(
    importlib.util.find_spec("distributed") is None,
    reason="Dask is not installed: needs the cluster extra: pip install 'roughnav[cluster]'",
)
def test_simulate_on_dask_writes_the_local_run_s_rollouts(inputs):
    local = _simulate(inputs, inputs / "local")
    dask = _simulate(inputs, inputs / "dask", "--executor", "dask-local:2")
    assert local[0]["executor"] == "local" and dask[0]["executor"] == "dask-local:2"
    assert local[0]["rollouts_retried"] == dask[0]["rollouts_retried"] == 0
    assert local[1] == dask[1]
    for a, b in zip(local[2], dask[2], strict=True):
        np.testing.assert_array_equal(a, b)


def test_simulate_refuses_workers_with_a_cluster(capsys, inputs):
    argv = ["simulate", "--world", str(inputs / "w.npz"), "--path", str(inputs / "p.geojson")]
    argv += ["--out", str(inputs / "never"), "--executor", "ray-local:2", "--workers", "2"]
    _one_line_error(capsys, argv, ["--workers", "ray-local:2"])
    assert not (inputs / "never").exists()


def test_a_bad_spec_is_a_one_line_error(capsys, inputs):
    argv = ["simulate", "--world", str(inputs / "w.npz"), "--path", str(inputs / "p.geojson")]
    argv += ["--out", str(inputs / "never"), "--executor", "ray-local:0"]
    _one_line_error(capsys, argv, ["--executor", "N in [1, 1024], got 0"])
    assert not (inputs / "never").exists()


def test_train_wants_feedback_for_a_cluster(capsys, inputs, tmp_path):
    argv = ["train", "--world", str(inputs / "w.npz"), "--demos", str(inputs / "p.geojson")]
    argv += ["--features", "hybrid", "--rule", "exponentiated", "--out", str(tmp_path / "M")]
    _one_line_error(capsys, [*argv, "--executor", "dask-local:2"], ["--feedback-every"])
    assert not (tmp_path / "M").exists()


def test_reproduce_paper_wants_feedback_for_a_cluster(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    tool = Path(__file__).resolve().parents[3] / "tools" / "reproduce_paper.py"
    argv = [sys.executable, str(tool), "--quick", "--out", str(tmp_path / "r")]
    done = subprocess.run(
        [*argv, "--executor", "ray-local:2"], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 2
    assert "give --physics too" in done.stderr.splitlines()[-1]
    assert not (tmp_path / "r").exists()
