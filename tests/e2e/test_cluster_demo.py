"""``roughnav demo --quick`` through a Dask and a Ray executor gives the local run's metrics.

Needs the ``cluster`` extra (``pip install 'roughnav[cluster]'``); skips, saying so, without
it. The Dask run goes to a running scheduler by its address (``dask://HOST:PORT``: a
``LocalCluster`` of two workers started here), the Ray run starts its own local Ray instance of
two CPUs (``ray-local:2``). Every section of ``metrics.json`` but ``timings`` and
``execution`` must be equal to the local run's.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

CLUSTER = "needs the cluster extra: pip install 'roughnav[cluster]'"
VARYING = ("timings", "execution")
"""Sections of metrics.json that depend on the run, not on its configuration."""


def _demo(out: Path, *extra: str) -> dict:
    done = subprocess.run(
        [sys.executable, "-m", "sim.cli", "demo", "--quick", "--out", str(out), *extra],
        env={**os.environ, "MUJOCO_GL": "egl"},
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads((out / "metrics.json").read_text())


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    return _demo(tmp_path_factory.mktemp("local") / "run")


@pytest.fixture(scope="module")
def dask_address():
    if importlib.util.find_spec("distributed") is None:
        pytest.skip(f"Dask is not installed: {CLUSTER}")
    from sim.executors import open_executor

    with open_executor("dask-local:2") as executor:
        yield executor.client.scheduler.address.removeprefix("tcp://")


def _same_but_execution(run: dict, local: dict, executor: str) -> None:
    assert run["execution"] == {
        "executor": executor,
        "rollouts_retried": 0,
        "feedback_drives_retried": 0,
    }
    assert local["execution"]["executor"] == "local"
    assert run.keys() == local.keys()
    for section in run:
        if section not in VARYING:
            assert run[section] == local[section], section


def test_demo_through_a_dask_scheduler_equals_the_local_run(tmp_path, dask_address, request):
    local_run = request.getfixturevalue("local_run")  # after the skip, if Dask is missing
    run = _demo(tmp_path / "run", "--executor", f"dask://{dask_address}")
    _same_but_execution(run, local_run, f"dask://{dask_address}")


def test_demo_through_a_local_ray_equals_the_local_run(tmp_path, request):
    if importlib.util.find_spec("ray") is None:
        pytest.skip(f"Ray is not installed: {CLUSTER}")
    local_run = request.getfixturevalue("local_run")
    run = _demo(tmp_path / "run", "--executor", "ray-local:2")
    _same_but_execution(run, local_run, "ray-local:2")


def test_a_bad_executor_is_a_one_line_error_before_any_work(tmp_path):
    command = [sys.executable, "-m", "sim.cli", "demo", "--quick", "--out", str(tmp_path / "r")]
    done = subprocess.run(
        [*command, "--executor", "spark://h:1"],
        env={**os.environ, "MUJOCO_GL": "egl"},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1].endswith("got 'spark://h:1'")
    assert len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "r").exists()
