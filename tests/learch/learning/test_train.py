"""LEARCH training: objective, checkpoints and resume, model files, bad inputs, the sanity test."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch
from scipy.ndimage import gaussian_filter

from learch.demonstrations.tracks import Demo
from learch.errors import FormatError, InputError
from learch.evaluation.metrics import precision, precision_within_one
from learch.learning.checkpoint import TrainState
from learch.learning.costmodel import CONFIG_FILE, WEIGHTS_FILE, CostModel, pack_weights
from learch.learning.regressors import MLPConfig
from learch.learning.train import FeatureMap, TrainConfig, _track_best, train, validation_score
from learch.planning.paths import cells_to_polyline, path_cost
from learch.planning.planner import plan_many
from learch.terrain.features import compute_features

H = 4.0


def _hybrid_like(seed: int, n: int = 24) -> np.ndarray:
    """Smooth (n, n, 3) fields shaped like hybrid features: vegetation, rubble 0/1, slope (rad)."""
    rng = np.random.default_rng(seed)
    veg = np.clip(gaussian_filter(rng.standard_normal((n, n)), 2.0) * 2.5, 0, 1)
    rubble = (gaussian_filter(rng.standard_normal((n, n)), 1.5) > 0.3).astype(float)
    slope = np.clip(np.abs(gaussian_filter(rng.standard_normal((n, n)), 3.0)) * 2.0, 0, 0.5)
    return np.stack([veg, rubble, slope], axis=-1)


def _true_cost(features: np.ndarray) -> np.ndarray:
    """The hidden cost: a known function of the hybrid features (per metre)."""
    veg, rubble, slope = np.moveaxis(features, -1, 0)
    return 1.0 + 3.0 * veg + 4.0 * rubble + 8.0 * slope


def _optimal_demos(world_id, features, n, seed, min_sep):
    rng = np.random.default_rng(seed)
    rows, cols = features.shape[:2]
    pairs = []
    while len(pairs) < n:
        s, g = rng.integers(0, [rows, cols], 2), rng.integers(0, [rows, cols], 2)
        if np.abs(s - g).max() >= min_sep:
            pairs.append((s, g))
    starts, goals = (np.array(p) for p in zip(*pairs, strict=True))
    routes = [c for c, _ in plan_many(_true_cost(features), starts, goals, H)]
    return [Demo(world_id, cells_to_polyline(c, H)) for c in routes], routes


def _problem(n_worlds=2, n_demos=10):
    maps, demos = [], []
    for k in range(n_worlds):
        f = _hybrid_like(k)
        maps.append(FeatureMap(f"w{k}", f, H))
        demos += _optimal_demos(f"w{k}", f, n_demos, 100 + k, 12)[0]
    return maps, demos


SMALL = TrainConfig(
    regressor="mlp-lm",
    iterations=6,
    mlp=MLPConfig(hidden=(4,)),
    validation_fraction=0.25,
    patience=50,
)


def _same_weights(a: CostModel, b: CostModel) -> bool:
    wa, wb = pack_weights(a.regressors), pack_weights(b.regressors)
    return wa.keys() == wb.keys() and all(torch.equal(wa[k], wb[k]) for k in wa)


def _strip_times(history):
    return [{k: v for k, v in h.items() if k != "seconds"} for h in history]


def test_objective_falls_on_a_small_problem():
    maps, demos = _problem()
    model = train(maps, demos, TrainConfig(regressor="linear", iterations=8, patience=50))
    obj = [h["objective"] for h in model.history]
    assert len(obj) == 8 and all(o >= -1e-9 for o in obj)
    assert obj[-1] < 0.6 * obj[0]
    assert min(obj[1:]) < obj[0]
    assert model.training["stop_reason"] == "iterations"
    assert (
        model.history[-1]["train_precision_within_one"]
        > model.history[0]["train_precision_within_one"]
    )
    assert all(0.0 <= h["val_cost_excess"] < 1.0 for h in model.history)


def test_interrupted_then_resumed_run_equals_an_uninterrupted_one(tmp_path):
    maps, demos = _problem()
    full = train(maps, demos, SMALL, checkpoint=tmp_path / "a.safetensors")

    class Killed(Exception):
        pass

    def kill_at_3(entry, total):
        if entry.iteration == 3:
            raise Killed

    ckpt = tmp_path / "b.safetensors"
    with pytest.raises(Killed):
        train(maps, demos, SMALL, checkpoint=ckpt, progress=kill_at_3)
    resumed = train(maps, demos, SMALL, checkpoint=ckpt, resume=True)
    assert resumed.training["iterations_run"] == full.training["iterations_run"] == 6
    assert _same_weights(full, resumed)
    assert resumed.etas == full.etas
    assert _strip_times(resumed.history) == _strip_times(full.history)
    # a finished run extended with a larger cap also continues exactly
    short = train(
        maps,
        demos,
        dataclasses.replace(SMALL, iterations=4),
        checkpoint=tmp_path / "c.safetensors",
    )
    assert short.training["iterations_run"] == 4
    longer = train(maps, demos, SMALL, checkpoint=tmp_path / "c.safetensors", resume=True)
    assert _same_weights(full, longer)


def test_same_seed_same_weights_other_seed_other_weights():
    maps, demos = _problem()
    cfg = TrainConfig(regressor="mlp-lm", iterations=2, mlp=MLPConfig(hidden=(3,)), patience=50)
    a, b = train(maps, demos, cfg), train(maps, demos, cfg)
    c = train(maps, demos, dataclasses.replace(cfg, seed=1))
    assert _same_weights(a, b)
    assert not _same_weights(a, c)


def test_saved_model_reloads_to_identical_costs(tmp_path):
    maps, demos = _problem()
    model = train(maps, demos, SMALL)
    assert model.n_terms == model.training["best_iteration"] > 0
    model.save(tmp_path / "m")
    again = CostModel.load(tmp_path / "m", feature_space="hybrid")
    for m in maps:
        np.testing.assert_array_equal(again.cost(m.features), model.cost(m.features))
    assert again.history == model.history
    assert again.etas == model.etas and again.rule == model.rule
    config = json.loads((tmp_path / "m" / CONFIG_FILE).read_text())
    assert config["feature_space"] == "hybrid" and config["normalizer"]["space"] == "hybrid"
    assert len(config["etas"]) == len(config["regressors"]) == model.n_terms


def test_model_files_of_earlier_versions_still_load(tmp_path):
    # a config.json written before smoothing, min_terms and val_cost_excess existed
    maps, demos = _problem()
    model = train(maps, demos, TrainConfig(regressor="linear", iterations=2))
    folder = model.save(tmp_path / "m")
    config = json.loads((folder / CONFIG_FILE).read_text())
    for record in config["training"]["history"]:
        del record["val_cost_excess"]
    for key in ("smoothing", "min_terms"):
        del config["training"]["config"][key]
    (folder / CONFIG_FILE).write_text(json.dumps(config))
    again = CostModel.load(folder, feature_space="hybrid")
    np.testing.assert_array_equal(again.cost(maps[0].features), model.cost(maps[0].features))
    assert "val_cost_excess" not in again.history[0]
    old = TrainConfig.from_dict(again.training["config"])
    assert (old.smoothing, old.min_terms) == (1, 0)  # the rule those models were trained with
    assert dataclasses.replace(old, smoothing=3, min_terms=3) == TrainConfig.from_dict(
        model.training["config"]
    )


def test_paper_rule_costs_only_rise():
    maps, demos = _problem()
    cfg = TrainConfig(rule="paper", regressor="linear", iterations=5, patience=50, c0=1.0)
    model = train(maps, demos, cfg)
    assert model.n_terms >= 1
    previous = np.full(maps[0].shape, 1.0)
    for n in range(1, model.n_terms + 1):
        cost = model.truncated(n).cost(maps[0].features)
        assert (cost >= previous).all()
        previous = cost
    assert previous.max() > 1.0


def _replay_early_stopping(precisions, smoothing, min_terms, patience, delta, base=None):
    """(best iteration, iterations run) of the rule of the train module docstring, replayed on
    a sequence of validation precisions (iterations 1, 2, ...); ``base`` is C0's precision."""
    best_t, best = 0, -np.inf if base is None else base
    stale = 0
    for t in range(1, len(precisions) + 1):
        window = precisions[max(0, t - smoothing) : t]
        score = sum(window) / len(window)
        if t <= min_terms or score > best + delta:
            best_t, best, stale = t, score, 0
        else:
            stale += 1
            if stale >= patience:
                return best_t, t
    return best_t, len(precisions)


