"""The learning problem: worlds, annotations, features, planning, demonstrations and LEARCH.

Public names are imported lazily, so that ``import learch.grid`` does not pay for torch or
numba. Each entry of ``_EXPORTS`` maps one public name to the module that defines it.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "RoughnavError": "learch.errors",
    "InputError": "learch.errors",
    "FormatError": "learch.errors",
    "NoPathError": "learch.errors",
    "cell_centers": "learch.grid",
    "World": "learch.world.world",
    "save_world": "learch.world.world",
    "load_world": "learch.world.world",
    "plan": "learch.planning.planner",
    "plan_many": "learch.planning.planner",
    "default_eps": "learch.planning.planner",
    "visitation": "learch.planning.paths",
    "path_cost": "learch.planning.paths",
    "cells_to_polyline": "learch.planning.paths",
    "polyline_to_cells": "learch.planning.paths",
    "true_cost": "learch.terrain.truecost",
    "TrueCostConfig": "learch.terrain.truecost",
    "Demo": "learch.demonstrations.tracks",
    "ExpertNoise": "learch.demonstrations.expert",
    "generate_demos": "learch.demonstrations.expert",
    "save_geojson": "learch.demonstrations.tracks",
    "load_geojson": "learch.demonstrations.tracks",
    "load_csv": "learch.demonstrations.tracks",
    "LMConfig": "learch.learning.config",
    "LMResult": "learch.learning.lm",
    "levenberg_marquardt": "learch.learning.lm",
    "MLPConfig": "learch.learning.config",
    "MLPRegressor": "learch.learning.regressors",
    "LinearRegressor": "learch.learning.regressors",
    "make_regressor": "learch.learning.regressors",
    "REGRESSORS": "learch.names",
    "CostModel": "learch.learning.costmodel",
    "RULES": "learch.names",
    "FeatureMap": "learch.learning.train",
    "TrainConfig": "learch.learning.config",
    "IterationLog": "learch.learning.train",
    "MaxEntConfig": "learch.learning.config",
    "METHODS": "learch.names",
    "soft_paths": "learch.learning.maxent",
    "path_nll": "learch.learning.maxent",
    "train_maxent": "learch.learning.maxent",
    "demo_cells": "learch.demonstrations.tracks",
    "WORLD_KINDS": "learch.names",
    "generate_world": "learch.world.generate",
    "import_heightmap": "learch.world.dem",
    "render_aerial": "learch.world.aerial",
    "CellStats": "learch.terrain.cells",
    "cell_stats": "learch.terrain.cells",
    "Annotations": "learch.terrain.annotate",
    "AnnotatorNoise": "learch.terrain.annotate",
    "FEATURE_SPACES": "learch.names",
    "Normalizer": "learch.terrain.features",
    "compute_features": "learch.terrain.features",
    "feature_names": "learch.terrain.features",
    "n_features": "learch.terrain.features",
    "precision": "learch.evaluation.metrics",
    "precision_within_one": "learch.evaluation.metrics",
    "mismatch": "learch.evaluation.metrics",
    "relative_mismatch": "learch.evaluation.metrics",
    "modified_hausdorff": "learch.evaluation.metrics",
    "cost_ratio": "learch.evaluation.metrics",
    "summarize": "learch.evaluation.metrics",
    "evaluate_paths": "learch.evaluation.metrics",
    "evaluate_model": "learch.evaluation.evaluate",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'learch' has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name]), name)


def __dir__() -> list[str]:
    return __all__
