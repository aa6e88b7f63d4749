"""The measurement tools run end to end on a few drives and write what their docs say."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from sim.outcomes import FAILURE_CLASSES, VERDICTS

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "MUJOCO_GL": "egl", "PYTHONPATH": str(ROOT)}


def _tool(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, *args], cwd=cwd, env=ENV, capture_output=True, text=True, timeout=600
    )


def test_the_probe_benchmark_scores_both_truths_on_the_same_drives(tmp_path):
    out = tmp_path / "probe.json"
    done = _tool(
        str(ROOT / "tools/bench/probe.py"),
        *("--cells", "4", "--offsets", "0", "0.1", "--out", str(out)),
        cwd=tmp_path,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(out.read_text())
    assert result["cells"] == len(result["probes"]) == 4
    assert {p["truth"] for p in result["probes"]} == {"passable", "impassable"}
    assert all(p["verdict"] in VERDICTS for p in result["probes"])
    # every cell driven at each offset, the first offset's verdict scored
    assert all(
        len(p["verdicts"]) == 2 and p["verdicts"][0] == p["verdict"] for p in result["probes"]
    )
    repeat = result["repeatability"]
    assert sum(r["cells"] for r in repeat.values()) == 4
    assert all(0.5 <= r["label_ceiling"] <= 1.0 for r in repeat.values())
    for truth in ("calibrated", "handset"):
        scored = result[truth]
        assert sum(s["cells"] for s in scored.values()) == 4
        for s in scored.values():
            assert 0 <= s["agree"] <= s["cells"]
    assert "passable crossed" in done.stdout


def test_expert_success_explains_every_failure(tmp_path):
    out = tmp_path / "expert.json"
    args = ["--seeds", "0", "--rollouts", "2", "--out", str(out)]
    done = _tool(str(ROOT / "tools/expert_success.py"), *args, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(out.read_text())
    seed = result["seeds"]["0"]
    assert seed["rollouts"] == 2 and sum(seed["verdicts"].values()) == 2
    assert len(seed["failures"]) == 2 - seed["reached"]
    assert all(f["class"] in FAILURE_CLASSES for f in seed["failures"])
    low, high = result["all"]["wilson95"]
    assert 0.0 <= low <= result["all"]["success_rate"] <= high <= 1.0


def test_the_realize_benchmark_checks_its_round_trip_and_writes_the_ratio(tmp_path):
    out = tmp_path / "realize.json"
    args = ["--samples", "256", "--peer-cells", "100", "--repeats", "1", "--out", str(out)]
    done = _tool("-m", "tools.bench.realize", *args, cwd=ROOT)
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(out.read_text())
    assert result["cells"] == [32, 32] and result["rubble_exact"] is True
    assert result["vegetation_max_error"] <= 0.05 and result["rocks"] > 0
    assert result["loop_over_realize"] == result["peer_extrapolated_s"] / result["realize_s"]
    assert "x the vectorised realize" in done.stdout


def test_the_scene_benchmark_builds_the_same_model_with_either_hull(tmp_path):
    out = tmp_path / "scene.json"
    args = ["--seeds", "1", "--size-m", "48", "--rounds", "1", "--out", str(out)]
    done = _tool(str(ROOT / "tools/bench/scene.py"), *args, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    (row,) = json.loads(out.read_text())["worlds"]
    assert row["rocks"] > 0 and row["models_equal"] is True
    assert row["hull_speedup"] > 0 and row["build_speedup"] > 0
    assert "the same compiled model" in done.stdout


def test_the_geotiff_import_benchmark_times_the_import_beside_its_peer(tmp_path):
    out = tmp_path / "geotiff.json"
    done = _tool(
        str(ROOT / "tools/bench/geotiff_import.py"),
        "--quick",
        "--repeats",
        "1",
        "--resolutions",
        "0.2,1",
        "--out",
        str(out),
        cwd=tmp_path,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(out.read_text())
    skipped, run = result["runs"]
    assert skipped == {"resolution_m": 0.2, "skipped": "over MAX_IMPORT_SAMPLES"}
    assert run["samples"] == [1000, 1000] and run["crs"] == "EPSG:32614"
    assert run["origin"] == [500000.0, 3999000.0] and run["median_abs_difference_m"] == 0.0
    assert run["import_over_reference"] > 0 and "import / reference" in done.stdout


def test_physics_agreement_drives_each_pair_under_both_settings(tmp_path):
    out = tmp_path / "agreement.json"
    args = ["--quick", "--pairs", "1", "--no-calibration", "--out", str(out)]
    done = _tool(str(ROOT / "tools/physics_agreement.py"), *args, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(out.read_text())
    assert result["demo"] == "quick" and result["pairs_per_planner"] == 1
    assert result["rollouts"] == sum(p["rollouts"] for p in result["per_planner"].values()) > 0
    assert sum(result["verdict_pairs"].values()) == result["rollouts"]
    assert result["agree"] + len(result["disagreements"]) == result["rollouts"]
    low, high = result["wilson95"]
    assert 0.0 <= low <= result["agreement"] <= high <= 1.0
    assert result["configs"]["reference"]["physics"]["wheel_contact"] == "cylinder"
    assert result["configs"]["fast"]["physics"]["wheel_contact"] == "sphere"
    assert "calibration" not in result and "verdicts agree" in done.stdout


def test_crossings_scores_the_same_planned_paths_under_each_truth(tmp_path, hostile_inputs):
    import shutil

    shutil.copytree(hostile_inputs.folder / "M", tmp_path / "R" / "models" / "hybrid")
    out = tmp_path / "crossings.json"
    args = ["--run", "R", "--models", "hybrid", "--truths", "calibrated", "calibrated-fine"]
    done = _tool(str(ROOT / "tools/crossings.py"), *args, "--out", str(out), cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    table = json.loads(out.read_text())["crossings"]["hybrid"]
    assert set(table) == {"calibrated", "calibrated-fine"}
    assert len({row["n"] for row in table.values()}) == 1  # the same paths under both
    for row in table.values():
        assert 0 <= row["count"] <= row["n"] and row["ci95"][0] <= row["share"] <= row["ci95"][1]
    # a folder that is not a demo run: one line, exit 2, nothing written
    missing = _tool(str(ROOT / "tools/crossings.py"), "--run", "nowhere", cwd=tmp_path)
    assert missing.returncode == 2 and missing.stderr.count("\n") == 1
    assert "no such model folder" in missing.stderr
