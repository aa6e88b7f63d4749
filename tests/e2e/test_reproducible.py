"""The same seed gives the same numbers whatever the thread counts and the number of workers."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

from learch.numerics import PINNED_KERNELS

TINY = [
    "--size-m", "64", "--train-worlds", "1", "--test-worlds", "1", "--train-demos", "8",
    "--test-demos", "4", "--iterations", "3", "--rollouts", "2", "--record-rollouts", "0",
]  # fmt: skip

THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")

VARYING = ("timings",)
"""Top-level sections of metrics.json that may differ between runs of one configuration."""


def _demo(out: Path, workers: int, threads: int) -> dict:
    env = {**os.environ, "MUJOCO_GL": "egl", **dict.fromkeys(THREAD_VARIABLES, str(threads))}
    command = [sys.executable, "-m", "sim.cli", "demo", "--out", str(out), *TINY]
    done = subprocess.run(
        [*command, "--workers", str(workers)],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["config"].pop("workers") == workers
    return {k: v for k, v in metrics.items() if k not in VARYING}


def test_one_worker_one_thread_equals_two_workers_two_threads(tmp_path):
    one = _demo(tmp_path / "one", workers=1, threads=1)
    two = _demo(tmp_path / "two", workers=2, threads=2)
    assert one.keys() == two.keys()
    for section in one:
        assert one[section] == two[section], section


@pytest.mark.skipif(
    platform.machine().lower() not in ("x86_64", "amd64"), reason="kernels are pinned on x86-64"
)
def test_the_cli_pins_the_numeric_kernels_before_numpy_loads():
    code = (
        "import os, sys; import sim; "
        "print(int('numpy' in sys.modules)); "
        "print(';'.join(f'{k}={os.environ[k]}' for k in sorted("
        + repr(sorted(PINNED_KERNELS))
        + ")))"
    )
    env = {k: v for k, v in os.environ.items() if k not in PINNED_KERNELS}
    env["ATEN_CPU_CAPABILITY"] = "default"  # a user's own choice is kept
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    loaded, pins = done.stdout.splitlines()
    assert loaded == "0"
    expected = {**PINNED_KERNELS, "ATEN_CPU_CAPABILITY": "default"}
    assert pins == ";".join(f"{k}={expected[k]}" for k in sorted(expected))
