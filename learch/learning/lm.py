"""Levenberg–Marquardt for weighted nonlinear least squares, in torch (float64).

The problem is ``min_θ ½ Σ_i w_i r_i(θ)²`` with residuals ``r (N,)`` and weights ``w (N,) >= 0``.
Each iteration solves Marquardt's damped normal equations

    (JᵀWJ + μ · diag(JᵀWJ)) δ = −JᵀW r

by Cholesky, where ``J (N, P)`` is the Jacobian of the residuals. A step that lowers the loss is
taken and μ shrinks (the method leans towards Gauss–Newton); a step that does not, or a damped
matrix that is not positive definite, makes μ grow (towards scaled gradient descent) and the
step is retried. The diagonal is floored at ``diag_floor · max(diag)`` so that a parameter with
no influence (a dead hidden unit) cannot make the system singular.

Stopping rules, checked in this order (``LMResult.reason``):

``"gradient"``
    ``‖JᵀW r‖_∞ <= gtol`` at the current point.
``"step"``
    The proposed step is tiny, ``‖δ‖₂ <= xtol · (‖θ‖₂ + xtol)``.
``"loss"``
    An accepted step lowered the loss by less than ``ftol`` of its value.
``"damping"``
    μ rose above ``mu_max`` without finding a lower loss: no further progress is possible.
``"max_iterations"``
    ``max_iterations`` Jacobians were evaluated.

:func:`fit_module` applies the method to the parameters of a ``torch.nn.Module`` with a scalar
output; its Jacobian comes from ``torch.func``: ``vmap`` over the samples of ``jacrev`` of a
``functional_call``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch.func import functional_call, jacfwd, jacrev, vmap

from learch.errors import InputError
from learch.learning.config import LMConfig

STOP_REASONS = ("gradient", "step", "loss", "damping", "max_iterations")
"""Every value :attr:`LMResult.reason` can take."""


@dataclass(frozen=True)
class LMResult:
    """Outcome of :func:`levenberg_marquardt`."""

    params: torch.Tensor
    """(P,) float64, the final parameters (the best point found)."""
    loss: float
    """``½ Σ w r²`` at ``params``."""
    initial_loss: float
    """``½ Σ w r²`` at the starting point."""
    iterations: int
    """Jacobian evaluations made."""
    evaluations: int
    """Residual evaluations made, the starting one included."""
    reason: str
    """Why it stopped, one of :data:`STOP_REASONS`."""
    mu: float
    """The damping μ at the end."""


def _loss(r: torch.Tensor, w: torch.Tensor) -> float:
    return 0.5 * float(torch.dot(w, r * r))


def levenberg_marquardt(
    residuals: Callable[[torch.Tensor], torch.Tensor],
    params: torch.Tensor,
    weights: torch.Tensor | None = None,
    jacobian: Callable[[torch.Tensor], torch.Tensor] | None = None,
    config: LMConfig | None = None,
) -> LMResult:
    """Minimise ``½ Σ_i w_i r_i(θ)²`` by Levenberg–Marquardt.

    Parameters
    ----------
    residuals : callable
        ``θ (P,) float64 -> r (N,) float64``.
    params : (P,) float64 tensor
        Starting point θ₀; not modified.
    weights : (N,) float64 tensor, optional
        Non-negative weights ``w``; all ones when omitted.
    jacobian : callable, optional
        ``θ -> J (N, P)``, the Jacobian of ``residuals``. By default ``torch.func`` computes it
        (forward mode when P <= N, reverse mode otherwise).
    config : LMConfig, optional
        Damping schedule and stopping rules; ``LMConfig()`` when omitted.

    Returns
    -------
    LMResult

    Examples
    --------
    Fit ``y = a·exp(b·t)`` to exact data:

    >>> t = torch.linspace(0, 1, 20, dtype=torch.float64)
    >>> y = 2.0 * torch.exp(-1.5 * t)
    >>> res = levenberg_marquardt(lambda p: p[0] * torch.exp(p[1] * t) - y,
    ...                           torch.tensor([1.0, 0.0], dtype=torch.float64))
    >>> [round(v, 6) for v in res.params.tolist()], res.loss < 1e-20
    ([2.0, -1.5], True)
    """
    config = config or LMConfig()
    theta = torch.as_tensor(params, dtype=torch.float64).detach().clone().reshape(-1)
    r = residuals(theta).detach().reshape(-1)
    w = torch.ones_like(r) if weights is None else torch.as_tensor(weights, dtype=torch.float64)
    if w.shape != r.shape:
        raise InputError(f"weights must have shape {tuple(r.shape)}, got {tuple(w.shape)}")
    if not bool(torch.isfinite(w).all()) or bool((w < 0).any()):
        raise InputError("weights must be finite and >= 0")
    if not bool(torch.isfinite(r).all()):
        raise InputError("residuals at the starting parameters are not finite")
    if jacobian is None:
        jacobian = jacfwd(residuals) if theta.numel() <= r.numel() else jacrev(residuals)

    loss = initial = _loss(r, w)
    mu = config.mu_init
    evaluations, iterations, reason = 1, 0, "max_iterations"
    eye_index = torch.arange(theta.numel())
    while iterations < config.max_iterations:
        iterations += 1
        jac = jacobian(theta).detach().reshape(r.numel(), theta.numel())
        jw = jac * w[:, None]
        normal = jw.T @ jac
        grad = jw.T @ r
        if float(grad.abs().max()) <= config.gtol:
            reason = "gradient"
            break
        diag = normal.diagonal().clone()
        diag = diag.clamp_min(config.diag_floor * max(float(diag.max()), 1e-300))
        accepted = False
        while not accepted:
            damped = normal.clone()
            damped[eye_index, eye_index] += mu * diag
            chol, info = torch.linalg.cholesky_ex(damped)
            if int(info) == 0:
                step = -torch.cholesky_solve(grad[:, None], chol)[:, 0]
                if float(step.norm()) <= config.xtol * (float(theta.norm()) + config.xtol):
                    reason = "step"
                    break
                trial = theta + step
                r_trial = residuals(trial).detach().reshape(-1)
                evaluations += 1
                loss_trial = _loss(r_trial, w)
                if math.isfinite(loss_trial) and loss_trial < loss:
                    accepted = True
                    break
            mu *= config.mu_increase
            if mu > config.mu_max:
                reason = "damping"
                break
        if not accepted:
            break
        decrease = loss - loss_trial
        theta, r, loss = trial, r_trial, loss_trial
        mu = max(mu / config.mu_decrease, config.mu_min)
        if decrease <= config.ftol * (loss + decrease):
            reason = "loss"
            break
    return LMResult(
        params=theta,
        loss=loss,
        initial_loss=initial,
        iterations=iterations,
        evaluations=evaluations,
        reason=reason,
        mu=mu,
    )


def flat_parameters(module: torch.nn.Module) -> torch.Tensor:
    """The parameters of ``module`` concatenated into one ``(P,)`` float64 tensor (a copy)."""
    return torch.cat([p.detach().reshape(-1) for p in module.parameters()]).to(torch.float64)


def _unflatten(module: torch.nn.Module) -> Callable[[torch.Tensor], dict[str, torch.Tensor]]:
    names, shapes = zip(*[(n, p.shape) for n, p in module.named_parameters()], strict=True)
    sizes = [math.prod(s) for s in shapes]

    def unflatten(theta: torch.Tensor) -> dict[str, torch.Tensor]:
        parts = torch.split(theta, sizes)
        return {n: part.view(s) for n, part, s in zip(names, parts, shapes, strict=True)}

    return unflatten


def fit_module(
    module: torch.nn.Module,
    x: torch.Tensor,
    y: torch.Tensor,
    weights: torch.Tensor | None = None,
    config: LMConfig | None = None,
) -> LMResult:
    """Fit the parameters of a scalar-output module by weighted least squares, in place.

    Parameters
    ----------
    module : torch.nn.Module
        Maps ``(N, F)`` inputs to ``(N, 1)`` or ``(N,)`` outputs; float64 parameters. Its
        parameters are overwritten with the result.
    x : (N, F) float64 tensor
    y : (N,) float64 tensor
        Targets.
    weights : (N,) float64 tensor, optional
        Non-negative sample weights.
    config : LMConfig, optional

    Returns
    -------
    LMResult
        With ``params`` the flattened fitted parameters, in ``module.parameters()`` order.
    """
    unflatten = _unflatten(module)
    y = y.reshape(-1)

    def predict_one(theta: torch.Tensor, xi: torch.Tensor) -> torch.Tensor:
        return functional_call(module, unflatten(theta), (xi.unsqueeze(0),)).reshape(())

    def residuals(theta: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            return functional_call(module, unflatten(theta), (x,)).reshape(-1) - y

    per_sample = vmap(jacrev(predict_one), in_dims=(None, 0))
    result = levenberg_marquardt(
        residuals,
        flat_parameters(module),
        weights,
        jacobian=lambda theta: per_sample(theta, x),
        config=config,
    )
    with torch.no_grad():
        for p, value in zip(module.parameters(), unflatten(result.params).values(), strict=True):
            p.copy_(value)
    return result
