"""Statistics across seeds: the sign test and Student-t interval against scipy, paired
comparisons, and the sweep of ``tools/reproduce_paper.py --seeds`` on stand-in experiments."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.stats import binomtest
from scipy.stats import t as student_t

from learch.evaluation.seeds import (
    across_seeds,
    compare_demos,
    compare_seeds,
    seed_values,
    sign_test,
    t_interval,
)

ROOT = Path(__file__).resolve().parents[3]


@given(st.integers(0, 60), st.integers(0, 60))
def test_the_sign_test_is_scipys_exact_two_sided_binomial_test(wins, losses):
    expected = binomtest(wins, wins + losses, 0.5).pvalue if wins + losses else 1.0
    assert sign_test(wins, losses) == pytest.approx(expected, rel=1e-9)


@given(st.lists(st.floats(-100, 100), min_size=2, max_size=10))
def test_the_t_interval_uses_students_quantile(values):
    out = t_interval(values)
    n = len(values)
    mean = sum(values) / n
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    half = student_t.ppf(0.975, n - 1) * sd / math.sqrt(n)
    assert out["mean"] == pytest.approx(mean, abs=1e-9)
    assert out["ci95"][0] == pytest.approx(mean - half, abs=2e-3 * (1 + sd))
    assert out["ci95"][1] == pytest.approx(mean + half, abs=2e-3 * (1 + sd))


def _seed(a: dict, b: dict) -> dict:
    return {"a": a, "b": b}


@given(
    st.lists(
        st.tuples(
            st.floats(0, 1), st.floats(0, 1), st.sampled_from([1.0, 1.1, math.inf]), st.floats(1, 2)
        ),
        min_size=1,
        max_size=7,
    )
)
def test_a_comparison_seen_from_the_other_side_swaps_wins_and_losses(rows):
    seeds = [
        _seed({"within_one": w, "cost_ratio": c}, {"within_one": x, "cost_ratio": y})
        for w, x, c, y in rows
    ]
    ab, ba = compare_seeds(seeds, "a", "b"), compare_seeds(seeds, "b", "a")
    for number in ("within_one", "cost_ratio"):
        assert ab[number]["wins"] == ba[number]["losses"]
        assert ab[number]["ties"] == ba[number]["ties"]
        assert ab[number]["wins"] + ab[number]["ties"] + ab[number]["losses"] == len(rows)
        assert ab[number]["p"] == ba[number]["p"]


def test_lower_is_better_for_cost_ratio_and_an_infinite_ratio_loses():
    seeds = [
        _seed({"cost_ratio": 1.02}, {"cost_ratio": math.inf}),
        _seed({"cost_ratio": 1.05}, {"cost_ratio": 1.01}),
        _seed({"cost_ratio": math.inf}, {"cost_ratio": math.inf}),
    ]
    assert compare_seeds(seeds, "a", "b")["cost_ratio"] == {
        "wins": 1, "ties": 1, "losses": 1, "p": 1.0,
    }  # fmt: skip


def test_numbers_missing_on_some_seed_are_not_compared():
    seeds = [_seed({"reached": 1.0}, {"reached": 0.9}), _seed({}, {"reached": 0.9})]
    assert "reached" not in compare_seeds(seeds, "a", "b")


def test_demonstrations_pool_over_seeds_and_leave_out_missing_paths():
    seed = {
        "a": {"mismatch": [0, 3, None], "precision_within_one": [1.0, 0.5, None],
              "cost_ratio": [1.0, None, None]},
        "b": {"mismatch": [2, 3, 1], "precision_within_one": [0.5, 0.5, 1.0],
              "cost_ratio": [1.2, 1.1, 1.0]},
    }  # fmt: skip
    out = compare_demos([seed, seed], "a", "b")
    assert out["mismatch"] == {"wins": 2, "ties": 2, "losses": 0, "p": 0.5, "n": 4}
    assert out["precision_within_one"]["wins"] == 2
    assert out["cost_ratio"] == {"wins": 2, "ties": 0, "losses": 2, "p": 1.0, "n": 4}


def _summary(mean: float, median: float | None) -> dict:
    return {"mean": mean, "median": median}


def test_seed_values_reads_an_experiments_json():
    metrics = {
        "learning": {
            "m": {
                "precision": _summary(0.4, 0.3),
                "precision_within_one": _summary(0.8, 0.9),
                "cost_ratio": _summary(None, None),
                "nll": _summary(None, 20.0),
            }
        },
        "impassable_paths": {"m": {"count": 3, "n": 10}},
        "traversal": {"m": {"verdicts": {"reached": 9, "stuck": 1}, "n": 10}},
    }
    assert seed_values(metrics) == {
        "m": {"precision": 0.4, "within_one": 0.8, "cost_ratio": math.inf, "nll": 20.0,
              "impassable": 0.3, "reached": 0.9},
    }  # fmt: skip


def test_across_seeds_keeps_each_seeds_value_and_the_median_of_the_ratios():
    per_seed = [{"m": {"within_one": v, "cost_ratio": c}} for v, c in ((0.7, 1.0), (0.9, 1.4))]
    out = across_seeds(per_seed)["m"]
    assert out["within_one"]["values"] == [0.7, 0.9]
    assert out["within_one"]["mean"] == pytest.approx(0.8)
    assert out["cost_ratio"]["median"] == pytest.approx(1.2)


# -- the sweep of tools/reproduce_paper.py, with the experiment replaced by a stand-in ------------


def _tool():
    spec = importlib.util.spec_from_file_location(
        "reproduce_paper", ROOT / "tools/reproduce_paper.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _fake_run(config, folder, figures, executor="local"):
    """Metrics of one seed in the shape of ``run``'s, with numbers that depend on the seed."""
    seed = config.seed
    names = [n for n, *_ in config.models()] + [n for n, _ in config.maxent_models()]
    learning, per_trajectory, models = {}, {}, {}
    for k, name in enumerate(names):
        w = 0.5 + 0.01 * k + 0.001 * seed
        learning[name] = {
            "precision": _summary(w / 2, w / 2),
            "precision_within_one": _summary(w, w),
            "cost_ratio": _summary(None, 1.0 + 0.01 * k),
        }
        per_trajectory[name] = {
            "mismatch": [k, seed], "precision_within_one": [w, w], "cost_ratio": [1.0, None],
        }  # fmt: skip
        models[name] = {"feature_space": name.split("-")[0], "rule": "r"}
    metrics = {
        "config": json.loads(json.dumps(config.to_dict())),
        "models": models,
        "learning": learning,
        "impassable_paths": {n: {"count": 1, "n": 2} for n in names},
        "per_trajectory": per_trajectory,
        "seconds": 1.0,
        "code": "abc",
    }
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "metrics.json").write_text(json.dumps(metrics))
    return metrics


