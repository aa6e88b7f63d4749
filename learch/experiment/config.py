"""The settings of one experiment, validated where they are made (see :mod:`learch.experiment`).

This module stays free of numpy, torch and numba, so that the CLI can build its options from
:class:`ExperimentConfig` cheaply.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass
from typing import Any

from learch.checks import MAX_DEMOS, MAX_SAMPLES_PER_SIDE, check_length
from learch.errors import InputError
from learch.learning.config import check_hidden
from learch.names import (
    FEATURE_SOURCES,
    FEATURE_SPACES,
    FEEDBACK,
    METHODS,
    REGRESSORS,
    RULES,
    SLOPE_SCALE,
    SLOPE_SCALES,
    TRUTHS,
    WORLD_KINDS,
)

MAX_WORLDS = 500
"""Most worlds per split: the held-out world seeds start 500 above the training ones."""
WORLD_RESOLUTION = 0.5
"""Sample spacing of an experiment's worlds, metres (:func:`learch.world.generate.generate_world`'s
default)."""


def spread(total: int, parts: int) -> list[int]:
    """``total`` split into ``parts`` near-equal counts, the first ones larger.

    >>> spread(10, 3)
    [4, 3, 3]
    """
    return [total // parts + (i < total % parts) for i in range(parts)]


def _integer(value: Any) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _names(config: Any, field: str, allowed: tuple[str, ...]) -> None:
    """Check (and store as a tuple) a field holding distinct names among ``allowed``."""
    raw = getattr(config, field)
    value = (raw,) if isinstance(raw, str) else tuple(raw)
    if not value or any(v not in allowed for v in value) or len(set(value)) < len(value):
        raise InputError(
            f"{field} must name one or more distinct entries among {allowed}, got {value!r}"
        )
    object.__setattr__(config, field, value)


@dataclass(frozen=True)
class ExperimentConfig:
    """Everything an experiment depends on; the defaults are the full ``roughnav demo``'s.

    World and demonstration seeds derive from :attr:`seed` alone (the scheme is in
    :mod:`learch.experiment`). A cost model is trained per feature space and rule, and every
    model and baseline is scored on the same held-out demonstrations.
    """

    seed: int = 0
    """Seed of every random choice: worlds, demonstrations, training, bootstrap; >= 0."""
    size_m: float = 200.0
    """Edge of each square world, metres (the paper's 200 m)."""
    cell_size: float = 4.0
    """Edge of a planning cell, metres (the paper's 4 m)."""
    kind: str = "mixed"
    """World preset (see :data:`learch.names.WORLD_KINDS`)."""
    train_worlds: int = 2
    """Number of training worlds, 1 to 500."""
    test_worlds: int = 2
    """Number of held-out worlds, 1 to 500."""
    train_demos: int = 100
    """Training demonstrations, shared evenly over the training worlds."""
    test_demos: int = 100
    """Held-out demonstrations, shared evenly over the held-out worlds."""
    truth: str = "calibrated"
    """The hidden true cost the expert plans on and paths are scored against (see
    :data:`learch.names.TRUTHS`): ``calibrated`` from the robot's calibration,
    ``calibrated-footprint`` the same with hazards grown by the robot's footprint,
    ``calibrated-fine`` the same with rocks read from their solids and vegetation by how far the
    robot crawls, or ``handset``, the formula of earlier results."""
    calibration: str | None = None
    """The robot's calibration file (JSON) behind the calibrated truth; None for the bundled
    ``assets/husky_calibration.json``."""
    human_noise: bool = False
    """Give the expert human-like imperfection; off, demonstrations are exact true-cost optima.
    See :class:`learch.demonstrations.expert.ExpertNoise`."""
    min_separation_m: float | None = None
    """Least start-goal distance of a demonstration, metres; None: min(100 m, size_m / 2)."""
    features: tuple[str, ...] = ("hybrid", "geometric")
    """Feature spaces to train a cost model on (see :data:`learch.names.FEATURE_SPACES`)."""
    slope_scale: str = SLOPE_SCALE
    """How the annotator codes slope for every feature space, models and supervised baselines
    alike (see :data:`learch.names.SLOPE_SCALES`): ``robot``, the steepest sample slope in a
    cell, or ``cell``, its best-fit plane (the coding of earlier results)."""
    features_from: str = "annotated"
    """Where every world's per-cell entities come from (see :data:`learch.names.FEATURE_SOURCES`):
    ``annotated`` from the ground truth, or ``sensed``, coded from a sensor's returns by the
    ``annotator`` given to :func:`learch.experiment.run_experiment`. The demonstrations and the
    hidden true cost they are scored against stay the same either way."""
    rules: tuple[str, ...] = ("exponentiated",)
    """LEARCH update rules to train with, among ``paper`` and ``exponentiated``."""
    feedback: tuple[str, ...] = ("off",)
    """Train each model without physics feedback (``off``), with it (``on``), or both."""
    feedback_every: int = 5
    """LEARCH iterations between physics-feedback rounds, where ``feedback`` has ``on``."""
    feedback_drives: int = 12
    """Stretches driven per physics-feedback round."""
    iterations: int = 30
    """Most LEARCH iterations per model (early stopping may end sooner)."""
    methods: tuple[str, ...] = ("learch",)
    """Learners (see :data:`learch.names.METHODS`): ``learch`` trains the models of ``rules`` and
    ``feedback``; ``maxent`` adds one deep MaxEnt IRL model per feature space, named
    ``<space>-maxent`` (docs/formulation.md §8)."""
    maxent_steps: int = 50
    """Most Adam steps per MaxEnt model (early stopping may end sooner)."""
    regressor: str = "mlp-lm"
    """LEARCH's regressor (see :data:`learch.names.REGRESSORS`)."""
    hidden: tuple[int, ...] = (5,)
    """Units of each hidden layer of the MLP regressors."""
    baselines: tuple[str, ...] = ("shortest", "true-cost")
    """Baselines scored beside the models (see :data:`learch.experiment.baselines.BASELINES`)."""
    workers: int | None = None
    """Planner threads (and, in the demo, rollout processes); None uses every core."""

    def __post_init__(self) -> None:
        for name, low, high in (
            ("seed", 0, None),
            ("train_worlds", 1, MAX_WORLDS),
            ("test_worlds", 1, MAX_WORLDS),
            ("train_demos", 1, None),
            ("test_demos", 1, None),
            ("iterations", 1, None),
            ("maxent_steps", 1, None),
            ("feedback_every", 1, None),
            ("feedback_drives", 1, None),
        ):
            value = getattr(self, name)
            if not _integer(value) or value < low or (high is not None and value > high):
                bounds = f"in [{low}, {high}]" if high is not None else f">= {low}"
                raise InputError(f"{name} must be an integer {bounds}, got {value!r}")
            object.__setattr__(self, name, int(value))
        for name in ("train_demos", "test_demos"):
            if getattr(self, name) > MAX_DEMOS:
                raise InputError(
                    f"{name} must be at most {MAX_DEMOS} (learch.checks.MAX_DEMOS), got "
                    f"{getattr(self, name)}"
                )
        for name in ("size_m", "cell_size"):
            object.__setattr__(self, name, check_length(getattr(self, name), name))
        if self.size_m / WORLD_RESOLUTION > MAX_SAMPLES_PER_SIDE:
            raise InputError(
                f"size_m must be at most {MAX_SAMPLES_PER_SIDE * WORLD_RESOLUTION:g} m "
                f"({MAX_SAMPLES_PER_SIDE} samples of {WORLD_RESOLUTION} m), got {self.size_m:g}"
            )
        if self.cell_size > self.size_m:
            raise InputError(
                f"cell_size must be at most size_m = {self.size_m:g} m, got {self.cell_size:g}"
            )
        if self.min_separation_m is not None and not (
            _number(self.min_separation_m) and self.min_separation_m >= 0
        ):
            raise InputError(
                f"min_separation_m must be None or a finite number >= 0 m, got "
                f"{self.min_separation_m!r}"
            )
        if self.truth not in TRUTHS:
            raise InputError(f"truth must be one of {TRUTHS}, got {self.truth!r}")
        if self.calibration is not None and not (
            isinstance(self.calibration, str) and self.calibration
        ):
            raise InputError(f"calibration must be a file name or None, got {self.calibration!r}")
        if self.features_from not in FEATURE_SOURCES:
            raise InputError(
                f"features_from must be one of {FEATURE_SOURCES}, got {self.features_from!r}"
            )
        if self.features_from == "sensed" and any(
            b.endswith("-supervised") for b in self.baselines
        ):
            raise InputError(
                "the supervised baselines fit annotated features; leave them out with "
                "features_from='sensed'"
            )
        if self.slope_scale not in SLOPE_SCALES:
            raise InputError(f"slope_scale must be one of {SLOPE_SCALES}, got {self.slope_scale!r}")
        if self.kind not in WORLD_KINDS:
            raise InputError(f"kind must be one of {WORLD_KINDS}, got {self.kind!r}")
        if self.regressor not in REGRESSORS:
            raise InputError(f"regressor must be one of {REGRESSORS}, got {self.regressor!r}")
        hidden = (self.hidden,) if _integer(self.hidden) else self.hidden
        object.__setattr__(self, "hidden", check_hidden(hidden))
        if self.workers is not None and (not _integer(self.workers) or self.workers < 1):
            raise InputError(f"workers must be None or an integer >= 1, got {self.workers!r}")
        from learch.experiment.baselines import BASELINES

        _names(self, "features", FEATURE_SPACES)
        _names(self, "rules", RULES)
        _names(self, "feedback", FEEDBACK)
        _names(self, "methods", METHODS)
        _names(self, "baselines", tuple(BASELINES))
        names = [m[0] for m in self.models()] + [m[0] for m in self.maxent_models()]
        taken = sorted(set(names) & set(self.baselines))
        if taken:
            raise InputError(f"baselines {taken} have the names of models; rename the baseline")

    @property
    def separation_m(self) -> float:
        """The least start-goal distance of a demonstration, metres (None resolved)."""
        if self.min_separation_m is not None:
            return float(self.min_separation_m)
        return min(100.0, 0.5 * self.size_m)

    def truth_model(self) -> Any:
        """The true cost of :attr:`truth` (its calibration read and checked), for
        :func:`learch.terrain.truecost.true_cost`."""
        from learch.terrain.truecost import truth_named

        return truth_named(self.truth, self.calibration)

    def model_name(self, space: str, rule: str, feedback: bool = False) -> str:
        """The name of the model of ``space`` and ``rule``: the space alone when one rule runs;
        ``+physics`` appended when it trains with physics feedback.

        >>> ExperimentConfig(rules=("paper", "exponentiated")).model_name("hybrid", "paper", True)
        'hybrid-paper+physics'
        """
        name = space if len(self.rules) == 1 else f"{space}-{rule}"
        return f"{name}+physics" if feedback else name

    def models(self) -> list[tuple[str, str, str, bool]]:
        """``(name, feature space, rule, physics feedback)`` of every LEARCH model to train: rule
        by rule, without feedback first (none unless ``methods`` has ``learch``)."""
        if "learch" not in self.methods:
            return []
        return [
            (self.model_name(s, r, f == "on"), s, r, f == "on")
            for r in self.rules
            for f in self.feedback
            for s in self.features
        ]

    def maxent_models(self) -> list[tuple[str, str]]:
        """``(name, feature space)`` of every MaxEnt model to train (none unless ``methods`` has
        ``maxent``).

        >>> ExperimentConfig(methods=("learch", "maxent")).maxent_models()
        [('hybrid-maxent', 'hybrid'), ('geometric-maxent', 'geometric')]
        """
        if "maxent" not in self.methods:
            return []
        return [(f"{s}-maxent", s) for s in self.features]

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe settings (tuples as lists)."""
        out = dataclasses.asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in out.items()}


def _number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)
