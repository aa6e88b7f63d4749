"""Tests of sim.report: traversal summaries, and report.md parsed back against metrics.json."""

import json
import re
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from learch.errors import InputError
from learch.evaluation.metrics import METRICS, summarize
from learch.fileio import write_json
from sim.report import (
    VERDICTS,
    format_number,
    render_report,
    summarize_rollouts,
    write_report,
)

SECTIONS = [
    "Configuration",
    "Learning metrics",
    "Traversal verdicts by cost function",
    "Failures explained",
    "Figures",
    "Recording",
    "Stage timings",
    "Environment",
]
NUMBER = re.compile(r"^-?\d+\.\d{3}$|^-?\d{4,}$")
SUMMARY = re.compile(r"^(\S+) \[(\S+), (\S+)\]$")


@dataclass(frozen=True)
class Run:
    verdict: str
    time_s: float
    energy_j: float


def rollouts():
    rng = np.random.default_rng(3)
    verdicts = ["reached"] * 7 + ["stuck", "flipped", "timeout"]
    hybrid = [Run(v, float(rng.uniform(40, 90)), float(rng.uniform(800, 3000))) for v in verdicts]
    true = [
        Run("reached", float(rng.uniform(30, 60)), float(rng.uniform(500, 1500))) for _ in range(5)
    ]
    return {"hybrid": hybrid, "true": true}


def make_metrics():
    rng = np.random.default_rng(7)
    learning = {}
    for model in ("hybrid", "geometric"):
        learning[model] = {
            m: summarize(rng.uniform(0.1, 1.0, 12) * (30 if m == "mismatch" else 1), seed=1)
            for m in METRICS
        }
    return {
        "config": {"world": {"size_m": 200, "kind": "mixed"}, "train": {"epochs": 12}, "seed": 0},
        "learning": learning,
        "traversal": summarize_rollouts(rollouts()),
        "figures": {"cost maps": "figures/cost_maps.png", "training": "figures/missing.png"},
        "recording": "run.rrd",
    }


def sections(text):
    parts = re.split(r"^## (.+)$", text, flags=re.M)
    return {parts[i]: parts[i + 1] for i in range(1, len(parts), 2)}, parts[1::2]


def table(body):
    rows = [line for line in body.splitlines() if line.startswith("|")]
    cells = [[c.strip() for c in r.strip("|").split("|")] for r in rows]
    return cells[0], cells[2:]


def number(cell, value, places=3):
    """The cell shows ``value`` with the documented precision."""
    if value is None:
        assert cell == "n/a"
        return
    assert NUMBER.match(cell), cell
    tolerance = 0.5 if abs(value) >= 1000 else 0.5 * 10**-places
    assert abs(float(cell) - value) <= tolerance + 1e-12, (cell, value)


def summary(cell, s):
    match = SUMMARY.match(cell)
    assert match, cell
    number(match.group(1), s["median"])
    number(match.group(2), s["ci95"][0])
    number(match.group(3), s["ci95"][1])


@pytest.fixture
def run_dir(tmp_path):
    (tmp_path / "figures").mkdir()
    for name in ("cost_maps.png", "extra.png"):
        (tmp_path / "figures" / name).write_bytes(b"\x89PNG\r\n\x1a\n")
    (tmp_path / "run.rrd").write_bytes(b"0" * 2_500_000)
    metrics = make_metrics()
    write_json(tmp_path / "metrics.json", metrics)
    return tmp_path


def test_report_holds_every_section_in_order(run_dir):
    path = write_report(run_dir, json.loads((run_dir / "metrics.json").read_text()))
    assert path == run_dir / "report.md"
    _, order = sections(path.read_text())
    assert order == SECTIONS


