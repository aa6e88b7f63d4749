"""The files of a cost model folder: weights packed into one safetensors dict, and a
``config.json`` read field by field.

:mod:`learch.learning.costmodel` describes the folder; this module packs and unpacks the
weights of its regressors and checks every field of its config for its type and range before
anything is built from it (so that a malformed config is one :class:`FormatError` naming the
folder and the field, and an absurd layer width is refused before it is allocated).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch

from learch.checks import check_finite, check_history, shown
from learch.errors import FormatError, InputError
from learch.grid import check_cell_size
from learch.learning.regressors import LinearRegressor, MLPRegressor, regressor_from_spec
from learch.names import RULES, SLOPE_SCALES
from learch.terrain.features import FEATURE_SPACES, Normalizer, n_features

__all__ = [
    "check_tensors",
    "check_training",
    "pack_weights",
    "read_config_fields",
    "unpack_weights",
]

Regressor = MLPRegressor | LinearRegressor


def pack_weights(regressors: Sequence[Regressor]) -> dict[str, torch.Tensor]:
    """All regressors' tensors in one flat dict, named ``"t{t:03d}.{name}"``."""
    return {
        f"t{t:03d}.{name}": tensor.contiguous()
        for t, reg in enumerate(regressors)
        for name, tensor in reg.state_dict().items()
    }


def unpack_weights(
    specs: Sequence[dict[str, Any]], tensors: dict[str, torch.Tensor], where: str
) -> list[Regressor]:
    """Rebuild regressors from their specs and :func:`pack_weights` tensors (FormatError if bad)."""
    regs = []
    for t, spec in enumerate(specs):
        prefix = f"t{t:03d}."
        state = {k[len(prefix) :]: v for k, v in tensors.items() if k.startswith(prefix)}
        try:
            regs.append(regressor_from_spec(spec, state))
        except FormatError as exc:
            raise FormatError(f"{where}: regressor {t}: {exc}") from None
    if len(tensors) != sum(len(r.state_dict()) for r in regs):
        raise FormatError(f"{where}: holds weights of more regressors than its config lists")
    return regs


def _field(config: dict[str, Any], key: str, where: str) -> Any:
    if key not in config:
        raise FormatError(f"{where}: corrupt cost model config: field {key}: missing")
    return config[key]


def read_config_fields(config: dict[str, Any], where: str) -> dict[str, Any]:
    """The :class:`~learch.learning.costmodel.CostModel` arguments of a ``config.json``, each
    checked for its type (a string is not a number, a boolean is not a cell size), or a
    :class:`FormatError` naming ``where`` and the field. ``regressors`` are the specs."""

    def bad(key: str, what: str, value: Any) -> FormatError:
        return FormatError(
            f"{where}: corrupt cost model config: field {key}: must be {what}, got {shown(value)}"
        )

    space = _field(config, "feature_space", where)
    if not isinstance(space, str) or space not in FEATURE_SPACES:
        raise bad("feature_space", f"one of {FEATURE_SPACES}", space)
    width = config.get("n_features", n_features(space))
    if isinstance(width, bool) or width != n_features(space):
        raise bad("n_features", f"{n_features(space)} for feature space {space!r}", width)
    rule = _field(config, "rule", where)
    if not isinstance(rule, str) or rule not in RULES:
        raise bad("rule", f"one of {RULES}", rule)
    etas = _field(config, "etas", where)
    if not isinstance(etas, list):
        raise bad("etas", "a list of step sizes", etas)
    # A config written before the slope coding was recorded holds features of the cell coding.
    scale = config.get("slope_scale", "cell")
    if not isinstance(scale, str) or scale not in SLOPE_SCALES:
        raise bad("slope_scale", f"one of {SLOPE_SCALES}", scale)
    specs = _field(config, "regressors", where)
    if not isinstance(specs, list) or not all(isinstance(spec, dict) for spec in specs):
        raise bad("regressors", "a list of regressor specs (objects)", specs)

    def named(key: str, check: Any, *args: Any) -> Any:
        try:
            return check(*args)
        except InputError as exc:
            raise FormatError(f"{where}: corrupt cost model config: field {key}: {exc}") from None

    return {
        "feature_space": space,
        "normalizer": named(
            "normalizer", Normalizer.from_dict, _field(config, "normalizer", where)
        ),
        "rule": rule,
        "c0": named("c0", check_finite, _field(config, "c0", where), "c0"),
        "etas": [named("etas", check_finite, e, f"etas[{t}]") for t, e in enumerate(etas)],
        "cell_size": named("cell_size", check_cell_size, _field(config, "cell_size", where)),
        "training": named("training", check_training, config.get("training")),
        "slope_scale": scale,
        "regressors": specs,
    }


def check_training(training: Any) -> dict[str, Any]:
    """The ``training`` record of a model config: an object whose ``history`` (if any) is a
    training history (:func:`learch.checks.check_history`), as the figures and reports read it.

    Raises
    ------
    InputError
        Naming ``training`` or ``training.history[i]`` and the bad value.
    """
    if training is None:
        return {}
    if not isinstance(training, dict):
        raise InputError(f"training must be an object, got {type(training).__name__}")
    out = dict(training)
    if "history" in out:
        out["history"] = check_history(out["history"], "training.history")
    return out


def check_tensors(tensors: dict[str, torch.Tensor], where: str) -> None:
    """Every weight a finite float, or a :class:`FormatError` naming ``where`` and the tensor."""
    for name, tensor in tensors.items():
        if not tensor.is_floating_point():
            raise FormatError(f"{where}: weights {name}: must be floats, got {tensor.dtype}")
        if not bool(torch.isfinite(tensor).all()):
            raise FormatError(f"{where}: weights {name}: hold NaN or infinite values")
