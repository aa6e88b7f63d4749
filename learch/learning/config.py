"""The settings of learning: LEARCH (:class:`TrainConfig`), its MLP regressors
(:class:`MLPConfig`), their Levenberg–Marquardt fits (:class:`LMConfig`) and MaxEnt IRL
(:class:`MaxEntConfig`, nested in :class:`TrainConfig` and chosen by its ``method``).

This module imports neither torch nor numba, so the CLI generates its options from these
configs without loading them (``roughnav --help`` stays fast).

>>> TrainConfig(features="geometric").mlp.hidden
(5,)
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from learch.checks import (
    MAX_HIDDEN_LAYERS,
    MAX_HIDDEN_UNITS,
    check_finite,
    check_integer,
    shown,
)
from learch.errors import FormatError, InputError
from learch.names import (
    ACTIVATIONS,
    FEATURE_SPACES,
    METHODS,
    REGRESSORS,
    RULES,
    SLOPE_SCALE,
    SLOPE_SCALES,
)

__all__ = ["LMConfig", "MLPConfig", "MaxEntConfig", "TrainConfig", "check_hidden"]


def check_hidden(hidden: object) -> tuple[int, ...]:
    """The hidden-layer widths of an MLP: one to :data:`learch.checks.MAX_HIDDEN_LAYERS`
    integers in ``[1, MAX_HIDDEN_UNITS]``, refused before any layer is allocated.

    >>> check_hidden([5, 3])
    (5, 3)
    """
    message = f"hidden must be one or more integers >= 1, got {shown(hidden)}"
    if isinstance(hidden, str | bytes | dict | set) or not hasattr(hidden, "__len__"):
        raise InputError(message)
    try:
        widths = tuple(check_integer(h, "hidden") for h in hidden)
    except InputError:
        raise InputError(message) from None
    if not widths or min(widths) < 1:
        raise InputError(message)
    if len(widths) > MAX_HIDDEN_LAYERS or max(widths) > MAX_HIDDEN_UNITS:
        raise InputError(
            f"hidden must be at most {MAX_HIDDEN_LAYERS} layers of at most {MAX_HIDDEN_UNITS} "
            f"units each, got {len(widths)} layers of up to {max(widths)}"
        )
    return widths


def _set_integers(obj: Any, owner: str, lows: tuple[tuple[str, int], ...]) -> None:
    """Check that each named field of the frozen dataclass ``obj`` is an integer of at least its
    low bound, and store it as an ``int``; the message names ``owner.field``."""
    for name, low in lows:
        value = getattr(obj, name)
        try:
            ok = check_integer(value, name) >= low
        except InputError:
            ok = False
        if not ok:
            raise InputError(f"{owner}.{name} must be an integer >= {low}, got {value!r}")
        object.__setattr__(obj, name, int(value))


@dataclass(frozen=True)
class LMConfig:
    """Settings of :func:`learch.learning.lm.levenberg_marquardt`; the defaults suit small MLPs
    on normalised data."""

    max_iterations: int = 100
    """Cap on the number of Jacobian evaluations (outer iterations), >= 1."""
    mu_init: float = 1e-3
    """Initial damping μ, > 0 (dimensionless: it scales ``diag(JᵀWJ)``)."""
    mu_increase: float = 10.0
    """Factor by which μ grows after a failed step, > 1."""
    mu_decrease: float = 10.0
    """Divisor by which μ shrinks after a successful step, > 1."""
    mu_min: float = 1e-12
    """Lower bound on μ, > 0."""
    mu_max: float = 1e12
    """μ above this ends the run with reason ``"damping"``."""
    gtol: float = 1e-10
    """Stop when ``‖JᵀWr‖_∞ <= gtol`` (units of the loss per unit parameter), >= 0."""
    xtol: float = 1e-10
    """Stop when ``‖δ‖₂ <= xtol (‖θ‖₂ + xtol)``, >= 0."""
    ftol: float = 1e-10
    """Stop when an accepted step lowers the loss by less than ``ftol`` of it, >= 0."""
    diag_floor: float = 1e-12
    """Floor of the damping diagonal, relative to its largest entry, > 0."""

    def __post_init__(self) -> None:
        if check_integer(self.max_iterations, "max_iterations") < 1:
            raise InputError(f"max_iterations must be an integer >= 1, got {self.max_iterations!r}")
        for name in ("mu_init", "mu_min", "diag_floor"):
            value = getattr(self, name)
            if not check_finite(value, name) > 0:
                raise InputError(f"{name} must be a finite number > 0, got {value!r}")
        for name in ("mu_increase", "mu_decrease"):
            value = getattr(self, name)
            if not check_finite(value, name) > 1:
                raise InputError(f"{name} must be a finite number > 1, got {value!r}")
        if isinstance(self.mu_max, bool) or not (
            isinstance(self.mu_max, int | float) and self.mu_max > self.mu_min
        ):
            raise InputError(f"mu_max must be > mu_min={self.mu_min!r}, got {self.mu_max!r}")
        for name in ("gtol", "xtol", "ftol"):
            value = getattr(self, name)
            if not check_finite(value, name) >= 0:
                raise InputError(f"{name} must be a finite number >= 0, got {value!r}")


@dataclass(frozen=True)
class MLPConfig:
    """Architecture and training settings of :class:`learch.learning.regressors.MLPRegressor`."""

    hidden: tuple[int, ...] = (5,)
    """Units of each hidden layer; the paper's scale is one small layer."""
    activation: str = "tanh"
    """Hidden nonlinearity, one of :data:`learch.names.ACTIVATIONS`."""
    lm: LMConfig = field(default_factory=lambda: LMConfig(max_iterations=20))
    """Levenberg–Marquardt settings (trainer ``"lm"``); 20 iterations, since one
    functional-gradient step needs only a rough fit."""
    adam_lr: float = 0.02
    """Adam learning rate (trainer ``"adam"``), > 0."""
    adam_epochs: int = 300
    """Full-batch Adam steps (trainer ``"adam"``), >= 1."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "hidden", check_hidden(self.hidden))
        if not isinstance(self.activation, str) or self.activation not in ACTIVATIONS:
            raise InputError(f"activation must be one of {ACTIVATIONS}, got {self.activation!r}")
        if not isinstance(self.lm, LMConfig):
            raise InputError(f"lm must be an LMConfig, got {self.lm!r}")
        if not check_finite(self.adam_lr, "adam_lr") > 0:
            raise InputError(f"adam_lr must be a finite number > 0, got {self.adam_lr!r}")
        if check_integer(self.adam_epochs, "adam_epochs") < 1:
            raise InputError(f"adam_epochs must be an integer >= 1, got {self.adam_epochs!r}")

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict; :meth:`from_dict` inverts it."""
        out = dataclasses.asdict(self)
        out["hidden"] = list(self.hidden)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> MLPConfig:
        """Rebuild from :meth:`to_dict`; unknown or bad fields raise :class:`FormatError`."""
        if not isinstance(data, dict) or not isinstance(data.get("lm"), dict):
            raise FormatError(f"bad MLP config {shown(data)}: must be an object with an object lm")
        try:
            data = dict(data)
            data["lm"] = LMConfig(**data["lm"])
            return cls(**data)
        except (KeyError, TypeError, InputError) as exc:
            raise FormatError(f"bad MLP config {shown(data)}: {exc}") from None