def test_a_sweep_runs_each_seed_once_compares_the_pairs_and_resumes(tmp_path, monkeypatch):
    tool = _tool()
    calls = []

    def counting_run(config, folder, figures, executor="local"):
        calls.append(config.seed)
        return _fake_run(config, folder, figures, executor)

    monkeypatch.setattr(tool, "run", counting_run)
    config = tool.paper_config(quick=True, seed=3, methods=("learch", "maxent"))
    summary = tool.run_seeds(config, 3, tmp_path)
    assert calls == [3, 4, 5]
    assert summary["seeds"] == [3, 4, 5]
    assert json.loads((tmp_path / "seeds.json").read_text())["seeds"] == [3, 4, 5]
    paired = summary["paired"]
    assert "geometric-exponentiated vs hybrid-exponentiated" in paired
    assert "geometric-maxent vs geometric-paper" in paired
    assert "geometric-maxent vs hybrid-maxent" in paired
    # the stand-in gives later models higher within one on every seed
    geo = paired["geometric-paper vs hybrid-paper"]["seeds"]["within_one"]
    assert (geo["wins"], geo["losses"]) == (3, 0)
    assert paired["geometric-paper vs hybrid-paper"]["demonstrations"]["mismatch"]["n"] == 6
    row = summary["across_seeds"]["hybrid-paper"]["within_one"]
    assert row["values"] == pytest.approx([0.503, 0.504, 0.505])
    assert "| geometric | r |" in tool.seeds_table(summary)
    # a second sweep over the same settings reuses every seed; new settings run again
    tool.run_seeds(config, 3, tmp_path)
    assert calls == [3, 4, 5]
    tool.run_seeds(tool.paper_config(quick=True, seed=3, iterations=2), 1, tmp_path)
    assert calls == [3, 4, 5, 3]


