"""The experiment driver: one seeding scheme, the baselines registry, training and evaluation."""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import pytest

from learch.errors import InputError
from learch.experiment import (
    BASELINES,
    SHORTEST,
    TRUE_COST,
    ExperimentConfig,
    StageClock,
    demo_seeds,
    make_baselines,
    make_demos,
    make_worlds,
    register_baseline,
    run_experiment,
    spread,
    world_seeds,
)

TINY = {
    "size_m": 48.0, "train_worlds": 1, "test_worlds": 2, "train_demos": 6, "test_demos": 4,
    "iterations": 2, "features": ("hybrid",), "min_separation_m": 16.0, "workers": 1,
}  # fmt: skip


@pytest.fixture(scope="module")
def tiny():
    return ExperimentConfig(**TINY)


@pytest.fixture(scope="module")
def result(tiny):
    return run_experiment(tiny)


def test_world_seeds_follow_the_documented_scheme():
    config = ExperimentConfig(seed=3, train_worlds=2, test_worlds=3)
    assert world_seeds(config, "train") == [3000, 3001]
    assert world_seeds(config, "test") == [3500, 3501, 3502]
    seen = [
        s
        for seed in range(3)
        for split in ("train", "test")
        for s in world_seeds(ExperimentConfig(seed=seed, train_worlds=500, test_worlds=500), split)
    ]
    assert len(seen) == len(set(seen)), "no world is shared by two splits or two seeds"
    with pytest.raises(InputError, match="split"):
        world_seeds(config, "validation")


def test_demo_seeds_are_fresh_per_call_and_independent_per_split_and_world():
    config = ExperimentConfig(seed=5, train_worlds=2, test_worlds=3)
    train, again = demo_seeds(config, "train"), demo_seeds(config, "train")
    assert [s.spawn_key for s in train] == [s.spawn_key for s in again] == [(0, 0), (0, 1)]
    assert [s.spawn_key for s in demo_seeds(config, "test")] == [(1, 0), (1, 1), (1, 2)]
    assert all(s.entropy == 5 for s in train)
    # More held-out worlds leave the training streams as they were.
    more = ExperimentConfig(seed=5, train_worlds=2, test_worlds=9)
    draws = [np.random.default_rng(s).integers(1 << 30) for s in demo_seeds(more, "train")]
    assert draws == [np.random.default_rng(s).integers(1 << 30) for s in train]


def test_same_config_gives_identical_worlds_and_demos(tiny):
    for split in ("train", "test"):
        a, b = make_worlds(tiny, split), make_worlds(tiny, split)
        assert [w.world_id for w in a] == [w.world_id for w in b]
        assert all(np.array_equal(x.elevation, y.elevation) for x, y in zip(a, b, strict=True))
        da, db = make_demos(tiny, split, a), make_demos(tiny, split, b)
        n = tiny.train_demos if split == "train" else tiny.test_demos
        assert len(da) == n and [d.world_id for d in da] == [d.world_id for d in db]
        assert all(np.array_equal(x.xy, y.xy) for x, y in zip(da, db, strict=True))
    test = make_worlds(tiny, "test")
    counts = [sum(d.world_id == w.world_id for d in make_demos(tiny, "test", test)) for w in test]
    assert counts == spread(tiny.test_demos, tiny.test_worlds)
    other = ExperimentConfig(**{**TINY, "seed": 1})
    assert {w.world_id for w in make_worlds(other, "train")}.isdisjoint(
        w.world_id for w in make_worlds(tiny, "train")
    )
    with pytest.raises(InputError, match="needs 2 worlds"):
        make_demos(tiny, "test", test[:1])


def test_same_config_gives_identical_metrics(tiny, result):
    again = run_experiment(tiny)
    assert list(result.evaluations) == ["hybrid", SHORTEST, TRUE_COST]
    assert result.learning() == again.learning()
    assert result.no_path() == again.no_path()
    assert result.training() == again.training()
    for name, ev in result.evaluations.items():
        for wid, cost in ev.cost_maps.items():
            assert np.array_equal(cost, again.evaluations[name].cost_maps[wid])


