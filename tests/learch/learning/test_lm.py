"""Levenberg–Marquardt: oracle checks against scipy's MINPACK ``lm``, stopping rules, errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import least_squares

from learch.errors import InputError
from learch.learning.lm import (
    STOP_REASONS,
    LMConfig,
    fit_module,
    flat_parameters,
    levenberg_marquardt,
)

TIGHT = LMConfig(max_iterations=500, gtol=1e-14, xtol=1e-14, ftol=1e-15)


def _scipy_loss(fun, x0):
    res = least_squares(fun, x0, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=20000)
    return res.cost, res.x


def _decay_problem():
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 4.0, 40)
    y = 3.0 * np.exp(-0.7 * t) + 0.5 + 0.05 * rng.standard_normal(t.size)
    w = rng.uniform(0.2, 2.0, t.size)
    return t, y, w


def test_weighted_exponential_fit_matches_scipy_lm():
    t, y, w = _decay_problem()
    tt, yt, wt = (torch.from_numpy(a) for a in (t, y, w))

    def res_torch(p):
        return p[0] * torch.exp(p[1] * tt) + p[2] - yt

    def res_np(p):
        return np.sqrt(w) * (p[0] * np.exp(p[1] * t) + p[2] - y)

    x0 = np.array([1.0, -0.1, 0.0])
    ours = levenberg_marquardt(res_torch, torch.from_numpy(x0), wt, config=TIGHT)
    cost, x = _scipy_loss(res_np, x0)
    assert ours.loss > 1e-3  # a real residual at the optimum, not an exact fit
    assert ours.loss == pytest.approx(cost, rel=1e-10)
    np.testing.assert_allclose(ours.params.numpy(), x, rtol=1e-6)
    assert ours.loss < ours.initial_loss
    assert ours.reason in STOP_REASONS


def test_mlp_fit_matches_scipy_lm_from_the_same_start():
    # a 2-2-1 tanh teacher plus noise; the student starts near the teacher, so both solvers
    # must reach the same local minimum (a non-zero loss, because of the noise)
    rng = np.random.default_rng(0)
    x = rng.uniform(-2, 2, (100, 2))
    w = rng.uniform(0.5, 1.5, 100)
    w1, b1 = np.array([[2.0, -1.0], [1.0, 1.5]]), np.array([0.5, -0.3])
    w2, b2 = np.array([[1.5, -0.8]]), np.array([0.2])
    y = (np.tanh(x @ w1.T + b1) @ w2.T + b2)[:, 0] + 0.05 * rng.standard_normal(100)
    theta0 = np.concatenate([w1.ravel(), b1, w2.ravel(), b2]) + 0.2 * rng.standard_normal(9)

    def res_np(theta):
        a1, c1 = theta[:4].reshape(2, 2), theta[4:6]
        a2, c2 = theta[6:8].reshape(1, 2), theta[8:]
        return np.sqrt(w) * ((np.tanh(x @ a1.T + c1) @ a2.T + c2)[:, 0] - y)

    net = torch.nn.Sequential(
        torch.nn.Linear(2, 2, dtype=torch.float64),
        torch.nn.Tanh(),
        torch.nn.Linear(2, 1, dtype=torch.float64),
    )
    with torch.no_grad():
        for p, part in zip(net.parameters(), np.split(theta0, [4, 6, 8]), strict=True):
            p.copy_(torch.from_numpy(part.reshape(tuple(p.shape))))
    np.testing.assert_array_equal(flat_parameters(net).numpy(), theta0)
    ours = fit_module(net, torch.from_numpy(x), torch.from_numpy(y), torch.from_numpy(w), TIGHT)
    cost, theta = _scipy_loss(res_np, theta0)
    assert ours.loss > 0.05  # the noise floor: ½ Σ w (0.05 ε)² ≈ 0.125
    assert ours.loss == pytest.approx(cost, rel=1e-10)
    np.testing.assert_allclose(ours.params.numpy(), theta, rtol=1e-6, atol=1e-7)
    # the module's parameters were overwritten with the result
    np.testing.assert_array_equal(flat_parameters(net).numpy(), ours.params.numpy())
    assert ours.loss < 0.1 * ours.initial_loss


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 6))
def test_affine_residuals_reach_the_least_squares_solution(seed, p):
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((3 * p, p))
    b = rng.standard_normal(3 * p)
    w = rng.uniform(0.1, 3.0, 3 * p)
    at, bt = torch.from_numpy(a), torch.from_numpy(b)
    res = levenberg_marquardt(
        lambda th: at @ th - bt,
        torch.zeros(p, dtype=torch.float64),
        torch.from_numpy(w),
        config=TIGHT,
    )
    sw = np.sqrt(w)
    exact, *_ = np.linalg.lstsq(a * sw[:, None], b * sw, rcond=None)
    best = 0.5 * np.sum(w * (a @ exact - b) ** 2)
    assert res.loss == pytest.approx(best, rel=1e-9, abs=1e-12)
    assert res.iterations <= 40


def test_dead_parameter_does_not_break_the_cholesky_solve():
    t = torch.linspace(0, 1, 10, dtype=torch.float64)
    # p[2] has no influence: its Jacobian column is zero, so JᵀWJ is singular
    res = levenberg_marquardt(
        lambda p: p[0] * t + p[1] + 0 * p[2] - 2 * t,
        torch.tensor([0.0, 1.0, 5.0], dtype=torch.float64),
        config=TIGHT,
    )
    assert res.loss < 1e-20
    assert res.params[2].item() == 5.0


def test_iteration_cap_and_exact_fit_stop_reasons():
    t, y, _ = _decay_problem()
    tt, yt = torch.from_numpy(t), torch.from_numpy(y)
    capped = levenberg_marquardt(
        lambda p: p[0] * torch.exp(p[1] * tt) + p[2] - yt,
        torch.tensor([1.0, -0.1, 0.0], dtype=torch.float64),
        config=LMConfig(max_iterations=1),
    )
    assert (capped.reason, capped.iterations) == ("max_iterations", 1)
    assert capped.loss <= capped.initial_loss
    exact = levenberg_marquardt(
        lambda p: p - torch.tensor([1.0, 2.0], dtype=torch.float64),
        torch.zeros(2, dtype=torch.float64),
        config=TIGHT,
    )
    assert exact.reason in ("gradient", "loss", "step")
    np.testing.assert_allclose(exact.params.numpy(), [1.0, 2.0], atol=1e-12)


def test_damping_stop_when_no_step_can_lower_the_loss():
    # a loss that jumps up everywhere except at the start point: every trial step fails
    def res(p):
        return torch.where(p.abs().sum() == 0, torch.ones(2, dtype=torch.float64), 1e6 + p * 0)

    out = levenberg_marquardt(
        res,
        torch.zeros(2, dtype=torch.float64),
        jacobian=lambda p: torch.eye(2, dtype=torch.float64),
        config=LMConfig(mu_max=1e3),
    )
    assert out.reason == "damping"
    assert out.loss == out.initial_loss == 1.0


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("max_iterations", 0),
        ("mu_init", -1.0),
        ("mu_increase", 1.0),
        ("gtol", -1e-3),
        ("mu_max", 1e-13),
    ],
)
def test_bad_config_names_the_field(field, value):
    with pytest.raises(InputError, match=field):
        LMConfig(**{field: value})


def test_bad_weights_are_rejected():
    f = lambda p: p - 1.0  # noqa: E731
    with pytest.raises(InputError, match="weights"):
        levenberg_marquardt(
            f,
            torch.zeros(3, dtype=torch.float64),
            torch.tensor([1.0, -1.0, 1.0], dtype=torch.float64),
        )
    with pytest.raises(InputError, match="shape"):
        levenberg_marquardt(
            f, torch.zeros(3, dtype=torch.float64), torch.ones(2, dtype=torch.float64)
        )