def test_a_sweep_of_no_seeds_is_refused(capsys):
    with pytest.raises(SystemExit) as exit_info:
        _tool().main(["--quick", "--seeds", "0"])
    assert exit_info.value.code == 2
    assert "--seeds must be at least 1, got 0" in capsys.readouterr().err


# -- tools/demo_seeds.py on stand-in demo runs --------------------------------------------------


def _demo_run(folder: Path, seed: int, reached: dict[str, list[bool]]) -> Path:
    learning, traversal, rollouts, impassable = {}, {}, {}, {}
    for k, (name, outcomes) in enumerate(reached.items()):
        w = 0.7 + 0.05 * k
        learning[name] = {
            "precision": _summary(w / 2, w / 2),
            "precision_within_one": _summary(w, w),
            "cost_ratio": _summary(None, 1.1 - 0.02 * k),
        }
        verdicts = ["reached" if r else "stuck" for r in outcomes]
        rollouts[name] = [{"demo": i, "verdict": v} for i, v in enumerate(verdicts)]
        traversal[name] = {"n": len(verdicts), "verdicts": {"reached": sum(outcomes)}}
        impassable[name] = {"count": k, "n": 4}
    metrics = {
        "config": {"seed": seed},
        "learning": learning,
        "traversal": traversal,
        "rollouts": rollouts,
        "impassable_paths": impassable,
    }
    folder.mkdir()
    (folder / "metrics.json").write_text(json.dumps(metrics))
    return folder


def _demo_tool():
    spec = importlib.util.spec_from_file_location("demo_seeds", ROOT / "tools/demo_seeds.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_demo_seeds_pools_verdicts_and_pairs_rollouts_by_held_out_pair(tmp_path, capsys):
    outcomes = {"hybrid": [True, False, True], "geometric": [True, True, False]}
    runs = [
        _demo_run(tmp_path / f"s{s}", s, {**outcomes, "hybrid": [True, False, s == 0]})
        for s in (0, 1)
    ]
    tool = _demo_tool()
    assert tool.main([*map(str, runs), "--json", str(tmp_path / "out.json")]) == 0
    summary = json.loads((tmp_path / "out.json").read_text())
    assert summary["seeds"] == [0, 1]
    assert summary["verdicts"]["geometric"]["reached"] == 4
    assert summary["verdicts"]["hybrid"]["reached"] == 3
    pair = summary["paired"]["geometric vs hybrid"]
    # pair 1: geometric reached, hybrid not (both seeds); pair 2 of seed 0: the other way
    assert pair["rollouts_reached"] == {"wins": 2, "ties": 3, "losses": 1, "p": 1.0}
    assert pair["seeds"]["within_one"]["wins"] == 2  # geometric is listed second: higher
    assert summary["impassable"]["geometric"] == [2, 8]
    assert "| geometric vs hybrid |" in capsys.readouterr().out


def test_demo_seeds_refuses_two_runs_of_one_seed_in_one_line(tmp_path, capsys):
    runs = [_demo_run(tmp_path / f"s{k}", 0, {"hybrid": [True]}) for k in (0, 1)]
    assert _demo_tool().main([*map(str, runs), "--json", str(tmp_path / "out.json")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "different seeds, got [0, 0]" in err
    assert not (tmp_path / "out.json").exists()