def test_every_model_and_baseline_is_scored_the_same_way(tiny, result):
    from learch.evaluation.evaluate import evaluate_model

    assert set(result.models) == {"hybrid"} and set(result.baselines) == {SHORTEST, TRUE_COST}
    for name, fn in {**result.models, **result.baselines}.items():
        direct = evaluate_model(fn, result.test_worlds, result.test_demos, seed=tiny.seed)
        assert direct.metrics == result.evaluations[name].metrics
    truth = result.true_costs
    for wid, cost in result.evaluations[SHORTEST].cost_maps.items():
        assert np.array_equal(cost, np.ones_like(truth[wid]))
    for wid, cost in result.evaluations[TRUE_COST].cost_maps.items():
        assert np.array_equal(cost, truth[wid])
    assert result.learning()[TRUE_COST]["precision"]["median"] == 1.0  # exact demonstrations


def test_models_are_saved_with_their_checkpoint(tmp_path, tiny):
    config = ExperimentConfig(**{**TINY, "rules": ("paper", "exponentiated"), "iterations": 1})
    done = run_experiment(config, models_folder=tmp_path)
    assert list(done.models) == ["hybrid-paper", "hybrid-exponentiated"]
    for name in done.models:
        assert (tmp_path / name / "model.safetensors").is_file()
        assert (tmp_path / name / "checkpoint.safetensors").is_file()


def test_the_registry_names_each_baseline_once():
    assert list(BASELINES)[:2] == [SHORTEST, TRUE_COST]
    assert {"hybrid-supervised", "geometric5-supervised", "geometric-supervised"} <= set(BASELINES)
    assert all(b.name == name and b.description for name, b in BASELINES.items())
    with pytest.raises(InputError, match="already registered"):
        register_baseline(SHORTEST, lambda config, worlds, demos: None, "again")
    with pytest.raises(InputError, match="without spaces"):
        register_baseline("true cost", lambda config, worlds, demos: None, "a space")


def test_a_new_baseline_is_one_registration(tiny):
    from learch.experiment.baselines import TrueCost

    class Doubled(TrueCost):
        def world_cost(self, world):
            return 2 * super().world_cost(world)

    register_baseline("doubled", lambda config, worlds, demos: Doubled(config.cell_size), "2 C*")
    try:
        config = ExperimentConfig(**{**TINY, "baselines": ("doubled", TRUE_COST)})
        worlds = make_worlds(config, "train")
        made = make_baselines(config, worlds, make_demos(config, "train", worlds))
        assert list(made) == ["doubled", TRUE_COST]
        w = worlds[0]
        assert np.array_equal(made["doubled"].world_cost(w), 2 * made[TRUE_COST].world_cost(w))
    finally:
        del BASELINES["doubled"]


def test_the_supervised_baseline_fits_the_true_cost(tiny, result):
    config = ExperimentConfig(**{**TINY, "baselines": ("hybrid-supervised",)})
    made = make_baselines(config, result.train_worlds, result.train_demos)
    fit = made["hybrid-supervised"]
    assert fit.name == "hybrid-supervised" and fit.cell_size == config.cell_size
    assert 0.5 < fit.r2(result.train_worlds) <= 1.0
    cost = fit.world_cost(result.test_worlds[0])
    assert cost.shape == result.true_costs[result.test_worlds[0].world_id].shape
    assert np.all(np.isfinite(cost)) and np.all(cost > 0)


def test_models_and_supervised_baselines_use_the_configs_slope_coding(tiny, result):
    from learch.experiment import feature_maps, train_model
    from learch.terrain.annotate import annotate
    from learch.terrain.features import compute_features

    assert tiny.slope_scale == "robot" and result.models["hybrid"].slope_scale == "robot"
    worlds, demos = result.train_worlds, result.train_demos
    cell = ExperimentConfig(**{**TINY, "slope_scale": "cell", "iterations": 1})
    maps = feature_maps(cell, worlds, "hybrid")
    assert [m.slope_scale for m in maps] == ["cell"] * len(worlds)
    want = compute_features(annotate(worlds[0], cell.cell_size, slope_scale="cell"), "hybrid")
    np.testing.assert_array_equal(maps[0].features, want)
    assert train_model(cell, "hybrid", "exponentiated", maps, demos).slope_scale == "cell"
    fits = {
        c.slope_scale: make_baselines(c, worlds, demos)["hybrid-supervised"]
        for c in (
            ExperimentConfig(**{**TINY, "baselines": ("hybrid-supervised",), "slope_scale": s})
            for s in ("robot", "cell")
        )
    }
    assert {s: f.slope_scale for s, f in fits.items()} == {"robot": "robot", "cell": "cell"}
    test = result.test_worlds[0]
    assert not np.array_equal(fits["robot"].world_cost(test), fits["cell"].world_cost(test))


