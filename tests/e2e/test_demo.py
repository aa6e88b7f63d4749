"""``roughnav demo`` end to end on a reduced configuration: complete, readable, deterministic."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

TINY = [
    "--size-m", "64", "--train-worlds", "1", "--test-worlds", "1", "--train-demos", "8",
    "--test-demos", "4", "--iterations", "3", "--rollouts", "2", "--record-rollouts", "2",
    "--workers", "2",
]  # fmt: skip


def _demo(out: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sim.cli", "demo", "--out", str(out), *TINY, *extra],
        env={**os.environ, "MUJOCO_GL": "egl"},
        capture_output=True,
        text=True,
        timeout=600,
    )


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("demo")
    first, second = _demo(root / "a"), _demo(root / "b")
    assert first.returncode == 0, first.stderr[-3000:]
    assert second.returncode == 0, second.stderr[-3000:]
    return root, first


def test_demo_writes_a_complete_run_folder(runs):
    root, done = runs
    run = root / "a"
    for name in ("metrics.json", "report.md", "run.rrd", "fig1_cost_maps.png", "scene/scene.xml"):
        assert (run / name).is_file(), name
    for space in ("hybrid", "geometric"):
        assert (run / "models" / space / "model.safetensors").is_file()
    metrics = json.loads((run / "metrics.json").read_text())
    assert set(metrics["learning"]) == {"hybrid", "geometric", "shortest", "true-cost"}
    assert set(metrics["traversal"]) == {"expert", "hybrid", "geometric", "shortest"}
    for planner in metrics["traversal"].values():
        assert planner["n"] == 2
        assert sum(planner["verdicts"].values()) == 2
    assert "report.md" in done.stdout and "reached the goal" in done.stdout
    assert not [p for p in root.iterdir() if p.name.startswith(".")], "staging left behind"


def test_same_seed_gives_identical_metrics_apart_from_timings(runs):
    from sim.pipeline import STAGES

    root, _ = runs
    a, b = (json.loads((root / r / "metrics.json").read_text()) for r in ("a", "b"))
    for metrics in (a, b):
        assert list(metrics["timings"]) == sorted([*STAGES, "total"])
        for times in metrics["timings"].values():
            assert times["wall_s"] >= 0 and times["cpu_s"] >= 0 and times["children_cpu_s"] >= 0
    assert a["timings"]["drive"]["children_cpu_s"] > 0, "the rollout workers' CPU is counted"
    a.pop("timings"), b.pop("timings")
    assert a == b  # floats survive JSON exactly, so the files agree byte for byte but timings


def test_demo_learns_and_drives_on_sensed_features(runs, tmp_path):
    root, _ = runs
    done = _demo(tmp_path / "sensed", "--features-from", "sensed")
    assert done.returncode == 0, done.stderr[-3000:]
    sensed = json.loads((tmp_path / "sensed" / "metrics.json").read_text())
    annotated = json.loads((root / "a" / "metrics.json").read_text())
    assert sensed["config"]["features_from"] == "sensed"
    assert annotated["config"]["features_from"] == "annotated"
    # the same worlds, demonstrations and truth: the baselines agree, the models do not
    assert sensed["learning"]["true-cost"] == annotated["learning"]["true-cost"]
    assert sensed["rollouts"]["expert"] == annotated["rollouts"]["expert"]
    assert sensed["training"]["geometric"] != annotated["training"]["geometric"]
    for planner in sensed["traversal"].values():
        assert sum(planner["verdicts"].values()) == 2
    assert "sensed" in (tmp_path / "sensed" / "report.md").read_text()


def test_existing_run_folder_is_refused_without_force(runs):
    root, _ = runs
    before = (root / "a" / "metrics.json").read_bytes()
    again = _demo(root / "a")
    assert again.returncode == 2 and "--force" in again.stderr
    assert (root / "a" / "metrics.json").read_bytes() == before


def test_bad_settings_are_one_line_errors_before_any_work(tmp_path):
    for flags, word in (
        (["--train-demos", "0"], "train_demos"),
        (["--features", "hybrid,colour"], "features"),
        (["--kind", "moon"], "kind"),
        (["--features-from", "radar"], "features-from"),
        (["--features-from", "sensed", "--baselines", "shortest,hybrid-supervised"], "supervised"),
    ):
        done = _demo(tmp_path / "run", *flags)
        lines = [line for line in done.stderr.splitlines() if line.strip()]
        assert done.returncode == 2 and len(lines) == 1, done.stderr
        assert word in lines[0] and "Traceback" not in done.stderr
        assert not any(tmp_path.iterdir())


def test_demo_config_quick_is_smaller_and_validated():
    from learch.errors import InputError
    from sim.pipeline import DemoConfig

    full, quick = DemoConfig(), DemoConfig.quick()
    assert quick.train_demos < full.train_demos and quick.rollouts < full.rollouts
    assert DemoConfig.quick(seed=3).seed == 3
    with pytest.raises(InputError, match="rollouts"):
        DemoConfig(rollouts=-1)


def test_review_prints_the_demo_run_summary(runs):
    root, _ = runs
    done = subprocess.run(
        [sys.executable, "-m", "sim.cli", "review", str(root / "a"), "--no-viewer"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    metrics = json.loads((root / "a" / "metrics.json").read_text())
    assert "run.rrd" in done.stdout
    header = next(line for line in done.stdout.splitlines() if line.startswith("| cost function"))
    columns = [c.strip() for c in header.strip("|").split("|")]
    for planner, summary in metrics["traversal"].items():
        row = next(line for line in done.stdout.splitlines() if line.startswith(f"| {planner} |"))
        cells = dict(zip(columns, (c.strip() for c in row.strip("|").split("|")), strict=True))
        assert int(cells["n"]) == summary["n"]
        assert int(cells["reached"]) == summary["verdicts"]["reached"]
