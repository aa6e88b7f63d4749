"""The registry of baselines: cost functions scored beside the learned models, one name each.

A baseline is made from the experiment's configuration and its *training* data, and is then
evaluated exactly like a model (:func:`learch.evaluation.evaluate.evaluate_model`), so it only
needs a ``cell_size`` (m) and ``world_cost(world) -> (R, C)`` (:class:`CostFunction`).

Registered here:

- ``"shortest"``: cost 1 everywhere, so the planner returns a shortest 8-connected path;
- ``"true-cost"``: the expert's own hidden cost (impassable cells included), the oracle: below 1
  on the precision metrics only through ties between equally cheap paths, or a noisy expert;
- ``"<space>-supervised"`` for every feature space: ``exp`` of an MLP (5 tanh units, fitted by
  Levenberg-Marquardt as inside LEARCH) fitted straight to log true cost on the training
  worlds' passable cells, its features slope coded as the models' (the experiment's
  ``slope_scale``). It sees the hidden cost LEARCH never sees, so it shows what a feature
  space can express when the learning problem is taken out of the way.

A new method is one :func:`register_baseline` call; naming it in
:attr:`learch.experiment.config.ExperimentConfig.baselines` runs it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from learch.errors import InputError
from learch.names import FEATURE_SPACES, SLOPE_SCALE

SHORTEST = "shortest"
"""Name of the naive baseline: uniform cost, i.e. the shortest 8-connected path."""
TRUE_COST = "true-cost"
"""Name of the oracle: the hidden true cost itself."""


class CostFunction(Protocol):
    """What :func:`learch.evaluation.evaluate.evaluate_model` scores: a model or a baseline."""

    cell_size: float
    """Planning cell edge, metres."""

    def world_cost(self, world: Any) -> Any:
        """The ``(R, C)`` cost map of ``world`` at :attr:`cell_size`."""


BaselineFactory = Callable[[Any, Sequence[Any], Sequence[Any]], CostFunction]
"""``make(config, train_worlds, train_demos)``: one baseline, fitted on the training data."""


@dataclass(frozen=True)
class Baseline:
    """One entry of :data:`BASELINES`."""

    name: str
    """The name of its metrics everywhere (``metrics.json``, reports, tables)."""
    make: BaselineFactory
    """Makes the cost function from the configuration and the training worlds and demos."""
    description: str
    """One line on what it is."""


BASELINES: dict[str, Baseline] = {}
"""Every registered baseline, by name, in registration order."""


def register_baseline(name: str, make: BaselineFactory, description: str) -> Baseline:
    """Add a baseline to :data:`BASELINES`; a name can be registered once.

    Raises
    ------
    InputError
        If ``name`` is empty, has a space, or is already registered.
    """
    if not isinstance(name, str) or not name or " " in name:
        raise InputError(f"baseline name must be a non-empty string without spaces, got {name!r}")
    if name in BASELINES:
        raise InputError(f"baseline {name!r} is already registered")
    BASELINES[name] = Baseline(name, make, description)
    return BASELINES[name]


def make_baselines(config: Any, worlds: Sequence[Any], demos: Sequence[Any]) -> dict:
    """The baselines of ``config.baselines``, by name and in that order, made on the training
    ``worlds`` and ``demos``."""
    return {name: BASELINES[name].make(config, worlds, demos) for name in config.baselines}


class ShortestPath:
    """Baseline: cost 1 everywhere, so the planner returns a shortest path."""

    name = SHORTEST

    def __init__(self, cell_size: float) -> None:
        self.cell_size = cell_size

    def world_cost(self, world: Any) -> Any:
        """Ones on the ``(R, C)`` grid of ``world``."""
        import numpy as np

        from learch.terrain.truecost import true_cost

        return np.ones_like(true_cost(world, self.cell_size))


class TrueCost:
    """Baseline: the expert's own hidden cost (impassable cells included)."""

    name = TRUE_COST

    def __init__(self, cell_size: float, truth: Any = None) -> None:
        self.cell_size = cell_size
        self.truth = truth

    def world_cost(self, world: Any) -> Any:
        """The ``(R, C)`` true cost of ``world`` (inf where impassable)."""
        from learch.terrain.truecost import true_cost

        return true_cost(world, self.cell_size, self.truth)