def test_model_names_carry_the_rule_only_when_several_run():
    one = ExperimentConfig(features=("hybrid", "geometric"))
    assert one.models() == [
        ("hybrid", "hybrid", "exponentiated", False),
        ("geometric", "geometric", "exponentiated", False),
    ]
    two = ExperimentConfig(features=("hybrid",), rules=("paper", "exponentiated"))
    assert [m[0] for m in two.models()] == ["hybrid-paper", "hybrid-exponentiated"]
    both = ExperimentConfig(features=("hybrid",), feedback=("off", "on"))
    assert both.models() == [
        ("hybrid", "hybrid", "exponentiated", False),
        ("hybrid+physics", "hybrid", "exponentiated", True),
    ]


def test_physics_feedback_needs_a_drive_function():
    config = ExperimentConfig(features=("hybrid",), feedback=("on",), train_demos=4, test_demos=2)
    with pytest.raises(InputError, match="drive function"):
        run_experiment(config)


def test_config_normalises_and_serialises():
    config = ExperimentConfig(
        features=["geometric"], rules="paper", hidden=[4, 3], seed=np.int64(2)
    )
    assert config.features == ("geometric",) and config.rules == ("paper",)
    assert config.hidden == (4, 3) and type(config.seed) is int
    data = config.to_dict()
    assert data["features"] == ["geometric"] and data["hidden"] == [4, 3]
    assert ExperimentConfig(**data) == config
    assert ExperimentConfig(size_m=60).separation_m == 30.0
    assert ExperimentConfig().separation_m == 100.0
    assert ExperimentConfig(min_separation_m=12).separation_m == 12.0


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"seed": -1}, r"seed must be an integer >= 0, got -1"),
        ({"seed": True}, r"seed must be an integer >= 0, got True"),
        ({"train_worlds": 0}, r"train_worlds must be an integer in \[1, 500\], got 0"),
        ({"test_worlds": 501}, r"test_worlds must be an integer in \[1, 500\], got 501"),
        ({"train_demos": 2.5}, r"train_demos must be an integer >= 1, got 2.5"),
        ({"iterations": 0}, r"iterations must be an integer >= 1, got 0"),
        ({"size_m": 0}, r"size_m must be a finite number > 0 m, got 0"),
        ({"cell_size": float("nan")}, r"cell_size must be a finite number > 0 m, got nan"),
        ({"min_separation_m": -1}, r"min_separation_m must be None or .* >= 0 m, got -1"),
        ({"kind": "moon"}, r"kind must be one of \('flat', .*\), got 'moon'"),
        ({"regressor": "svm"}, r"regressor must be one of \('mlp-lm', .*\), got 'svm'"),
        ({"hidden": (0,)}, r"hidden must be one or more integers >= 1, got \(0,\)"),
        ({"workers": 0}, r"workers must be None or an integer >= 1, got 0"),
        ({"features": ("colour",)}, r"features must name .* among \('hybrid', .*\('colour',\)"),
        ({"features": ()}, r"features must name one or more .*, got \(\)"),
        ({"features": ("hybrid", "hybrid")}, r"features must name one or more distinct"),
        ({"rules": ("fast",)}, r"rules must name .* among \('paper', 'exponentiated'\)"),
        ({"baselines": ("oracle",)}, r"baselines must name .* among \('shortest', 'true-cost'"),
        ({"slope_scale": "plane"}, r"slope_scale must be one of \('robot', 'cell'\), got 'plane'"),
    ],
)
def test_config_validation_names_the_field_the_value_and_the_range(changes, message):
    with pytest.raises(InputError, match=message):
        ExperimentConfig(**changes)


def test_spread_shares_evenly_first_ones_larger():
    assert spread(10, 3) == [4, 3, 3] and spread(2, 4) == [1, 1, 0, 0] and spread(6, 2) == [3, 3]