@dataclass(frozen=True)
class MaxEntConfig:
    """Settings of deep MaxEnt IRL (:func:`learch.learning.maxent.train_maxent`): full-batch or
    minibatch Adam on the mean negative log-likelihood of the training demonstrations, early
    stopping on that of the validation demonstrations.

    >>> MaxEntConfig().batch
    16
    """

    steps: int = 50
    """Cap on Adam steps, >= 1."""
    batch: int | None = 16
    """Training demonstrations per step, >= 1 (a seeded reshuffle every epoch); None: all."""
    learning_rate: float = 0.1
    """Adam's learning rate, > 0 (halved, the step undone, when a step makes the sum over walks
    diverge)."""
    validate_every: int = 10
    """Steps between measurements of the mean validation NLL, >= 1."""
    patience: int = 3
    """Validations without a new best before training stops, >= 1."""
    min_improvement: float = 1e-3
    """Least relative fall of the mean validation NLL that makes a new best, >= 0."""

    def __post_init__(self) -> None:
        _set_integers(self, "MaxEntConfig", (("steps", 1), ("validate_every", 1), ("patience", 1)))
        if self.batch is not None:
            try:
                ok = check_integer(self.batch, "batch") >= 1
            except InputError:
                ok = False
            if not ok:
                raise InputError(
                    f"MaxEntConfig.batch must be None or an integer >= 1, got {self.batch!r}"
                )
            object.__setattr__(self, "batch", int(self.batch))
        if not check_finite(self.learning_rate, "learning_rate") > 0:
            raise InputError(
                "MaxEntConfig.learning_rate must be a finite number > 0, got "
                f"{self.learning_rate!r}"
            )
        if not check_finite(self.min_improvement, "min_improvement") >= 0:
            raise InputError(
                "MaxEntConfig.min_improvement must be a finite number >= 0, got "
                f"{self.min_improvement!r}"
            )


