"""Deep MaxEnt IRL training: the likelihood rises, runs repeat, the model is a CostModel."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from scipy.ndimage import gaussian_filter

from learch.demonstrations.tracks import Demo
from learch.errors import InputError
from learch.learning.config import MaxEntConfig, MLPConfig, TrainConfig
from learch.learning.costmodel import CostModel, pack_weights
from learch.learning.maxent import STOP_REASONS, base_cost, path_nll, train_maxent
from learch.learning.train import FeatureMap
from learch.planning.paths import cells_to_polyline
from learch.planning.planner import plan_many

H = 4.0


def _features(seed: int, n: int = 16) -> np.ndarray:
    rng = np.random.default_rng(seed)
    veg = np.clip(gaussian_filter(rng.standard_normal((n, n)), 2.0) * 2.5, 0, 1)
    rubble = (gaussian_filter(rng.standard_normal((n, n)), 1.5) > 0.3).astype(float)
    slope = np.clip(np.abs(gaussian_filter(rng.standard_normal((n, n)), 3.0)) * 2.0, 0, 0.5)
    return np.stack([veg, rubble, slope], axis=-1)


def _true_cost(f: np.ndarray) -> np.ndarray:
    veg, rubble, slope = np.moveaxis(f, -1, 0)
    return 1.0 + 3.0 * veg + 4.0 * rubble + 8.0 * slope


def _problem(n_demos: int = 8):
    maps, demos, routes = [], [], []
    for k in range(2):
        f = _features(k)
        maps.append(FeatureMap(f"w{k}", f, H))
        rng = np.random.default_rng(10 + k)
        pairs = []
        while len(pairs) < n_demos:
            s, g = rng.integers(0, 16, 2), rng.integers(0, 16, 2)
            if np.abs(s - g).max() >= 8:
                pairs.append((s, g))
        starts, goals = (np.array(p) for p in zip(*pairs, strict=True))
        for cells, _ in plan_many(_true_cost(f), starts, goals, H):
            demos.append(Demo(f"w{k}", cells_to_polyline(cells, H)))
            routes.append((k, cells))
    return maps, demos, routes


CONFIG = TrainConfig(
    method="maxent",
    mlp=MLPConfig(hidden=(4,)),
    validation_fraction=0.25,
    maxent=MaxEntConfig(steps=12, batch=6, validate_every=3, patience=50),
)


@pytest.fixture(scope="module")
def problem():
    return _problem()


@pytest.fixture(scope="module")
def trained(problem):
    maps, demos, _ = problem
    return train_maxent(maps, demos, CONFIG)


def test_training_lowers_the_nll_of_the_demonstrations(problem, trained):
    maps, _, routes = problem
    untrained = dataclasses.replace(CONFIG, maxent=MaxEntConfig(steps=1, learning_rate=1e-12))
    fresh = train_maxent(maps, problem[1], untrained)

    def total(model):
        return sum(path_nll(model.cost(maps[k].features), [cells], H)[0] for k, cells in routes)

    history = trained.history
    assert len(history) == 12 and trained.training["stop_reason"] in STOP_REASONS
    assert history[-1]["objective"] < history[0]["objective"]
    assert total(trained) < total(fresh)
    scored = [h["val_nll"] for h in history if h["val_nll"] is not None]
    assert len(scored) == 4 and trained.training["best_val_nll"] == min(
        [*scored, trained.training["best_val_nll"]]
    )


def test_the_model_is_a_cost_model_that_round_trips(trained, problem, tmp_path):
    maps = problem[0]
    assert isinstance(trained, CostModel) and trained.n_terms == 1
    assert trained.rule == "exponentiated" and trained.c0 == base_cost(H)
    assert trained.training["method"] == "maxent"
    trained.save(tmp_path / "m")
    back = CostModel.load(tmp_path / "m")
    np.testing.assert_array_equal(back.cost(maps[0].features), trained.cost(maps[0].features))
    assert back.training["config"]["method"] == "maxent"
    assert TrainConfig.from_dict(back.training["config"]) == CONFIG


def test_the_same_seed_gives_the_same_model(problem, trained):
    maps, demos, _ = problem
    again = train_maxent(maps, demos, CONFIG)
    a, b = pack_weights(trained.regressors), pack_weights(again.regressors)
    assert all(torch.equal(a[k], b[k]) for k in a)
    strip = [{k: v for k, v in h.items() if k != "seconds"} for h in trained.history]
    assert strip == [{k: v for k, v in h.items() if k != "seconds"} for h in again.history]


def test_a_learning_rate_too_high_still_gives_a_convergent_model(problem):
    maps, demos, routes = problem
    config = TrainConfig(
        method="maxent",
        mlp=MLPConfig(hidden=(4,)),
        validation_fraction=0.0,
        maxent=MaxEntConfig(steps=6, batch=None, learning_rate=3.0),
    )
    model = train_maxent(maps, demos, config)
    nll = [path_nll(model.cost(maps[k].features), [cells], H)[0] for k, cells in routes]
    assert np.isfinite(nll).all()
    # no validation: the last step, or the one before it when the last made the sum diverge
    assert model.training["best_iteration"] in (len(model.history), len(model.history) - 1)
    assert model.training["stop_reason"] in STOP_REASONS


def test_small_cells_start_convergent():
    assert base_cost(0.5) * 0.5 == pytest.approx(3.0) and base_cost(4.0) == 1.0
    cost = np.full((6, 6), base_cost(0.5))
    assert np.isfinite(path_nll(cost, [np.array([[0, 0], [1, 1], [2, 2]])], 0.5)).all()


def test_bad_input_is_refused(problem):
    maps, demos, _ = problem
    with pytest.raises(InputError, match="not among the given worlds"):
        train_maxent(maps[:1], demos, CONFIG)
    with pytest.raises(InputError, match="at least one demonstration"):
        train_maxent(maps, [], CONFIG)
    with pytest.raises(InputError, match="steps"):
        MaxEntConfig(steps=0)
    with pytest.raises(InputError, match="batch"):
        MaxEntConfig(batch=0)
    with pytest.raises(InputError, match="method"):
        TrainConfig(method="bayes")


def test_train_runs_maxent_for_its_method(problem, trained):
    from learch.learning.train import train

    maps, demos, _ = problem
    model = train(maps, demos, CONFIG)
    a, b = pack_weights(trained.regressors), pack_weights(model.regressors)
    assert all(torch.equal(a[k], b[k]) for k in a)
    with pytest.raises(InputError, match="resume"):
        train(maps, demos, CONFIG, resume=True)
    with pytest.raises(InputError, match="feedback"):
        train(maps, demos, dataclasses.replace(CONFIG, feedback_every=2), drive=lambda s: [])
