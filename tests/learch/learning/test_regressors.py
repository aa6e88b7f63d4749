"""Regressors: exact linear weighted least squares, MLP fits, output ranges, round trips."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from learch.errors import FormatError, InputError
from learch.learning.regressors import (
    LinearRegressor,
    MLPConfig,
    MLPRegressor,
    make_regressor,
    regressor_from_spec,
)


def _data(n=200, f=3, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((n, f))
    y = np.tanh(x @ np.array([1.0, -0.5, 0.25][:f])) + 0.3
    w = rng.uniform(0.1, 2.0, n)
    return x, y, w


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000))
def test_linear_fit_solves_the_weighted_normal_equations(seed):
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((20, 3))
    y = rng.standard_normal(20)
    w = rng.uniform(0.0, 2.0, 20)
    lin = LinearRegressor(3)
    lin.fit(x, y, w)
    a = np.hstack([x, np.ones((20, 1))])
    coef = np.linalg.solve(a.T @ (w[:, None] * a), a.T @ (w * y))
    np.testing.assert_allclose(lin.weight, coef[:3], rtol=1e-8, atol=1e-10)
    assert lin.bias == pytest.approx(coef[3], rel=1e-8, abs=1e-10)


def test_zero_weight_samples_do_not_move_the_linear_fit():
    x, y, w = _data()
    lin_a, lin_b = LinearRegressor(3), LinearRegressor(3)
    lin_a.fit(x, y, w)
    y_bad = y.copy()
    y_bad[:50] = 1e6
    w_bad = w.copy()
    w_bad[:50] = 0.0
    lin_b.fit(x, y_bad, w_bad)
    lin_a.fit(x[50:], y[50:], w[50:])
    np.testing.assert_allclose(lin_a.weight, lin_b.weight, rtol=1e-9)


def test_logistic_output_ranges():
    x, y, w = _data()
    lin = LinearRegressor(3, output="logistic")
    lin.fit(x, 3 * y, w)
    pred = lin.predict(10 * x)
    assert pred.min() == 0.0 and pred.max() == 1.0
    mlp = MLPRegressor(3, output="logistic", seed=1)
    mlp.fit(x, np.clip(y, 0, 1), w)
    pred = mlp.predict(10 * x)
    assert ((pred > 0) & (pred < 1)).all()


@pytest.mark.parametrize("activation", ["tanh", "logistic"])
def test_mlp_lm_fits_a_smooth_function(activation):
    x, y, w = _data()
    mlp = MLPRegressor(3, config=MLPConfig(hidden=(6,), activation=activation), seed=0)
    report = mlp.fit(x, y, w)
    assert report.loss < 1e-3 * report.initial_loss
    resid = mlp.predict(x) - y
    assert report.loss == pytest.approx(np.sum(w * resid**2) / w.sum(), rel=1e-9)


def test_mlp_adam_lowers_the_loss_but_less_than_lm():
    x, y, w = _data()
    adam = make_regressor("mlp-adam", 3, seed=0)
    lm = make_regressor("mlp-lm", 3, seed=0)
    ra, rl = adam.fit(x, y, w), lm.fit(x, y, w)
    assert ra.reason == "epochs" and ra.loss < 0.2 * ra.initial_loss
    assert ra.initial_loss == pytest.approx(rl.initial_loss)  # same seed, same start
    assert rl.loss < ra.loss


def test_two_layers_and_determinism():
    x, y, w = _data()
    cfg = MLPConfig(hidden=(4, 3))
    a, b, c = (MLPRegressor(3, config=cfg, seed=s) for s in (7, 7, 8))
    for reg in (a, b, c):
        reg.fit(x, y, w)
    sa, sb, sc = a.state_dict(), b.state_dict(), c.state_dict()
    assert [tuple(v.shape) for v in sa.values()] == [(4, 3), (4,), (3, 4), (3,), (1, 3), (1,)]
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
    assert not all(torch.equal(sa[k], sc[k]) for k in sa)


@pytest.mark.parametrize("kind", ["mlp-lm", "mlp-adam", "linear"])
@pytest.mark.parametrize("output", ["linear", "logistic"])
def test_spec_and_state_rebuild_identical_predictions(kind, output):
    x, y, w = _data()
    reg = make_regressor(kind, 3, output=output, seed=3)
    reg.fit(x, np.clip(y, 0, 1), w)
    again = regressor_from_spec(reg.spec(), reg.state_dict())
    np.testing.assert_array_equal(again.predict(x), reg.predict(x))
    assert again.spec() == reg.spec()
    grid = x[:12].reshape(3, 4, 3)
    assert reg.predict(grid).shape == (3, 4)


def test_bad_inputs():
    x, y, w = _data()
    mlp = MLPRegressor(3)
    with pytest.raises(InputError, match=r"shape \(N >= 1, 3\)"):
        mlp.fit(x[:, :2], y, w)
    with pytest.raises(InputError, match="w must be >= 0"):
        mlp.fit(x, y, -w)
    with pytest.raises(InputError, match="finite"):
        mlp.fit(x, np.full_like(y, np.nan), w)
    with pytest.raises(InputError, match=r"\(\.\.\., 3\)"):
        mlp.predict(np.zeros((5, 4)))
    with pytest.raises(InputError, match="regressor must be one of"):
        make_regressor("svm", 3)
    with pytest.raises(InputError, match="activation"):
        MLPConfig(activation="relu")
    with pytest.raises(InputError, match="hidden"):
        MLPConfig(hidden=(0,))


def test_corrupt_weights_are_format_errors():
    mlp = MLPRegressor(3)
    state = mlp.state_dict()
    state["0.weight"] = torch.zeros(2, 2, dtype=torch.float64)
    with pytest.raises(FormatError, match="do not match"):
        regressor_from_spec(mlp.spec(), state)
    with pytest.raises(FormatError, match="bad regressor spec"):
        regressor_from_spec({"kind": "mlp-lm"}, mlp.state_dict())
    with pytest.raises(FormatError, match="linear weights"):
        regressor_from_spec(LinearRegressor(3).spec(), {"weight": torch.zeros(2)})
