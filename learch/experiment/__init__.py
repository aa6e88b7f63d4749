"""The experiment: seeded worlds and demonstrations, LEARCH models, baselines, evaluation.

One driver for every run that compares cost functions: ``roughnav demo``
(:mod:`sim.pipeline` adds driving, figures, the report and the recording) and
``tools/reproduce_paper.py`` (adds its statistics and tables). Everything derives from one
frozen :class:`ExperimentConfig`:

1. worlds (:func:`make_worlds`): ``train_worlds`` training and ``test_worlds`` held-out worlds
   of ``size_m`` and ``kind``;
2. demonstrations (:func:`make_demos`): ``train_demos`` and ``test_demos`` expert
   demonstrations, shared over each split's worlds (:func:`spread`);
3. training (:func:`train_model`): one LEARCH cost model per feature space and rule, named by
   :meth:`ExperimentConfig.model_name`, and with ``methods`` holding ``maxent`` one deep MaxEnt
   IRL model per feature space (:func:`train_maxent_model`, ``<space>-maxent``); then the
   baselines named in the config, from the registry :data:`BASELINES`
   (:func:`make_baselines`), fitted on the training worlds;
4. evaluation (:func:`evaluate_all`): every model and every baseline re-plans the held-out
   demonstrations through :func:`learch.evaluation.evaluate.evaluate_model`, one name each.

:func:`run_experiment` runs the four, timing each with a :class:`StageClock`.

Seeding
-------
One scheme, a function of ``seed`` alone (:func:`world_seeds`, :func:`demo_seeds`):

- training world ``i`` is ``generate_world(1000 seed + i)``, held-out world ``i``
  ``generate_world(1000 seed + 500 + i)`` (so at most 500 worlds a split, and no two seeds
  share a world);
- the demonstrations of split ``k`` (0 training, 1 held-out) on its world ``i`` are drawn with
  ``default_rng(SeedSequence(seed).spawn(2)[k].spawn(n_worlds)[i])``: independent streams per
  split and per world, so adding held-out worlds changes no training demonstration;
- training (:class:`learch.learning.train.TrainConfig`), the supervised baselines and the
  bootstrap intervals take ``seed`` itself.

This is the scheme ``roughnav demo`` always used, so its numbers stand; the paper tool's
former scheme (worlds ``i`` and ``1000 + i`` for every seed, demonstrations
``seed 7919 + base + i``) is retired.
"""

from learch.experiment.baselines import (
    BASELINES,
    SHORTEST,
    TRUE_COST,
    Baseline,
    CostFunction,
    fit_supervised,
    make_baselines,
    register_baseline,
)
from learch.experiment.config import MAX_WORLDS, ExperimentConfig, spread
from learch.experiment.data import SPLITS, demo_seeds, make_demos, make_worlds, world_seeds
from learch.experiment.run import (
    STAGES,
    CodedCost,
    ExperimentResult,
    evaluate_all,
    feature_maps,
    run_experiment,
    train_maxent_model,
    train_model,
)
from learch.experiment.timing import CLOCKS, StageClock

__all__ = [
    "BASELINES",
    "CLOCKS",
    "MAX_WORLDS",
    "SHORTEST",
    "SPLITS",
    "STAGES",
    "TRUE_COST",
    "Baseline",
    "CodedCost",
    "CostFunction",
    "ExperimentConfig",
    "ExperimentResult",
    "StageClock",
    "demo_seeds",
    "evaluate_all",
    "feature_maps",
    "fit_supervised",
    "make_baselines",
    "make_demos",
    "make_worlds",
    "register_baseline",
    "run_experiment",
    "spread",
    "train_maxent_model",
    "train_model",
    "world_seeds",
]
