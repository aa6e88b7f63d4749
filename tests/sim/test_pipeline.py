"""The demo pipeline: the experiment composed with driving, figures, report and recording."""

from __future__ import annotations

import argparse
import dataclasses
import json

import pytest

from learch.errors import InputError
from learch.experiment import ExperimentConfig
from sim.outcomes import VERDICTS
from sim.pipeline import BASELINE, EXPERT, ORACLE, STAGES, DemoConfig, run_demo

TINY = {
    "size_m": 48.0, "train_worlds": 1, "test_worlds": 1, "train_demos": 6, "test_demos": 3,
    "iterations": 2, "features": ("hybrid",), "min_separation_m": 16.0, "rollouts": 1,
    "record_rollouts": 1, "workers": 1,
}  # fmt: skip


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    config = DemoConfig(**TINY, navigate_pairs=1)
    return config, out, run_demo(config, out)


def test_demo_config_is_the_experiment_config_plus_driving():
    config = DemoConfig(**TINY)
    assert isinstance(config, ExperimentConfig)
    experiment = {f.name for f in dataclasses.fields(ExperimentConfig)}
    own = [f.name for f in dataclasses.fields(DemoConfig) if f.name not in experiment]
    assert own == ["rollouts", "record_rollouts", "driven_baselines", "navigate_pairs"]
    assert DemoConfig().to_dict() == {**ExperimentConfig().to_dict(), **{
        "rollouts": 100, "record_rollouts": 10, "driven_baselines": [BASELINE],
        "navigate_pairs": 0}}  # fmt: skip
    assert DemoConfig.quick(rules=("paper",)).rules == ("paper",)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"rollouts": -1}, r"rollouts must be an integer >= 0, got -1"),
        ({"record_rollouts": 1.5}, r"record_rollouts must be an integer >= 0, got 1.5"),
        ({"driven_baselines": ("true-cost",), "baselines": ("shortest",)}, r"among \('short"),
        ({"train_worlds": 0}, r"train_worlds must be an integer in \[1, 500\], got 0"),
    ],
)
def test_demo_config_validation(changes, message):
    with pytest.raises(InputError, match=message):
        DemoConfig(**changes)


def test_demo_options_are_generated_from_every_config_field():
    from sim.cli._options import add_config_options, config_from_args

    parser = argparse.ArgumentParser()
    add_config_options(parser, DemoConfig)
    flags = {a.dest.removeprefix("config:"): a for a in parser._actions if a.dest != "help"}
    assert set(flags) == {f.name for f in dataclasses.fields(DemoConfig)}
    args = parser.parse_args(
        ["--rules", "paper,exponentiated", "--hidden", "4,3", "--min-separation-m", "30",
         "--no-human-noise", "--workers", "2"]
    )  # fmt: skip
    config = config_from_args(args, DemoConfig, base=DemoConfig.quick())
    assert config.rules == ("paper", "exponentiated") and config.hidden == (4, 3)
    assert config.min_separation_m == 30.0 and config.human_noise is False and config.workers == 2
    assert config.train_demos == DemoConfig.quick().train_demos  # options left out keep the base
    assert "Seed of every random choice" in flags["seed"].help
    assert "Held-out pairs whose paths are driven" in flags["rollouts"].help


def test_run_demo_writes_the_run_folder(demo_run):
    config, out, metrics = demo_run
    for name in ("metrics.json", "report.md", "run.rrd", "scene/scene.xml"):
        assert (out / name).is_file(), name
    assert (out / "models" / "hybrid" / "model.safetensors").is_file()
    assert json.loads((out / "metrics.json").read_text()) == json.loads(json.dumps(metrics))
    assert list(metrics["learning"]) == ["hybrid", BASELINE, ORACLE]
    assert list(metrics["traversal"]) == [EXPERT, "hybrid", BASELINE]
    assert all(t["n"] == config.rollouts for t in metrics["traversal"].values())
    assert metrics["config"] == config.to_dict()


def test_run_demo_adds_the_navigation_row(demo_run):
    _, out, metrics = demo_run
    row = metrics["navigation"]["hybrid"]
    assert row["n"] == 1 and len(row["pairs"]) == 1
    assert row["pairs"][0]["verdict"] in VERDICTS and row["pairs"][0]["replans"] >= 1
    full = metrics["rollouts"]["hybrid"][0]
    assert row["full_map_success_rate"] == (1.0 if full["verdict"] == "reached" else 0.0)
    report = (out / "report.md").read_text()
    assert "## Navigation with sensing" in report and "| hybrid | 1 |" in report


def test_run_demo_times_every_stage(demo_run):
    _, out, metrics = demo_run
    timings = metrics["timings"]
    assert list(timings) == [*STAGES, "total"]
    starts = [timings[s]["start_s"] for s in STAGES]
    assert starts == sorted(starts)
    for stage in STAGES:
        assert timings[stage]["wall_s"] >= 0 and timings[stage]["cpu_s"] >= 0
    walls = sum(timings[s]["wall_s"] for s in STAGES)
    assert timings["total"]["wall_s"] == pytest.approx(walls, abs=0.01)
    assert timings["drive"]["children_cpu_s"] > 0  # the rollout pool's CPU
    report = (out / "report.md").read_text()
    section = report.split("## Stage timings", 1)[1]
    rows = [line.split("|")[1].strip() for line in section.splitlines() if line.startswith("| ")]
    assert rows == ["stage", *STAGES, "total"]


def test_run_demo_matches_the_experiment_it_runs(demo_run):
    from learch.experiment import run_experiment

    config, _, metrics = demo_run
    result = run_experiment(config)
    assert json.loads(json.dumps(result.learning())) == metrics["learning"]
    assert result.no_path() == metrics["no_path"]


def test_run_demo_adds_maxent_models_beside_learch(tmp_path):
    config = DemoConfig(**{**TINY, "methods": ("learch", "maxent"), "maxent_steps": 2})
    metrics = run_demo(config, tmp_path / "demo")
    assert list(metrics["learning"])[:2] == ["hybrid", "hybrid-maxent"]
    assert metrics["learning"]["hybrid-maxent"]["nll"]["n"] == 3
    assert "hybrid-maxent" in metrics["traversal"]
    assert metrics["training"]["hybrid-maxent"]["terms"] == 1
    assert (tmp_path / "demo" / "models" / "hybrid-maxent" / "config.json").is_file()
    assert "hybrid-maxent" in (tmp_path / "demo" / "report.md").read_text()