def test_early_stopping_keeps_the_best_iteration():
    maps, demos = _problem()
    cfg = TrainConfig(regressor="linear", iterations=30, patience=2, validation_fraction=0.3)
    model = train(maps, demos, cfg)
    hist = model.history
    best = model.training["best_iteration"]
    assert model.training["stop_reason"] == "early_stopping"
    assert hist[-1]["iteration"] == best + cfg.patience
    assert best >= cfg.min_terms == 3 and cfg.smoothing == 3
    precisions = [h["val_precision_within_one"] for h in hist]
    assert (best, len(hist)) == _replay_early_stopping(
        precisions, cfg.smoothing, cfg.min_terms, cfg.patience, cfg.min_improvement
    )
    assert model.n_terms == best


def test_early_stopping_rule_on_a_noisy_validation_curve():
    # a lone lucky iteration 1, then a plateau that is better on average: scored one by one
    # (the earlier rule) the spike wins and the model keeps 1 term; the trailing mean over 3
    # iterations and the minimum of 3 terms keep the plateau
    precisions = [0.70, 0.62, 0.66, 0.68, 0.67, 0.69, 0.68, 0.66, 0.67, 0.68, 0.66, 0.67]
    old = TrainConfig(smoothing=1, min_terms=0, patience=4)
    new = TrainConfig(patience=4)
    runs = {}
    for name, cfg in (("old", old), ("new", new)):
        state = TrainState(best_score=0.3)  # C0's precision, competing only with min_terms=0
        for t, p in enumerate(precisions, start=1):
            state.iteration = t
            state.history.append({"iteration": t, "val_precision_within_one": p})
            _track_best(state, cfg)
            if state.stop_reason:
                break
        runs[name] = (state.best_iteration, state.iteration)
        base = 0.3 if cfg.min_terms == 0 else None
        replayed = _replay_early_stopping(
            precisions, cfg.smoothing, cfg.min_terms, cfg.patience, cfg.min_improvement, base
        )
        assert runs[name] == replayed
    assert runs["old"] == (1, 5)
    assert runs["new"] == (6, 10)
    assert validation_score(state.history[:6], 3) == pytest.approx((0.68 + 0.67 + 0.69) / 3)


