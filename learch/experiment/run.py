"""Training and evaluation of an experiment, and :func:`run_experiment`, which runs it all."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from learch.errors import InputError
from learch.experiment.baselines import make_baselines
from learch.experiment.config import ExperimentConfig
from learch.experiment.data import make_demos, make_worlds
from learch.experiment.timing import StageClock

log = logging.getLogger(__name__)

STAGES = ("worlds", "demos", "train", "evaluate")
"""The stages of :func:`run_experiment`, in order (the names of its clock's laps)."""

Progress = Callable[[Sequence[Any], str], Iterable[Any]]
"""Wraps a stage's loop with a progress display: ``progress(items, description)``."""


def no_progress(items: Sequence[Any], desc: str) -> Sequence[Any]:
    """The :data:`Progress` that shows nothing."""
    return items


def feature_maps(
    config: ExperimentConfig, worlds: Sequence, space: str, coded: Mapping | None = None
) -> list:
    """The :class:`learch.learning.train.FeatureMap` of each of ``worlds`` on ``space``, slope
    coded at ``config.slope_scale``: annotated from the ground truth, or from ``coded`` (world
    id to its :class:`learch.terrain.annotate.Annotations`) where given."""
    from learch.learning.train import FeatureMap
    from learch.terrain.features import compute_features

    if coded is None:
        return [
            FeatureMap.from_world(w, space, config.cell_size, slope_scale=config.slope_scale)
            for w in worlds
        ]
    return [
        FeatureMap(
            w.world_id,
            compute_features(coded[w.world_id], space),
            config.cell_size,
            w.origin,
            config.slope_scale,
        )
        for w in worlds
    ]


class CodedCost:
    """A cost model seen through annotations made beforehand (sensed ones, say):
    ``world_cost(world)`` prices ``coded[world.world_id]`` with the model, which is all
    :func:`learch.evaluation.evaluate.evaluate_model` asks of a cost function.

    Parameters
    ----------
    model : learch.learning.costmodel.CostModel
    coded : mapping
        World id to its :class:`learch.terrain.annotate.Annotations` (the model's cell size and
        slope coding).
    """

    def __init__(self, model: Any, coded: Mapping):
        self.model, self.coded = model, coded
        self.cell_size = model.cell_size

    def world_cost(self, world: Any) -> Any:
        """The ``(R, C)`` cost map of ``world``'s annotations in ``coded``."""
        try:
            annotations = self.coded[world.world_id]
        except KeyError:
            raise InputError(f"no coded annotations for world {world.world_id!r}") from None
        return self.model.annotations_cost(annotations)


def train_model(
    config: ExperimentConfig,
    space: str,
    rule: str,
    maps: Sequence,
    demos: Sequence,
    folder: Path | None = None,
    drive=None,
):
    """One LEARCH cost model of ``space`` and ``rule`` on the training ``maps`` and ``demos``.

    The regressor, its hidden layers, the iteration cap, the seed, the planner threads and the
    slope coding come from ``config``; every other setting is
    :class:`learch.learning.train.TrainConfig`'s default. With ``folder``, training checkpoints
    to ``folder/checkpoint.safetensors`` and the model is saved in ``folder`` (created if
    needed). With ``drive`` (:data:`learch.learning.feedback.Drive`), it trains with physics
    feedback every ``config.feedback_every`` iterations, ``config.feedback_drives`` drives each.

    Returns
    -------
    learch.learning.costmodel.CostModel
    """
    from learch.learning.regressors import MLPConfig
    from learch.learning.train import TrainConfig, train

    settings = TrainConfig(
        features=space,
        rule=rule,
        regressor=config.regressor,
        mlp=MLPConfig(hidden=config.hidden),
        iterations=config.iterations,
        seed=config.seed,
        workers=config.workers,
        feedback_every=config.feedback_every if drive is not None else 0,
        feedback_drives=config.feedback_drives,
        slope_scale=config.slope_scale,
    )
    if folder is None:
        return train(maps, demos, settings, drive=drive)
    folder.mkdir(parents=True, exist_ok=True)
    ckpt = folder / "checkpoint.safetensors"
    model = train(maps, demos, settings, checkpoint=ckpt, drive=drive)
    model.save(folder)
    return model


def train_maxent_model(
    config: ExperimentConfig,
    space: str,
    maps: Sequence,
    demos: Sequence,
    folder: Path | None = None,
):
    """One deep MaxEnt IRL cost model of ``space`` (:func:`learch.learning.maxent.train_maxent`)
    on the training ``maps`` and ``demos``.

    The MLP's hidden layers, the step cap (``config.maxent_steps``), the seed and the slope
    coding come from ``config``; every other setting is the default of
    :class:`learch.learning.config.TrainConfig` and :class:`~learch.learning.config.MaxEntConfig`
    (the validation split is LEARCH's). With ``folder`` the model is saved there.

    Returns
    -------
    learch.learning.costmodel.CostModel
    """
    from learch.learning.config import MaxEntConfig, MLPConfig, TrainConfig
    from learch.learning.maxent import train_maxent

    settings = TrainConfig(
        method="maxent",
        features=space,
        mlp=MLPConfig(hidden=config.hidden),
        seed=config.seed,
        workers=config.workers,
        slope_scale=config.slope_scale,
        maxent=MaxEntConfig(steps=config.maxent_steps),
    )
    model = train_maxent(maps, demos, settings)
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
        model.save(folder)
    return model


def evaluate_all(
    config: ExperimentConfig,
    cost_functions: Mapping[str, Any],
    worlds: Sequence,
    demos: Sequence,
    progress: Progress | None = None,
) -> dict:
    """Each of ``cost_functions`` (models and baselines alike) through
    :func:`learch.evaluation.evaluate.evaluate_model` on the held-out ``worlds`` and ``demos``,
    bootstrap seeded by ``config.seed``; by name, in the order given."""
    from learch.evaluation.evaluate import evaluate_model

    progress = progress or no_progress
    return {
        name: evaluate_model(
            cost_functions[name],
            worlds,
            demos,
            seed=config.seed,
            workers=config.workers,
            truth=config.truth_model(),
        )
        for name in progress(list(cost_functions), "evaluate")
    }


@dataclass(frozen=True, eq=False)
class ExperimentResult:
    """Everything :func:`run_experiment` made."""

    config: ExperimentConfig
    """The configuration it ran."""
    train_worlds: list
    """The training worlds (:func:`learch.experiment.data.make_worlds`)."""
    test_worlds: list
    """The held-out worlds."""
    train_demos: list
    """The training demonstrations (:func:`learch.experiment.data.make_demos`)."""
    test_demos: list
    """The held-out demonstrations."""
    models: dict
    """Model name (:meth:`ExperimentConfig.model_name`) to its trained ``CostModel``."""
    baselines: dict
    """Baseline name to its cost function (:func:`learch.experiment.baselines.make_baselines`)."""
    evaluations: dict
    """Name to its ``ModelEvaluation`` on the held-out demos: the models, then the baselines."""
    train_seconds: dict
    """Model name to its training's wall time, seconds (not deterministic)."""

    @property
    def true_costs(self) -> dict:
        """Held-out world id to its ``(R, C)`` true cost."""
        return next(iter(self.evaluations.values())).true_costs

    def learning(self) -> dict:
        """Name to the summary of each metric (``metrics["summary"]`` of its evaluation)."""
        return {name: ev.metrics["summary"] for name, ev in self.evaluations.items()}

    def impassable_paths(self) -> dict:
        """Name to its planned paths through truly impassable cells
        (:meth:`learch.evaluation.evaluate.ModelEvaluation.impassable_paths`)."""
        return {name: ev.impassable_paths() for name, ev in self.evaluations.items()}

    def no_path(self) -> dict:
        """Name to the number of held-out demonstrations it found no path for."""
        return {name: ev.no_path for name, ev in self.evaluations.items()}

    def training(self) -> dict:
        """Per model: iterations, terms kept, stop reason, the history without its wall times
        and, with physics feedback, its negative examples."""
        return {
            name: {
                "iterations": len(m.history),
                "terms": m.n_terms,
                "stop_reason": m.training.get("stop_reason"),
                "history": [
                    {k: v for k, v in r.items() if k not in ("seconds", "drive_seconds")}
                    for r in m.history
                ],
                **(
                    {"negatives": m.training["feedback"]["negatives"]}
                    if "feedback" in m.training
                    else {}
                ),
            }
            for name, m in self.models.items()
        }


def run_experiment(
    config: ExperimentConfig,
    models_folder: Path | None = None,
    progress: Progress | None = None,
    clock: StageClock | None = None,
    drive_factory: Callable[[Sequence], Any] | None = None,
    annotator: Callable[[Any], Any] | None = None,
) -> ExperimentResult:
    """Make the worlds and demonstrations, train every model (LEARCH's, then MaxEnt's), make the
    baselines, evaluate all.

    Parameters
    ----------
    config : ExperimentConfig
    models_folder : Path, optional
        Where each model is saved (``models_folder/<name>/``, with its training checkpoint);
        None keeps them in memory only.
    progress : callable, optional
        ``progress(items, description)`` wraps the training and the evaluation loops.
    clock : StageClock, optional
        Lapped at the end of each of :data:`STAGES`; the baselines are made in ``train``.
    drive_factory : callable, optional
        ``drive_factory(train_worlds)`` gives the drive function of physics feedback
        (``sim.feedback.physics_drive``); needed when ``config.feedback`` has ``on``.
    annotator : callable, optional
        ``annotator(world)`` gives the world's :class:`learch.terrain.annotate.Annotations` on
        ``config.cell_size`` and ``config.slope_scale`` (``sim.lidar.sensed_annotations``: an
        aerial survey, coded); needed when ``config.features_from`` is ``sensed``. Every
        training and held-out world is coded once, in the ``worlds`` stage, and models are
        trained and evaluated on those codes.

    Returns
    -------
    ExperimentResult
    """
    progress = progress or no_progress
    clock = clock or StageClock()
    if "on" in config.feedback and drive_factory is None:
        raise InputError("physics feedback needs a drive function (it drives in MuJoCo)")
    if config.features_from == "sensed" and annotator is None:
        raise InputError("sensed features need a sensing function (a LiDAR survey in MuJoCo)")
    config.truth_model()  # a bad calibration file is refused before any work
    train_worlds, test_worlds = make_worlds(config, "train"), make_worlds(config, "test")
    coded = None
    if config.features_from == "sensed":
        coded = {w.world_id: annotator(w) for w in progress([*train_worlds, *test_worlds], "sense")}
    clock.lap("worlds")
    train_demos = make_demos(config, "train", train_worlds)
    test_demos = make_demos(config, "test", test_worlds)
    clock.lap("demos")

    maps: dict[str, list] = {}
    models, seconds = {}, {}
    drive = drive_factory(train_worlds) if "on" in config.feedback else None
    for name, space, rule, feedback in progress(config.models(), "train"):
        if space not in maps:
            maps[space] = feature_maps(config, train_worlds, space, coded)
        folder = None if models_folder is None else Path(models_folder) / name
        started = time.perf_counter()
        models[name] = train_model(
            config, space, rule, maps[space], train_demos, folder, drive if feedback else None
        )
        seconds[name] = time.perf_counter() - started
        log.info("%s: %d iterations in %.1f s", name, len(models[name].history), seconds[name])
    for name, space in progress(config.maxent_models(), "train maxent"):
        if space not in maps:
            maps[space] = feature_maps(config, train_worlds, space, coded)
        folder = None if models_folder is None else Path(models_folder) / name
        started = time.perf_counter()
        models[name] = train_maxent_model(config, space, maps[space], train_demos, folder)
        seconds[name] = time.perf_counter() - started
        log.info("%s: %d steps in %.1f s", name, len(models[name].history), seconds[name])
    baselines = make_baselines(config, train_worlds, train_demos)
    clock.lap("train")

    scored = models if coded is None else {n: CodedCost(m, coded) for n, m in models.items()}
    evaluations = evaluate_all(config, {**scored, **baselines}, test_worlds, test_demos, progress)
    clock.lap("evaluate")
    return ExperimentResult(
        config,
        train_worlds,
        test_worlds,
        train_demos,
        test_demos,
        models,
        baselines,
        evaluations,
        seconds,
    )