@dataclass(frozen=True)
class TrainConfig:
    """Settings of :func:`learch.learning.train.train`; the defaults run and follow the paper's
    scale."""

    features: str = "hybrid"
    """Feature space, one of :data:`learch.terrain.features.FEATURE_SPACES`."""
    rule: str = "exponentiated"
    """Update rule, one of :data:`learch.learning.costmodel.RULES`."""
    regressor: str = "mlp-lm"
    """Regressor, one of :data:`learch.learning.regressors.REGRESSORS`."""
    mlp: MLPConfig = field(default_factory=MLPConfig)
    """Architecture and training of the MLP regressors."""
    iterations: int = 50
    """Cap on LEARCH iterations, >= 1."""
    step_size: float = 0.5
    """η₀ > 0, the first step."""
    step_schedule: str = "inv_sqrt"
    """``"inv_sqrt"`` (η_t = η₀/√t) or ``"constant"`` (η_t = η₀)."""
    c0: float = 1.0
    """Base cost C₀ per metre, > 0."""
    margin: float = 0.25
    """Loss scale λ >= 0, cost per metre (compare with ``c0``)."""
    loss: str = "gaussian"
    """Loss field: ``"gaussian"`` (1 − exp(−½(d/σ)²)) or ``"binary"`` (0 on the path, 1 off)."""
    loss_sigma: float = 1.0
    """σ of the Gaussian loss field, cells, > 0."""
    validation_fraction: float = 0.2
    """Share of the demonstrations held out for early stopping, in [0, 1)."""
    patience: int = 10
    """Iterations without validation progress before stopping, >= 1."""
    min_improvement: float = 1e-3
    """Least rise of the early-stopping score (the smoothed mean validation precision within
    one cell) that counts, >= 0."""
    smoothing: int = 3
    """Early stopping scores each iteration by the mean validation precision within one cell of
    the last ``smoothing`` iterations (a trailing mean), >= 1; 1 scores each on its own."""
    min_terms: int = 3
    """Fewest terms the model keeps (all, if fewer iterations run), >= 0: the best iteration is
    sought from this one on, so training runs at least ``min_terms + patience`` iterations
    (within the cap); 0 lets the constant cost C₀ compete."""
    max_samples: int | None = 8000
    """Cap on the cells one regressor is fitted on (a seeded uniform subsample); None: all."""
    seed: int = 0
    """Seeds the validation split, the subsamples and every regressor's initial weights."""
    workers: int | None = None
    """Planner threads; None uses every core."""
    torch_threads: int = 1
    """Torch threads during training (the fits are small; one thread is fastest here)."""
    feedback_every: int = 0
    """Physics feedback (docs/formulation.md §6): every this many iterations the plans' stretches
    off their examples are driven, and failed drives become negative examples; 0 turns it off.
    It needs a drive function (``roughnav train`` and ``roughnav demo`` supply MuJoCo's)."""
    feedback_drives: int = 12
    """Most stretches driven per feedback round, >= 1."""
    feedback_cells: int = 6
    """Most cells of one feedback drive, >= 2: longer stretches are driven in pieces."""
    feedback_radius: float = 6.0
    """Radius r around a failed drive's end within which its stretch's cells become negatives,
    metres, > 0."""
    feedback_weight: float = 2.0
    """Factor w on the negatives' visitation in the functional gradient, > 0."""
    slope_scale: str = SLOPE_SCALE
    """Slope coding of the annotations the features come from: ``robot`` (the steepest sample
    slope in a cell) or ``cell`` (its best-fit plane, the coding of earlier results); every map
    trained on must be of it (:data:`learch.names.SLOPE_SCALES`)."""

    method: str = "learch"
    """Learner, one of :data:`learch.names.METHODS`: ``learch`` (§2) or ``maxent`` (deep MaxEnt
    IRL, §8, with the settings ``maxent``; it shares ``features``, the MLP's layers,
    ``validation_fraction``, ``seed``, ``torch_threads`` and ``slope_scale``, and ignores the
    rest)."""
    maxent: MaxEntConfig = field(default_factory=MaxEntConfig)
    """Settings of MaxEnt IRL (``method="maxent"``)."""

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise InputError(f"method must be one of {METHODS}, got {self.method!r}")
        if not isinstance(self.maxent, MaxEntConfig):
            raise InputError(f"maxent must be a MaxEntConfig, got {self.maxent!r}")
        if self.features not in FEATURE_SPACES:
            raise InputError(f"features must be one of {FEATURE_SPACES}, got {self.features!r}")
        if self.rule not in RULES:
            raise InputError(f"rule must be one of {RULES}, got {self.rule!r}")
        if self.regressor not in REGRESSORS:
            raise InputError(f"regressor must be one of {REGRESSORS}, got {self.regressor!r}")
        checks = [
            ("iterations", int(self.iterations) == self.iterations and self.iterations >= 1),
            ("step_size", math.isfinite(self.step_size) and self.step_size > 0),
            ("step_schedule", self.step_schedule in ("inv_sqrt", "constant")),
            ("c0", math.isfinite(self.c0) and self.c0 > 0),
            ("margin", math.isfinite(self.margin) and self.margin >= 0),
            ("loss", self.loss in ("gaussian", "binary")),
            ("loss_sigma", math.isfinite(self.loss_sigma) and self.loss_sigma > 0),
            ("validation_fraction", 0 <= self.validation_fraction < 1),
            ("patience", int(self.patience) == self.patience and self.patience >= 1),
            ("min_improvement", math.isfinite(self.min_improvement) and self.min_improvement >= 0),
            (
                "max_samples",
                self.max_samples is None or int(self.max_samples) == self.max_samples >= 1,
            ),
            ("seed", int(self.seed) == self.seed and self.seed >= 0),
            ("workers", self.workers is None or (int(self.workers) == self.workers > 0)),
            ("torch_threads", int(self.torch_threads) == self.torch_threads >= 1),
            ("feedback_every", int(self.feedback_every) == self.feedback_every >= 0),
            ("feedback_drives", int(self.feedback_drives) == self.feedback_drives >= 1),
            ("feedback_cells", int(self.feedback_cells) == self.feedback_cells >= 2),
            ("feedback_radius", math.isfinite(self.feedback_radius) and self.feedback_radius > 0),
            ("feedback_weight", math.isfinite(self.feedback_weight) and self.feedback_weight > 0),
        ]
        for name, ok in checks:
            if not ok:
                raise InputError(f"TrainConfig.{name} is out of range: {getattr(self, name)!r}")
        if self.slope_scale not in SLOPE_SCALES:
            raise InputError(
                f"TrainConfig.slope_scale must be one of {SLOPE_SCALES}, got {self.slope_scale!r}"
            )
        _set_integers(self, "TrainConfig", (("smoothing", 1), ("min_terms", 0)))

    def eta(self, t: int) -> float:
        """The step size η_t of iteration ``t >= 1``."""
        return self.step_size / math.sqrt(t) if self.step_schedule == "inv_sqrt" else self.step_size

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict; :meth:`from_dict` inverts it."""
        out = dataclasses.asdict(self)
        out["mlp"] = self.mlp.to_dict()
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        """Rebuild from :meth:`to_dict`; a dict without ``smoothing`` and ``min_terms`` (written
        before they existed) gets 1 and 0, the early stopping it was trained with, and one
        without ``method`` is LEARCH's."""
        data = {"smoothing": 1, "min_terms": 0, "method": "learch", **data}
        data["mlp"] = MLPConfig.from_dict(data["mlp"])
        data["maxent"] = MaxEntConfig(**data.get("maxent", {}))
        return cls(**data)