def test_learning_numbers_equal_metrics_json(run_dir):
    metrics = json.loads((run_dir / "metrics.json").read_text())
    by_name, _ = sections(write_report(run_dir, metrics).read_text())
    header, rows = table(by_name["Learning metrics"])
    assert header == ["metric", *metrics["learning"]]
    assert sorted(header[1:]) == ["geometric", "hybrid"]
    titles = [r[0] for r in rows]
    assert titles[0] == "n (trajectories)" and len(rows) == 1 + len(METRICS)
    assert "precision within one cell" in titles and "modified Hausdorff (m)" in titles
    for j, model in enumerate(header[1:], start=1):
        assert rows[0][j] == "12"
        for metric, row in zip(METRICS, rows[1:], strict=True):
            summary(row[j], metrics["learning"][model][metric])


def test_learning_table_counts_paths_through_impassable_cells(run_dir):
    metrics = json.loads((run_dir / "metrics.json").read_text())
    metrics["impassable_paths"] = {
        "hybrid": {"count": 3, "n": 12, "share": 0.25, "ci95": [0.089, 0.532]},
        "geometric": {"count": 0, "n": 12, "share": 0.0, "ci95": [0.0, 0.2425]},
    }
    by_name, _ = sections(write_report(run_dir, metrics).read_text())
    header, rows = table(by_name["Learning metrics"])
    row = dict(zip(header, rows[-1], strict=True))
    assert row["metric"] == "paths through impassable cells"
    assert row["hybrid"] == "3/12 [8.9 %, 53.2 %]" and row["geometric"] == "0/12 [0.0 %, 24.2 %]"


def test_traversal_numbers_equal_metrics_json(run_dir):
    metrics = json.loads((run_dir / "metrics.json").read_text())
    by_name, _ = sections(write_report(run_dir, metrics).read_text())
    header, rows = table(by_name["Traversal verdicts by cost function"])
    assert header[:3] == ["cost function", "n", "success rate"]
    assert header[3:-2] == list(VERDICTS) and header[-2:] == ["time (s)", "energy (J)"]
    assert [r[0] for r in rows] == ["hybrid", "true"]
    for row in rows:
        s = metrics["traversal"][row[0]]
        assert int(row[1]) == s["n"]
        rate, interval = row[2].split(" % [")
        assert abs(float(rate) - 100 * s["success_rate"]) <= 0.05
        lo, hi = (float(v.strip(" %]")) for v in interval.split(","))
        assert [lo, hi] == [round(100 * v, 1) for v in s["success_ci95"]]
        assert lo <= float(rate) <= hi
        assert [int(c) for c in row[3:-2]] == [s["verdicts"][v] for v in VERDICTS]
        summary(row[-2], s["time_s"])
        summary(row[-1], s["energy_j"])
    assert rows[0][2] == "70.0 % [39.7 %, 89.2 %]" and rows[0][3:6] == ["7", "1", "1"]


def test_configuration_figures_and_recording(run_dir):
    by_name, _ = sections(write_report(run_dir, make_metrics()).read_text())
    _, rows = table(by_name["Configuration"])
    assert dict(rows) == {
        "`seed`": "0",
        "`train.epochs`": "12",
        "`world.kind`": "mixed",
        "`world.size_m`": "200",
    }
    figures = by_name["Figures"]
    assert "![cost maps](figures/cost_maps.png)" in figures
    assert "![extra](figures/extra.png)" in figures  # present though not listed
    assert "`figures/missing.png` was not written." in figures
    assert "![training]" not in figures
    recording = by_name["Recording"]
    assert "[run.rrd](run.rrd) (2.5 MB)" in recording and "`rerun run.rrd`" in recording


def test_report_without_results_says_so(tmp_path):
    by_name, order = sections(render_report({"config": {}}, tmp_path))
    assert order == SECTIONS
    assert "No learning metrics" in by_name["Learning metrics"]
    assert "No rollouts" in by_name["Traversal verdicts by cost function"]
    assert "No recording" in by_name["Recording"]
    assert "No timings" in by_name["Stage timings"]


def test_bad_metrics_raise_and_leave_the_old_report(run_dir):
    write_report(run_dir, make_metrics())
    before = (run_dir / "report.md").read_text()
    with pytest.raises(InputError, match="'learning'"):
        write_report(run_dir, {"learning": [1, 2]})
    assert (run_dir / "report.md").read_text() == before
    with pytest.raises(InputError, match="does not exist"):
        write_report(run_dir / "nope", make_metrics())


