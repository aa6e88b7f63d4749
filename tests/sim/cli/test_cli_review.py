"""Smoke runs of ``roughnav review`` as a subprocess, with and without a display."""

import os
import subprocess
import sys
from dataclasses import dataclass

import numpy as np
import pytest

from learch.fileio import write_json
from learch.world.world import World
from sim.cli import main
from sim.record.recording import record_run
from sim.report import summarize_rollouts


@dataclass(frozen=True)
class Run:
    verdict: str
    time_s: float
    energy_j: float


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("run")
    world = World(elevation=np.zeros((20, 20)), resolution=0.5)
    record_run(folder / "run.rrd", world, paths={"demo": [np.array([[1.0, 1.0], [9.0, 9.0]])]})
    runs = [Run("reached", 41.25, 1234.0), Run("reached", 45.0, 1500.0), Run("stuck", 9.0, 80.0)]
    metrics = {
        "config": {"seed": 3},
        "learning": {
            "hybrid": {"precision": {"median": 0.8125, "ci95": [0.75, 0.875], "mean": 0.81, "n": 8}}
        },
        "traversal": summarize_rollouts({"hybrid": runs}, seed=0),
        "figures": {},
        "recording": "run.rrd",
    }
    write_json(folder / "metrics.json", metrics)
    return folder


@pytest.fixture
def fake_viewer(tmp_path):
    """A stand-in ``rerun`` executable that writes its arguments to a file."""
    log = tmp_path / "viewer_args.txt"
    exe = tmp_path / "bin" / "rerun"
    exe.parent.mkdir()
    exe.write_text(f'#!/bin/sh\necho "$@" > "{log}"\n')
    exe.chmod(0o755)
    return exe.parent, log


def review(args, display=None, path_prefix=None):
    """``roughnav review`` as a subprocess: the smoke run of the installed entry point."""
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    if display:
        env["DISPLAY"] = display
    if path_prefix:
        env["PATH"] = f"{path_prefix}{os.pathsep}{env.get('PATH', '')}"
    return subprocess.run(
        [sys.executable, "-m", "sim.cli", "review", *map(str, args)],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )


@pytest.fixture
def review_here(monkeypatch, capsys):
    """``roughnav review`` in this process (fast): returns (exit status, stdout, stderr)."""

    def call(args, display=None, path_prefix=None):
        monkeypatch.delenv("DISPLAY", raising=False)
        monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
        if display:
            monkeypatch.setenv("DISPLAY", display)
        if path_prefix:
            monkeypatch.setenv("PATH", f"{path_prefix}{os.pathsep}{os.environ.get('PATH', '')}")
        status = main(["review", *map(str, args)])
        out = capsys.readouterr()
        return status, out.out, out.err

    return call


def test_headless_prints_how_to_open_and_the_summary(run_dir, fake_viewer):
    bin_dir, log = fake_viewer
    done = review([run_dir], path_prefix=bin_dir)
    assert done.returncode == 0, done.stderr
    assert f"rerun {run_dir / 'run.rrd'}" in done.stdout
    assert "| precision | 0.812 [0.750, 0.875] |" in done.stdout
    assert "| hybrid | 3 | 66.7 % [20.8 %, 93.9 %] | 2 | 1 |" in done.stdout  # Wilson 95 %
    assert "43.125 [" in done.stdout  # median time of the two rollouts that reached
    assert not log.exists()


def test_display_opens_the_viewer_on_the_recording(run_dir, fake_viewer, review_here):
    bin_dir, log = fake_viewer
    status, _, err = review_here([run_dir], display=":0", path_prefix=bin_dir)
    assert status == 0, err
    assert log.read_text().split() == [str(run_dir / "run.rrd")]


def test_no_viewer_flag_prints_even_with_a_display(run_dir, fake_viewer, review_here):
    bin_dir, log = fake_viewer
    status, out, _ = review_here([run_dir, "--no-viewer"], display=":0", path_prefix=bin_dir)
    assert status == 0 and "| precision |" in out
    assert not log.exists()


def test_recording_without_metrics(tmp_path, review_here):
    (tmp_path / "run.rrd").write_bytes(b"")
    status, out, _ = review_here([tmp_path])
    assert status == 0
    assert f"rerun {tmp_path / 'run.rrd'}" in out and "no metrics.json" in out


@pytest.mark.parametrize("make", ["missing", "empty"])
def test_not_a_run_folder_is_one_line_and_exit_2(tmp_path, make, review_here):
    folder = tmp_path / "run"
    if make == "empty":
        folder.mkdir()
    status, _, err = review_here([folder])
    assert status == 2
    assert err.count("\n") == 1 and str(folder) in err
    assert "Traceback" not in err