def cell_samples(
    worlds: Sequence[Any],
    space: str,
    cell_size: float,
    truth: Any = None,
    slope_scale: str = SLOPE_SCALE,
) -> tuple[Any, Any]:
    """Features ``(N, F)`` (slope coded at ``slope_scale``) and log true cost ``(N,)`` of every
    passable cell of ``worlds``."""
    import numpy as np

    from learch.terrain.annotate import annotate
    from learch.terrain.features import compute_features, n_features
    from learch.terrain.truecost import true_cost

    xs, ys = [], []
    for w in worlds:
        a = annotate(w, cell_size, slope_scale=slope_scale)
        f = compute_features(a, space).reshape(-1, n_features(space))
        c = true_cost(w, cell_size, truth).ravel()
        keep = np.isfinite(c)
        xs.append(f[keep])
        ys.append(np.log(c[keep]))
    return np.concatenate(xs), np.concatenate(ys)


class SupervisedCost:
    """Baseline: ``exp`` of a regressor fitted straight to log true cost from one feature space,
    slope coded at ``slope_scale`` (made by :func:`fit_supervised`)."""

    def __init__(
        self,
        space: str,
        cell_size: float,
        normalizer: Any,
        regressor: Any,
        truth: Any = None,
        slope_scale: str = SLOPE_SCALE,
    ) -> None:
        self.name = f"{space}-supervised"
        self.space, self.cell_size, self.truth = space, cell_size, truth
        self.normalizer, self.regressor = normalizer, regressor
        self.slope_scale = slope_scale

    def world_cost(self, world: Any) -> Any:
        """The ``(R, C)`` predicted cost of ``world``."""
        import numpy as np

        from learch.terrain.annotate import annotate
        from learch.terrain.features import compute_features

        annotations = annotate(world, self.cell_size, slope_scale=self.slope_scale)
        f = compute_features(annotations, self.space)
        return np.exp(self.regressor.predict(self.normalizer.apply(f)))

    def r2(self, worlds: Sequence[Any]) -> float:
        """R² of the fit of log true cost over the passable cells of ``worlds``."""
        import numpy as np

        x, y = cell_samples(worlds, self.space, self.cell_size, self.truth, self.slope_scale)
        pred = self.regressor.predict(self.normalizer.apply(x))
        return float(1.0 - np.sum((y - pred) ** 2) / np.sum((y - y.mean()) ** 2))


def fit_supervised(
    config: Any, worlds: Sequence[Any], space: str, regressor: str = "mlp-lm"
) -> SupervisedCost:
    """Fit log true cost on the passable cells of ``worlds`` from ``space``'s features (slope
    coded at ``config.slope_scale``).

    The features are standardised on those cells (:class:`learch.terrain.features.Normalizer`);
    ``regressor`` is ``"mlp-lm"`` (an MLP of ``config.hidden`` tanh units) or ``"linear"``,
    seeded by ``config.seed``, every cell weighted 1.
    """
    import numpy as np

    from learch.learning.regressors import MLPConfig, make_regressor
    from learch.terrain.features import Normalizer, n_features

    if space not in FEATURE_SPACES:
        raise InputError(f"space must be one of {FEATURE_SPACES}, got {space!r}")
    x, y = cell_samples(worlds, space, config.cell_size, config.truth_model(), config.slope_scale)
    norm = Normalizer.fit([x[None]], space)
    mlp = MLPConfig(hidden=config.hidden) if regressor.startswith("mlp") else None
    reg = make_regressor(regressor, n_features(space), config=mlp, seed=config.seed)
    reg.fit(norm.apply(x), y, np.ones_like(y))
    return SupervisedCost(
        space, config.cell_size, norm, reg, config.truth_model(), config.slope_scale
    )


register_baseline(
    SHORTEST,
    lambda config, worlds, demos: ShortestPath(config.cell_size),
    "uniform cost: the shortest 8-connected path",
)
register_baseline(
    TRUE_COST,
    lambda config, worlds, demos: TrueCost(config.cell_size, config.truth_model()),
    "the hidden true cost, the expert's own (the oracle)",
)
for _space in FEATURE_SPACES:
    register_baseline(
        f"{_space}-supervised",
        lambda config, worlds, demos, space=_space: fit_supervised(config, worlds, space),
        f"an MLP fitted to log true cost from the {_space} features of the training cells",
    )
del _space