def test_summarize_rollouts_counts_and_success_only_times():
    runs = {
        "a": [Run("reached", 10.0, 100.0), Run("flipped", 2.0, 5.0), Run("reached", 14.0, 300.0)],
        "b": [Run("sunk", 1.0, 1.0)],
        "c": [],
    }
    s = summarize_rollouts(runs, seed=4)
    assert s["a"]["n"] == 3 and s["a"]["success_rate"] == pytest.approx(2 / 3)
    assert s["a"]["verdicts"] == {**dict.fromkeys(VERDICTS, 0), "reached": 2, "flipped": 1}
    assert s["a"]["time_s"]["median"] == 12.0 and s["a"]["time_s"]["n"] == 2
    assert s["a"]["energy_j"]["mean"] == 200.0
    assert s["b"]["verdicts"]["sunk"] == 1 and s["b"]["success_rate"] == 0.0
    assert s["b"]["time_s"]["n"] == 0 and s["b"]["time_s"]["median"] is None
    assert s["c"]["n"] == 0 and s["c"]["success_rate"] is None
    assert summarize_rollouts(runs, seed=4) == s  # seeded bootstrap
    json.dumps(s)  # JSON-safe
    with pytest.raises(InputError, match=r"rollouts\['x'\]\[0\].verdict"):
        summarize_rollouts({"x": [Run(None, 1.0, 1.0)]})


@given(st.floats(-999.0, 999.0, allow_nan=False))
def test_format_number_has_three_decimals_below_1000(x):
    text = format_number(x)
    assert re.fullmatch(r"-?\d+\.\d{3}", text)
    assert abs(float(text) - x) <= 0.0005 + 1e-12


def test_format_number_special_values():
    assert [format_number(v) for v in (7, 1234.6, -2500.4, None, float("nan"), float("-inf"))] == [
        "7",
        "1235",
        "-2500",
        "n/a",
        "n/a",
        "-inf",
    ]


def test_figure_lists_and_top_level_settings_are_accepted(run_dir):
    metrics = {
        "format": "roughnav.evaluation",
        "bootstrap": {"seed": 0, "n_boot": 500},
        "learning": make_metrics()["learning"],
        "per_trajectory": {"hybrid": {"precision": [0.5] * 12}},
        "figures": ["figures/cost_maps.png"],
    }
    by_name, order = sections(render_report(metrics, run_dir))
    assert order == SECTIONS
    _, rows = table(by_name["Configuration"])
    assert dict(rows) == {
        "`bootstrap.n_boot`": "500",
        "`bootstrap.seed`": "0",
        "`format`": "roughnav.evaluation",
    }
    assert "![cost_maps](figures/cost_maps.png)" in by_name["Figures"]
    with pytest.raises(InputError, match="'figures'"):
        render_report({"figures": 3}, run_dir)


def test_stage_timings_table_equals_metrics_json(tmp_path):
    timings = {  # as metrics.json has them: keys sorted, so the stages by start_s
        "drive": {"start_s": 2.5, "wall_s": 31.0, "cpu_s": 1.5, "children_cpu_s": 58.125},
        "total": {"start_s": 0.0, "wall_s": 33.5, "cpu_s": 5.75, "children_cpu_s": 58.125},
        "train": {"start_s": 0.0, "wall_s": 2.5, "cpu_s": 4.25, "children_cpu_s": 0.0},
    }
    by_name, _ = sections(render_report({"seed": 0, "timings": timings}, tmp_path))
    header, rows = table(by_name["Stage timings"])
    assert header == ["stage", "wall (s)", "CPU (s)", "worker processes' CPU (s)"]
    assert [r[0] for r in rows] == ["train", "drive", "total"]
    for row in rows:
        for cell, key in zip(row[1:], ("wall_s", "cpu_s", "children_cpu_s"), strict=True):
            number(cell, timings[row[0]][key])
    assert "`seed`" in by_name["Configuration"] and "timings" not in by_name["Configuration"]
