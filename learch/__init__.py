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
    "World": "learch.world",
    "save_world": "learch.world",
    "load_world": "learch.world",
    "plan": "learch.planner",
    "plan_many": "learch.planner",
    "default_eps": "learch.planner",
    "visitation": "learch.paths",
    "path_cost": "learch.paths",
    "cells_to_polyline": "learch.paths",
    "polyline_to_cells": "learch.paths",
    "true_cost": "learch.truecost",
    "TrueCostConfig": "learch.truecost",
    "Demo": "learch.demos",
    "ExpertNoise": "learch.demos",
    "generate_demos": "learch.demos",
    "save_geojson": "learch.demos",
    "load_geojson": "learch.demos",
    "load_csv": "learch.demos",
    "LMConfig": "learch.lm",
    "LMResult": "learch.lm",
    "levenberg_marquardt": "learch.lm",
    "MLPConfig": "learch.regressors",
    "MLPRegressor": "learch.regressors",
    "LinearRegressor": "learch.regressors",
    "make_regressor": "learch.regressors",
    "REGRESSORS": "learch.regressors",
    "CostModel": "learch.costmodel",
    "RULES": "learch.costmodel",
    "FeatureMap": "learch.train",
    "TrainConfig": "learch.train",
    "IterationLog": "learch.train",
    "demo_cells": "learch.demos",
    "WORLD_KINDS": "learch.generate",
    "generate_world": "learch.generate",
    "import_heightmap": "learch.dem",
    "render_aerial": "learch.aerial",
    "CellStats": "learch.cells",
    "cell_stats": "learch.cells",
    "Annotations": "learch.annotate",
    "AnnotatorNoise": "learch.annotate",
    "FEATURE_SPACES": "learch.features",
    "Normalizer": "learch.features",
    "compute_features": "learch.features",
    "feature_names": "learch.features",
    "n_features": "learch.features",
    "precision": "learch.metrics",
    "precision_within_one": "learch.metrics",
    "mismatch": "learch.metrics",
    "relative_mismatch": "learch.metrics",
    "modified_hausdorff": "learch.metrics",
    "cost_ratio": "learch.metrics",
    "summarize": "learch.metrics",
    "evaluate_paths": "learch.metrics",
    "evaluate_model": "learch.evaluation",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'learch' has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name]), name)


def __dir__() -> list[str]:
    return __all__