def test_stage_clock_times_wall_own_and_children_cpu():
    clock = StageClock()
    end = time.process_time() + 0.05
    while time.process_time() < end:
        pass
    clock.lap("busy")
    subprocess.run(
        [sys.executable, "-c", "import time\nt = time.process_time() + 0.2\n"
         "while time.process_time() < t: pass"],
        check=True,
    )  # fmt: skip
    clock.lap("child")
    clock.lap("busy")
    times = clock.to_dict()
    assert list(times) == ["busy", "child", "total"]
    assert times["busy"]["cpu_s"] >= 0.05 and times["busy"]["start_s"] == 0.0
    assert times["child"]["children_cpu_s"] >= 0.15 and times["child"]["start_s"] > 0
    assert times["busy"]["children_cpu_s"] < 0.1
    total = times["total"]
    assert total["wall_s"] >= times["busy"]["wall_s"] + times["child"]["wall_s"] - 0.002
    assert total["children_cpu_s"] == pytest.approx(times["child"]["children_cpu_s"], abs=0.01)


def test_maxent_models_train_beside_learch_and_are_scored_alike(tmp_path):
    config = ExperimentConfig(**{**TINY, "methods": ("learch", "maxent"), "maxent_steps": 3})
    assert config.maxent_models() == [("hybrid-maxent", "hybrid")]
    done = run_experiment(config, models_folder=tmp_path)
    assert list(done.models) == ["hybrid", "hybrid-maxent"]
    maxent = done.models["hybrid-maxent"]
    assert maxent.training["method"] == "maxent" and len(maxent.history) <= 3
    assert (tmp_path / "hybrid-maxent" / "model.safetensors").is_file()
    learning = done.learning()
    assert learning["hybrid-maxent"]["nll"]["n"] == learning["hybrid"]["nll"]["n"] == 4
    assert done.training()["hybrid-maxent"]["stop_reason"] in ("iterations", "early_stopping")
    only = ExperimentConfig(**{**TINY, "methods": ("maxent",)})
    assert only.models() == [] and [m[0] for m in only.maxent_models()] == ["hybrid-maxent"]
    with pytest.raises(InputError, match="methods"):
        ExperimentConfig(**{**TINY, "methods": ("bayes",)})


def _annotator(config, change=None):
    """An ``annotator`` for sensed features that codes from the truth, optionally changed."""
    from learch.terrain.annotate import annotate

    calls = []

    def code(world):
        calls.append(world.world_id)
        annotations = annotate(world, config.cell_size, slope_scale=config.slope_scale)
        return annotations if change is None else change(annotations)

    code.calls = calls
    return code


def test_sensed_features_from_a_truthful_sensor_equal_the_annotated_run(tiny, result):
    import dataclasses

    sensed = dataclasses.replace(tiny, features_from="sensed")
    code = _annotator(sensed)
    again = run_experiment(sensed, annotator=code)
    worlds = [w.world_id for w in (*result.train_worlds, *result.test_worlds)]
    assert code.calls == worlds  # every world coded once, training worlds first
    assert again.learning() == result.learning()
    assert again.training() == result.training()
    for wid, cost in result.evaluations["hybrid"].cost_maps.items():
        assert np.array_equal(cost, again.evaluations["hybrid"].cost_maps[wid])


def test_sensed_features_are_what_the_models_learn_and_are_scored_on(tiny, result):
    import dataclasses

    def no_vegetation(annotations):
        return dataclasses.replace(annotations, vegetation=np.zeros_like(annotations.vegetation))

    sensed = dataclasses.replace(tiny, features_from="sensed")
    blind = run_experiment(sensed, annotator=_annotator(sensed, no_vegetation))
    assert blind.training() != result.training()
    # the baselines do not read features: the same either way
    assert blind.learning()[TRUE_COST] == result.learning()[TRUE_COST]
    assert blind.learning()[SHORTEST] == result.learning()[SHORTEST]


def test_sensed_features_need_a_sensor_and_no_supervised_baseline(tiny):
    import dataclasses

    with pytest.raises(InputError, match="sensed features need a sensing function"):
        run_experiment(dataclasses.replace(tiny, features_from="sensed"))
    with pytest.raises(InputError, match="supervised baselines fit annotated features"):
        ExperimentConfig(**TINY, features_from="sensed", baselines=("hybrid-supervised",))
    with pytest.raises(InputError, match="features_from must be one of"):
        ExperimentConfig(**TINY, features_from="lidar")