def test_an_iteration_whose_drives_failed_becomes_the_best():
    # a falling validation curve would keep iteration 3 (min_terms); iteration 5's feedback round
    # saw failed drives, so its term, the first to carry those negatives, is kept whatever its
    # score, and patience counts from it
    precisions = [0.70, 0.69, 0.68, 0.60, 0.50, 0.50, 0.50, 0.50]
    failures = [0, 0, 0, 0, 3, 0, 0, 0]
    cfg = TrainConfig(patience=3)
    state = TrainState()
    for t, (p, f) in enumerate(zip(precisions, failures, strict=True), start=1):
        state.iteration = t
        state.history.append({"iteration": t, "val_precision_within_one": p, "drive_failures": f})
        _track_best(state, cfg)
        if state.stop_reason:
            break
    assert (state.best_iteration, state.iteration, state.stop_reason) == (5, 8, "early_stopping")
    # without the failures the same curve keeps iteration 3
    state = TrainState()
    for t, p in enumerate(precisions, start=1):
        state.iteration = t
        state.history.append({"iteration": t, "val_precision_within_one": p, "drive_failures": 0})
        _track_best(state, cfg)
        if state.stop_reason:
            break
    assert (state.best_iteration, state.iteration) == (3, 6)


def test_minimum_terms_where_the_constant_cost_is_best():
    # demonstrations planned on C0 = 1: the constant cost reproduces every validation example,
    # no term can beat it, and the earlier rule returned no terms at all
    rng = np.random.default_rng(5)
    f = _hybrid_like(3)
    starts, goals = rng.integers(0, 24, (16, 2)), rng.integers(0, 24, (16, 2))
    routes = [c for c, _ in plan_many(np.ones((24, 24)), starts, goals, H) if len(c) > 2]
    demos = [Demo("w", cells_to_polyline(c, H)) for c in routes]
    maps = [FeatureMap("w", f, H)]
    base = TrainConfig(regressor="linear", iterations=12, patience=2, validation_fraction=0.3)
    old = train(maps, demos, dataclasses.replace(base, smoothing=1, min_terms=0))
    assert old.training["stop_reason"] == "early_stopping"
    assert old.n_terms == 0 and len(old.history) == 2
    new = train(maps, demos, base)
    assert new.training["stop_reason"] == "early_stopping"
    assert new.n_terms == new.training["best_iteration"] >= base.min_terms
    assert len(new.history) == new.n_terms + base.patience
    for h in new.history:
        assert 0.0 <= h["val_cost_excess"] < 1.0
    # a cap below min_terms keeps every term run
    short = train(maps, demos, dataclasses.replace(base, iterations=2, min_terms=5))
    assert short.n_terms == 2 and short.training["stop_reason"] == "iterations"


