"""The regressors LEARCH fits to functional gradients: an MLP (Levenberg–Marquardt or Adam) and
a linear baseline.

Every regressor maps normalised features ``X (N, F)`` to one value per sample and offers the
same interface:

- ``fit(X, y, w) -> FitReport``: weighted least squares, ``min Σ w (R(X) − y)²``;
- ``predict(X) -> (N,)`` float64;
- ``spec()`` (a JSON-able dict) and ``state_dict()`` (named float64 tensors), from which
  :func:`regressor_from_spec` rebuilds an identical regressor without any training data.

The output unit is ``"logistic"`` (values in (0, 1), the paper's LEARCH rule, whose negative
targets are clamped to 0) or ``"linear"`` (the exponentiated rule, signed targets). The linear
baseline cannot carry a logistic unit and still be solved exactly; with ``output="logistic"``
it is fitted by exact weighted least squares and its predictions are clipped to [0, 1], the
range of the unit it stands in for.

Weights are rescaled to sum to 1 inside ``fit``, so tolerances and learning rates do not depend
on the number of samples. All arithmetic is float64; initial weights come from a local
``torch.Generator`` seeded by the ``seed`` argument, so the same seed gives the same fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import torch

from learch.checks import MAX_HIDDEN_UNITS, check_count
from learch.errors import FormatError, InputError
from learch.learning.config import MLPConfig
from learch.learning.lm import fit_module
from learch.names import REGRESSORS

OUTPUTS = ("linear", "logistic")
"""Output units."""


@dataclass(frozen=True)
class FitReport:
    """What one ``fit`` did."""

    loss: float
    """Final weighted mean squared error ``Σ w r² / Σ w``."""
    initial_loss: float
    """The same at the initial parameters."""
    iterations: int
    """LM iterations or Adam epochs run (0 for the exact linear solve)."""
    reason: str
    """Why the fit stopped (an LM stop reason, ``"epochs"`` or ``"exact"``)."""


class Regressor(Protocol):
    """The interface every regressor offers (see the module docstring)."""

    n_features: int
    output: str

    def fit(self, x: np.ndarray, y: np.ndarray, w: np.ndarray) -> FitReport: ...

    def predict(self, x: np.ndarray) -> np.ndarray: ...

    def spec(self) -> dict[str, Any]: ...

    def state_dict(self) -> dict[str, torch.Tensor]: ...


def _check_output(output: str) -> str:
    if output not in OUTPUTS:
        raise InputError(f"output must be one of {OUTPUTS}, got {output!r}")
    return output


def _check_data(
    x: np.ndarray, y: np.ndarray, w: np.ndarray, n_features: int
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    w = np.asarray(w, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != n_features or x.shape[0] == 0:
        raise InputError(f"X must have shape (N >= 1, {n_features}), got {x.shape}")
    if y.shape != (x.shape[0],) or w.shape != (x.shape[0],):
        raise InputError(f"y and w must have shape ({x.shape[0]},), got {y.shape} and {w.shape}")
    if not (np.isfinite(x).all() and np.isfinite(y).all() and np.isfinite(w).all()):
        raise InputError("X, y and w must be finite")
    if (w < 0).any() or not w.sum() > 0:
        raise InputError("w must be >= 0 with a positive sum")
    return torch.from_numpy(x), torch.from_numpy(y), torch.from_numpy(w / w.sum())


def _as_input(x: np.ndarray, n_features: int) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim < 1 or x.shape[-1] != n_features:
        raise InputError(f"features must have shape (..., {n_features}), got {x.shape}")
    return x


class MLPRegressor:
    """A fully connected network ``F -> hidden... -> 1`` fitted by LM or Adam.

    Parameters
    ----------
    n_features : int
        Input width F.
    output : {"linear", "logistic"}
        Output unit.
    trainer : {"lm", "adam"}
        Levenberg–Marquardt (:mod:`learch.learning.lm`) or full-batch Adam.
    config : MLPConfig, optional
    seed : int
        Seeds the initial weights (uniform in ±1/√fan_in, as torch's default).

    Examples
    --------
    >>> x = np.linspace(-1, 1, 40)[:, None]
    >>> mlp = MLPRegressor(1, seed=0)
    >>> report = mlp.fit(x, np.tanh(2 * x[:, 0]), np.ones(40))
    >>> report.loss < 1e-6, mlp.predict(x).shape
    (True, (40,))
    """

    def __init__(
        self,
        n_features: int,
        output: str = "linear",
        trainer: str = "lm",
        config: MLPConfig | None = None,
        seed: int = 0,
    ) -> None:
        if int(n_features) != n_features or n_features < 1:
            raise InputError(f"n_features must be an integer >= 1, got {n_features!r}")
        if trainer not in ("lm", "adam"):
            raise InputError(f"trainer must be 'lm' or 'adam', got {trainer!r}")
        self.n_features = int(n_features)
        self.output = _check_output(output)
        self.trainer = trainer
        self.config = config or MLPConfig()
        act = torch.nn.Tanh if self.config.activation == "tanh" else torch.nn.Sigmoid
        layers: list[torch.nn.Module] = []
        width = self.n_features
        for h in self.config.hidden:
            layers += [torch.nn.Linear(width, h, dtype=torch.float64), act()]
            width = h
        layers.append(torch.nn.Linear(width, 1, dtype=torch.float64))
        if self.output == "logistic":
            layers.append(torch.nn.Sigmoid())
        self.net = torch.nn.Sequential(*layers)
        gen = torch.Generator().manual_seed(int(seed))
        with torch.no_grad():
            for layer in self.net:
                if isinstance(layer, torch.nn.Linear):
                    bound = 1.0 / math.sqrt(layer.in_features)
                    for p in (layer.weight, layer.bias):
                        p.copy_(torch.rand(p.shape, generator=gen, dtype=torch.float64))
                        p.mul_(2 * bound).sub_(bound)

    def fit(self, x: np.ndarray, y: np.ndarray, w: np.ndarray) -> FitReport:
        """Fit to ``(X (N, F), y (N,), w (N,))`` by weighted least squares; returns a report."""
        xt, yt, wt = _check_data(x, y, w, self.n_features)
        if self.trainer == "lm":
            res = fit_module(self.net, xt, yt, wt, self.config.lm)
            return FitReport(2 * res.loss, 2 * res.initial_loss, res.iterations, res.reason)
        opt = torch.optim.Adam(self.net.parameters(), lr=self.config.adam_lr)
        initial = None
        for _ in range(self.config.adam_epochs):
            opt.zero_grad()
            loss = torch.dot(wt, (self.net(xt).reshape(-1) - yt) ** 2)
            initial = float(loss.detach()) if initial is None else initial
            loss.backward()
            opt.step()
        with torch.no_grad():
            final = float(torch.dot(wt, (self.net(xt).reshape(-1) - yt) ** 2))
        return FitReport(final, float(initial), self.config.adam_epochs, "epochs")

    def predict(self, x: np.ndarray) -> np.ndarray:
        """``(..., F)`` features -> ``(...)`` float64 predictions."""
        x = _as_input(x, self.n_features)
        with torch.no_grad():
            out = self.net(torch.from_numpy(x.reshape(-1, self.n_features)))
        return out.numpy().reshape(x.shape[:-1])

    def spec(self) -> dict[str, Any]:
        """JSON-able description; with :meth:`state_dict` it rebuilds this regressor."""
        return {
            "kind": "mlp-lm" if self.trainer == "lm" else "mlp-adam",
            "n_features": self.n_features,
            "output": self.output,
            "mlp": self.config.to_dict(),
        }

    def state_dict(self) -> dict[str, torch.Tensor]:
        """Named float64 weight tensors (copies)."""
        return {k: v.detach().clone() for k, v in self.net.state_dict().items()}

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        """Load weights from :meth:`state_dict`; a shape or name mismatch is a FormatError.

        The mismatch is described in one line (the first tensor that differs), not in torch's
        multi-line report.
        """
        want = {k: tuple(v.shape) for k, v in self.net.state_dict().items()}
        got = {k: tuple(v.shape) for k, v in state.items()}
        missing = sorted(set(want) - set(got))
        extra = sorted(set(got) - set(want))
        if missing or extra:
            raise FormatError(
                f"MLP weights do not match its config (hidden {list(self.config.hidden)}): "
                f"missing tensors {missing}, unexpected tensors {extra}"
            )
        for key, shape in want.items():
            if got[key] != shape:
                raise FormatError(
                    f"MLP weights do not match its config (hidden {list(self.config.hidden)}): "
                    f"tensor {key} has shape {got[key]}, the config makes it {shape}"
                )
        self.net.load_state_dict({k: v.to(torch.float64) for k, v in state.items()})


class LinearRegressor:
    """An affine model ``R(F) = a·F + b``, MMP's linear cost, fitted exactly.

    The weighted least-squares problem is solved in closed form (``numpy.linalg.lstsq`` on the
    √w-scaled design, so a rank-deficient design gives the minimum-norm solution). With
    ``output="logistic"`` predictions are clipped to [0, 1].

    Examples
    --------
    >>> x = np.array([[0.0], [1.0], [2.0]])
    >>> lin = LinearRegressor(1)
    >>> lin.fit(x, np.array([1.0, 3.0, 5.0]), np.ones(3)).loss < 1e-24
    True
    >>> lin.predict(np.array([[3.0]])).round(9).tolist()
    [7.0]
    """

    def __init__(self, n_features: int, output: str = "linear", seed: int = 0) -> None:
        if int(n_features) != n_features or n_features < 1:
            raise InputError(f"n_features must be an integer >= 1, got {n_features!r}")
        self.n_features = int(n_features)
        self.output = _check_output(output)
        self.weight = np.zeros(self.n_features)
        self.bias = 0.0

    def fit(self, x: np.ndarray, y: np.ndarray, w: np.ndarray) -> FitReport:
        """Exact weighted least squares on ``(X (N, F), y (N,), w (N,))``."""
        xt, yt, wt = _check_data(x, y, w, self.n_features)
        xn, yn, wn = xt.numpy(), yt.numpy(), wt.numpy()
        initial = float(wn @ (self._raw(xn) - yn) ** 2)
        sw = np.sqrt(wn)
        design = np.hstack([xn, np.ones((len(xn), 1))]) * sw[:, None]
        coef, *_ = np.linalg.lstsq(design, yn * sw, rcond=None)
        self.weight, self.bias = coef[:-1].copy(), float(coef[-1])
        return FitReport(float(wn @ (self._raw(xn) - yn) ** 2), initial, 0, "exact")

    def _raw(self, x: np.ndarray) -> np.ndarray:
        return x @ self.weight + self.bias

    def predict(self, x: np.ndarray) -> np.ndarray:
        """``(..., F)`` features -> ``(...)`` float64 predictions."""
        out = self._raw(_as_input(x, self.n_features))
        return np.clip(out, 0.0, 1.0) if self.output == "logistic" else out

    def spec(self) -> dict[str, Any]:
        """JSON-able description; with :meth:`state_dict` it rebuilds this regressor."""
        return {"kind": "linear", "n_features": self.n_features, "output": self.output}

    def state_dict(self) -> dict[str, torch.Tensor]:
        """``{"weight": (F,), "bias": (1,)}`` float64 tensors."""
        return {
            "weight": torch.tensor(self.weight, dtype=torch.float64),
            "bias": torch.tensor([self.bias], dtype=torch.float64),
        }

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        """Load weights from :meth:`state_dict`; a shape or name mismatch is a FormatError."""
        try:
            weight = state["weight"].to(torch.float64).numpy()
            bias = state["bias"].to(torch.float64).numpy()
        except KeyError as exc:
            raise FormatError(f"linear weights lack the tensor {exc}") from None
        if weight.shape != (self.n_features,) or bias.shape != (1,):
            raise FormatError(
                f"linear weights must have shapes ({self.n_features},) and (1,), "
                f"got {weight.shape} and {bias.shape}"
            )
        self.weight, self.bias = weight.copy(), float(bias[0])


def make_regressor(
    kind: str,
    n_features: int,
    output: str = "linear",
    config: MLPConfig | None = None,
    seed: int = 0,
) -> MLPRegressor | LinearRegressor:
    """A fresh regressor of ``kind`` (one of :data:`REGRESSORS`).

    Examples
    --------
    >>> make_regressor("linear", 3).spec()
    {'kind': 'linear', 'n_features': 3, 'output': 'linear'}
    """
    if kind == "linear":
        return LinearRegressor(n_features, output=output, seed=seed)
    if kind in ("mlp-lm", "mlp-adam"):
        trainer = "lm" if kind == "mlp-lm" else "adam"
        return MLPRegressor(n_features, output=output, trainer=trainer, config=config, seed=seed)
    raise InputError(f"regressor must be one of {REGRESSORS}, got {kind!r}")


def regressor_from_spec(
    spec: dict[str, Any], state: dict[str, torch.Tensor]
) -> MLPRegressor | LinearRegressor:
    """Rebuild a regressor from its :meth:`spec` and :meth:`state_dict`.

    Raises
    ------
    FormatError
        If the spec is malformed or the weights do not fit it.
    """
    if not isinstance(spec, dict):
        raise FormatError(f"bad regressor spec: must be an object, got {spec!r}")
    try:
        kind, output = spec["kind"], spec["output"]
        n_features = check_count(spec["n_features"], "n_features", MAX_HIDDEN_UNITS)
        if not isinstance(kind, str) or kind not in REGRESSORS:
            raise InputError(f"kind must be one of {REGRESSORS}, got {kind!r}")
        if not isinstance(output, str):
            raise InputError(f"output must be one of {OUTPUTS}, got {output!r}")
        config = MLPConfig.from_dict(spec["mlp"]) if kind != "linear" else None
        reg = make_regressor(kind, n_features, output, config)
    except KeyError as exc:
        raise FormatError(f"bad regressor spec: field {exc} missing") from None
    except (TypeError, ValueError, OverflowError, RuntimeError) as exc:  # InputError too
        raise FormatError(f"bad regressor spec: {' '.join(str(exc).split())[:200]}") from None
    reg.load_state_dict(state)
    return reg