def test_resume_is_exact_when_smoothed_early_stopping_ends_the_run(tmp_path):
    maps, demos = _problem()
    cfg = TrainConfig(regressor="linear", iterations=30, patience=2, validation_fraction=0.3)
    full = train(maps, demos, cfg)
    assert full.training["stop_reason"] == "early_stopping"

    class Killed(Exception):
        pass

    def kill(entry, total):
        if entry.iteration == cfg.min_terms + 1:  # past min_terms: the stale count matters
            raise Killed

    ckpt = tmp_path / "ckpt.safetensors"
    with pytest.raises(Killed):
        train(maps, demos, cfg, checkpoint=ckpt, progress=kill)
    resumed = train(maps, demos, cfg, checkpoint=ckpt, resume=True)
    for key in ("stop_reason", "best_iteration", "iterations_run"):
        assert resumed.training[key] == full.training[key]
    assert _same_weights(full, resumed)
    assert _strip_times(resumed.history) == _strip_times(full.history)


def test_bad_inputs(tmp_path):
    maps, demos = _problem()
    stray = Demo("elsewhere", demos[0].xy)
    with pytest.raises(InputError, match="'elsewhere' is not among the given worlds"):
        train(maps, [*demos, stray], SMALL)
    with pytest.raises(InputError, match="feature space 'geometric' has 14"):
        train(maps, demos, TrainConfig(features="geometric"))
    off_map = Demo("w0", np.array([[2.0, 2.0], [500.0, 2.0]]))
    with pytest.raises(InputError, match="demonstration 20"):
        train(maps, [*demos, off_map], SMALL)
    with pytest.raises(InputError, match=r"TrainConfig\.margin"):
        TrainConfig(margin=-1.0)
    with pytest.raises(InputError, match="rule"):
        TrainConfig(rule="greedy")
    for name, value, low in [
        ("smoothing", 0, 1), ("smoothing", 2.5, 1), ("smoothing", "3", 1),
        ("min_terms", -1, 0), ("min_terms", True, 0), ("min_terms", None, 0),
    ]:  # fmt: skip
        with pytest.raises(InputError, match=rf"^TrainConfig\.{name} must be an integer >= {low}"):
            TrainConfig(**{name: value})
    assert TrainConfig(smoothing=2.0, min_terms=0).smoothing == 2


def test_feature_space_mismatch_between_model_and_world(tmp_path):
    maps, demos = _problem()
    model = train(maps, demos, TrainConfig(regressor="linear", iterations=2))
    model.save(tmp_path / "m")
    with pytest.raises(InputError, match="trained on feature space 'hybrid', not 'geometric'"):
        CostModel.load(tmp_path / "m", feature_space="geometric")
    with pytest.raises(InputError, match="not 'geometric5'"):
        model.cost(maps[0].features, feature_space="geometric5")
    with pytest.raises(InputError, match=r"shape \(\.\.\., 3\)"):
        model.cost(np.zeros((4, 4, 5)))


def test_corrupt_checkpoint_and_model_files(tmp_path):
    maps, demos = _problem()
    ckpt = tmp_path / "ckpt.safetensors"
    model = train(maps, demos, TrainConfig(regressor="linear", iterations=2), checkpoint=ckpt)
    blob = ckpt.read_bytes()
    ckpt.write_bytes(blob[: len(blob) // 2])
    with pytest.raises(FormatError, match="corrupt or unreadable checkpoint"):
        train(
            maps, demos, TrainConfig(regressor="linear", iterations=3), checkpoint=ckpt, resume=True
        )
    ckpt.write_bytes(blob)
    with pytest.raises(InputError, match="other settings: margin"):
        train(
            maps,
            demos,
            TrainConfig(regressor="linear", iterations=3, margin=0.5),
            checkpoint=ckpt,
            resume=True,
        )
    with pytest.raises(InputError, match="other worlds or demonstrations"):
        train(
            maps,
            demos[:-1],
            TrainConfig(regressor="linear", iterations=3),
            checkpoint=ckpt,
            resume=True,
        )
    folder = model.save(tmp_path / "m")
    weights = folder / WEIGHTS_FILE
    good = weights.read_bytes()
    weights.write_bytes(good[:-8] + b"\0" * 8)
    with pytest.raises(FormatError, match="digest"):
        CostModel.load(folder)
    weights.write_bytes(good)
    (folder / CONFIG_FILE).write_text("{not json")
    with pytest.raises(FormatError, match="not valid JSON"):
        CostModel.load(folder)
    with pytest.raises(InputError, match="does not exist"):
        CostModel.load(tmp_path / "nowhere")


@pytest.mark.parametrize("regressor", ["linear", "mlp-lm"])
def test_sanity_learch_recovers_a_known_cost_on_new_worlds(regressor):
    """True cost = a known function of the hybrid features of generated worlds; exact optima."""
    from learch.terrain.annotate import annotate
    from learch.world.generate import generate_world

    def hybrid(seed):
        world = generate_world(seed, size_m=200.0, kind="mixed")
        return world.world_id, compute_features(annotate(world, H), "hybrid")

    maps, demos = [], []
    for seed in (11, 12):
        wid, f = hybrid(seed)
        maps.append(FeatureMap(wid, f, H))
        demos += _optimal_demos(wid, f, 30, seed, 25)[0]
    cfg = TrainConfig(
        regressor=regressor,
        iterations=15 if regressor == "linear" else 10,
        mlp=MLPConfig(hidden=(5,)),
        seed=0,
    )
    model = train(maps, demos, cfg)
    within, ratio, exact, baseline = [], [], [], []
    for seed in (21, 22):  # new worlds, never seen in training
        wid, f = hybrid(seed)
        _, routes = _optimal_demos(wid, f, 20, 1000 + seed, 25)
        starts = np.array([r[0] for r in routes])
        goals = np.array([r[-1] for r in routes])
        planned = [c for c, _ in plan_many(model.cost(f), starts, goals, H)]
        straight = [c for c, _ in plan_many(np.ones(f.shape[:2]), starts, goals, H)]
        baseline += [precision(p, e) for p, e in zip(straight, routes, strict=True)]
        truth = _true_cost(f)
        for p, e in zip(planned, routes, strict=True):
            within.append(precision_within_one(p, e))
            exact.append(precision(p, e))
            ratio.append(path_cost(truth, p, H) / path_cost(truth, e, H))
    print(
        f"{regressor}: median precision {np.median(exact):.3f}, within one "
        f"{np.median(within):.3f}, cost ratio {np.median(ratio):.4f}, shortest path "
        f"precision {np.median(baseline):.3f}"
    )
    assert np.median(within) >= 0.9
    assert np.median(ratio) <= 1.05
    assert min(ratio) >= 1.0 - 1e-12  # the examples are optimal under the true cost
    # the terrain matters: shortest paths (a constant cost) are far from the examples
    assert np.median(baseline) < 0.5 < np.median(exact)


def test_examples_already_optimal_give_a_zero_gradient():
    # demos planned on the initial cost C0 = 1 are exactly what the planner finds without margin
    rng = np.random.default_rng(5)
    f = _hybrid_like(3)
    starts, goals = rng.integers(0, 24, (6, 2)), rng.integers(0, 24, (6, 2))
    routes = [c for c, _ in plan_many(np.ones((24, 24)), starts, goals, H) if len(c) > 1]
    demos = [Demo("w", cells_to_polyline(c, H)) for c in routes]
    cfg = TrainConfig(regressor="linear", margin=0.0, validation_fraction=0.0)
    model = train([FeatureMap("w", f, H)], demos, cfg)
    assert model.training["stop_reason"] == "converged"
    assert model.n_terms == 0 and model.history == []
    np.testing.assert_array_equal(model.cost(f), np.ones((24, 24)))


def test_feature_map_checks():
    with pytest.raises(InputError, match="NaN or inf"):
        FeatureMap("w", np.full((4, 4, 3), np.nan))
    with pytest.raises(InputError, match=r"\(R, C, F\)"):
        FeatureMap("w", np.zeros((4, 3)))
    with pytest.raises(InputError, match="given twice"):
        train([FeatureMap("w", np.zeros((4, 4, 3)))] * 2, [Demo("w", [[2.0, 2.0], [6.0, 2.0]])])


def test_the_slope_coding_of_maps_must_be_the_configs():
    maps, demos = _problem()
    cell = TrainConfig(regressor="linear", iterations=1, slope_scale="cell")
    want = r"world 'w0': features of slope coding 'robot', but TrainConfig\.slope_scale is 'cell'"
    with pytest.raises(InputError, match=want):
        train(maps, demos, cell)
    mixed = [maps[0], dataclasses.replace(maps[1], slope_scale="cell")]
    with pytest.raises(InputError, match="world 'w1': features of slope coding 'cell'"):
        train(mixed, demos, TrainConfig(regressor="linear", iterations=1))
    coded = [dataclasses.replace(m, slope_scale="cell") for m in maps]
    assert train(coded, demos, cell).slope_scale == "cell"
    assert train(maps, demos, TrainConfig(regressor="linear", iterations=1)).slope_scale == "robot"
    with pytest.raises(InputError, match=r"TrainConfig\.slope_scale must be one of"):
        TrainConfig(slope_scale="plane")
    with pytest.raises(InputError, match="FeatureMap 'w': slope_scale must be one of"):
        FeatureMap("w", np.zeros((4, 4, 3)), slope_scale="plane")


@pytest.mark.parametrize("scale", ["robot", "cell"])
def test_feature_maps_from_worlds_record_their_coding(scale):
    from learch.terrain.annotate import annotate
    from learch.world.generate import generate_world

    world = generate_world(0, size_m=24.0, kind="slopes")
    fmap = FeatureMap.from_world(world, "hybrid", H, slope_scale=scale)
    assert fmap.slope_scale == scale
    want = compute_features(annotate(world, H, slope_scale=scale), "hybrid")
    np.testing.assert_array_equal(fmap.features, want)


def test_cost_model_rules_by_hand():
    from learch.learning.costmodel import LOG_COST_CLIP
    from learch.learning.regressors import LinearRegressor
    from learch.terrain.features import Normalizer

    a, b = LinearRegressor(3), LinearRegressor(3)
    a.weight[:], a.bias = [1.0, 0.0, 0.0], 0.5
    b.weight[:], b.bias = [0.0, 2.0, 0.0], 0.0
    norm = Normalizer((1.0, 0.0, 0.0), (2.0, 1.0, 1.0), "hybrid")
    f = np.array([[[3.0, 1.0, 0.0], [1.0, 0.0, 0.0]]])  # normalised: [1, 1, 0], [0, 0, 0]
    paper = CostModel("hybrid", norm, "paper", 2.0, [0.5, 0.25], [a, b], H)
    # C0 + 0.5 (x0 + 0.5) + 0.25 (2 x1)
    np.testing.assert_allclose(paper.cost(f), [[2.0 + 0.75 + 0.5, 2.0 + 0.25]])
    expo = CostModel("hybrid", norm, "exponentiated", 2.0, [0.5, 0.25], [a, b], H)
    np.testing.assert_allclose(expo.cost(f), 2.0 * np.exp([[1.25, 0.25]]))
    np.testing.assert_allclose(expo.truncated(1).cost(f), 2.0 * np.exp([[0.75, 0.25]]))
    huge = np.array([[[1e6, 0.0, 0.0]]])
    assert expo.cost(huge)[0, 0] == pytest.approx(2.0 * np.exp(LOG_COST_CLIP))
    with pytest.raises(InputError, match="NaN"):
        expo.cost(np.full((1, 1, 3), np.nan))
