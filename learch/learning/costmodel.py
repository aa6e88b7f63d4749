"""A learned cost function: an ensemble of regressors over normalised features, saved to a folder.

With ``F`` a cell's raw features, ``N`` the training :class:`~learch.terrain.features.Normalizer`,
``R_t`` the regressors of the LEARCH iterations and ``η_t`` their step sizes, the score is
``S(F) = Σ_t η_t R_t(N(F))`` and the cost per metre is (docs/formulation.md §2)

- rule ``"paper"``: ``C = C₀ + S``;
- rule ``"exponentiated"``: ``C = C₀ · exp(clip(S, ±LOG_COST_CLIP))``; ``C₀ = 1`` gives the
  formulation's ``exp(S)``. The clip only guards against overflow on features far outside the
  training range (``exp(30) ≈ 1e13``).

A model folder holds two files:

``model.safetensors``
    The weights of every ``R_t``, as float64 tensors named ``"t{t:03d}.{name}"`` (t from 0).
``config.json``
    Format and version, the feature space and its feature count, the normaliser
    (``Normalizer.to_dict()``), the rule, ``C₀``, the ``η_t``, the cell size (m), the slope
    coding of its features (``slope_scale``; a config without it, written before the coding
    was recorded, loads as ``cell``), each regressor's spec, the training history and
    configuration, and the SHA-256 of the weights file, so a weights file that does not belong
    to its config is caught on loading.

Loading needs neither the training data nor pickle.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load as load_tensors
from safetensors.torch import save as save_tensors

from learch.checks import check_finite
from learch.errors import FormatError, InputError
from learch.fileio import atomic_write, check_format, read_json, write_json
from learch.grid import check_cell_size
from learch.learning.modelfile import (
    check_tensors,
    check_training,
    pack_weights,
    read_config_fields,
    unpack_weights,
)
from learch.learning.regressors import LinearRegressor, MLPRegressor
from learch.names import RULES, SLOPE_SCALE
from learch.terrain.annotate import check_slope_scale as _slope_scale
from learch.terrain.features import FEATURE_SPACES, Normalizer, n_features

MODEL_FORMAT = "roughnav.costmodel"
MODEL_VERSION = 1
LOG_COST_CLIP = 30.0
"""Bound on the score under the exponentiated rule (see the module docstring)."""
WEIGHTS_FILE = "model.safetensors"
CONFIG_FILE = "config.json"

Regressor = MLPRegressor | LinearRegressor


def check_rule(rule: str) -> str:
    """Return ``rule`` or raise :class:`InputError` if it is not one of :data:`RULES`."""
    if rule not in RULES:
        raise InputError(f"rule must be one of {RULES}, got {rule!r}")
    return rule


class CostModel:
    """A learned cost function (see the module docstring).

    Parameters
    ----------
    feature_space : str
        One of :data:`learch.terrain.features.FEATURE_SPACES`.
    normalizer : Normalizer
        Fitted on the training worlds' raw features.
    rule : {"paper", "exponentiated"}
    c0 : float
        Base cost ``C₀ > 0`` per metre.
    etas : sequence of float
        Step sizes ``η_t``, one per regressor.
    regressors : sequence of regressors
        The ``R_t``; each maps normalised ``(..., F)`` features to ``(...)``.
    cell_size : float
        Cell edge the model was trained on, metres.
    training : dict, optional
        How the model was trained (JSON-able): ``config`` (the
        :class:`learch.learning.train.TrainConfig`
        as a dict), ``history`` (one :class:`learch.learning.train.IterationLog` dict per
        iteration), ``stop_reason`` and ``best_iteration``.
    slope_scale : {"robot", "cell"}
        The slope coding of the annotations its features were computed from
        (:data:`learch.names.SLOPE_SCALES`); :meth:`world_cost` annotates with it.

    Examples
    --------
    >>> from learch.learning.regressors import LinearRegressor
    >>> lin = LinearRegressor(3)
    >>> lin.weight[:] = [1.0, 0.0, 0.0]
    >>> model = CostModel("hybrid", Normalizer((0.0,) * 3, (1.0,) * 3), "paper", 1.0,
    ...                   [0.5], [lin], 4.0)
    >>> model.cost(np.array([[[2.0, 0.0, 0.0]]])).tolist()
    [[2.0]]
    """

    def __init__(
        self,
        feature_space: str,
        normalizer: Normalizer,
        rule: str,
        c0: float,
        etas: Sequence[float],
        regressors: Sequence[Regressor],
        cell_size: float,
        training: dict[str, Any] | None = None,
        slope_scale: str = SLOPE_SCALE,
    ) -> None:
        if feature_space not in FEATURE_SPACES:
            raise InputError(
                f"feature_space must be one of {FEATURE_SPACES}, got {feature_space!r}"
            )
        self.feature_space = feature_space
        self.n_features = n_features(feature_space)
        if len(normalizer.mean) != self.n_features:
            raise InputError(
                f"normalizer has {len(normalizer.mean)} features, space {feature_space!r} has "
                f"{self.n_features}"
            )
        self.normalizer = normalizer
        self.rule = check_rule(rule)
        self.c0 = check_finite(c0, "c0")
        if not self.c0 > 0:
            raise InputError(f"c0 must be a finite number > 0, got {c0!r}")
        self.etas = [check_finite(e, f"etas[{t}]") for t, e in enumerate(etas)]
        bad = [e for e in self.etas if not e >= 0]
        if bad:
            raise InputError(f"step sizes eta_t must be finite and >= 0, got {bad[0]!r}")
        self.regressors = list(regressors)
        if len(self.etas) != len(self.regressors):
            raise InputError(f"{len(self.etas)} step sizes for {len(self.regressors)} regressors")
        for t, reg in enumerate(self.regressors):
            if reg.n_features != self.n_features:
                raise InputError(
                    f"regressor {t} takes {reg.n_features} features, the space has "
                    f"{self.n_features}"
                )
        self.cell_size = check_cell_size(cell_size)
        self.training = check_training(training)
        self.slope_scale = _slope_scale(slope_scale)
        self.source = "the cost model"
        """What the model is called in errors: its folder once :meth:`load` read it."""

    @property
    def history(self) -> list[dict[str, Any]]:
        """Per-iteration training log (empty for a model not made by
        :func:`learch.learning.train.train`)."""
        return list(self.training.get("history", []))

    @property
    def n_terms(self) -> int:
        """Number of regressors ``R_t`` in the ensemble."""
        return len(self.regressors)

    def check_feature_space(self, feature_space: str) -> None:
        """Raise :class:`InputError` unless the model was trained on ``feature_space``."""
        if feature_space != self.feature_space:
            raise InputError(
                f"the cost model was trained on feature space {self.feature_space!r}, "
                f"not {feature_space!r}"
            )

    def check_slope_scale(self, slope_scale: str) -> None:
        """Raise :class:`InputError` unless the model was trained on ``slope_scale`` coding."""
        if slope_scale != self.slope_scale:
            raise InputError(
                f"{self.source}: trained on annotations of slope coding {self.slope_scale!r}, "
                f"not {slope_scale!r}"
            )

    def _check_features(self, features: np.ndarray) -> np.ndarray:
        f = np.asarray(features, dtype=np.float64)
        if f.ndim < 1 or f.shape[-1] != self.n_features:
            raise InputError(
                f"features must have shape (..., {self.n_features}) for feature space "
                f"{self.feature_space!r}, got {f.shape}"
            )
        if not np.isfinite(f).all():
            raise InputError("features hold NaN or infinite values")
        return f

    def score_normalized(self, features: np.ndarray) -> np.ndarray:
        """``S = Σ η_t R_t(X)`` of already normalised ``(..., F)`` features; ``(...)`` float64."""
        out = np.zeros(features.shape[:-1])
        for eta, reg in zip(self.etas, self.regressors, strict=True):
            out += eta * reg.predict(features)
        return out

    def cost_from_score(self, score: np.ndarray) -> np.ndarray:
        """The cost per metre for a score ``S``, by the model's rule.

        The exponentiated rule's cost is > 0 wherever it is finite. The paper rule's
        ``C0 + S`` is > 0 when every term is >= 0, as the logistic-output terms that
        :func:`learch.learning.train.train` fits under this rule are; terms of a linear output
        (allowed for hand-made models) can take it to 0 or below, where the planner treats a
        cell as impassable.
        """
        if self.rule == "paper":
            return self.c0 + score
        return self.c0 * np.exp(np.clip(score, -LOG_COST_CLIP, LOG_COST_CLIP))

    def cost(self, features: np.ndarray, feature_space: str | None = None) -> np.ndarray:
        """The cost per metre of each cell.

        Parameters
        ----------
        features : (..., F) float
            Raw (unnormalised) features, usually ``(R, C, F)``.
        feature_space : str, optional
            The space ``features`` belong to; a space other than the model's is an InputError.

        Returns
        -------
        (...) float64, cost per metre
        """
        if feature_space is not None:
            self.check_feature_space(feature_space)
        f = self._check_features(features)
        # A score beyond float64 is an infinite (impassable) cost, not a warning; a NaN is a
        # broken model, refused by name.
        with np.errstate(over="ignore", invalid="ignore"):
            cost = self.cost_from_score(self.score_normalized(self.normalizer.apply(f)))
        if np.isnan(cost).any():
            raise InputError(
                f"{self.source}: gives NaN costs on {int(np.count_nonzero(np.isnan(cost)))} of "
                f"{cost.size} cells; its weights or step sizes are broken"
            )
        return cost

    def annotations_cost(self, annotations: Any) -> np.ndarray:
        """The ``(R, C)`` cost map of :class:`learch.terrain.annotate.Annotations`.

        Raises
        ------
        InputError
            Annotations of another slope coding or cell size than the model's.
        """
        from learch.terrain.features import compute_features

        self.check_slope_scale(annotations.slope_scale)
        if annotations.cell_size != self.cell_size:
            raise InputError(
                f"{self.source}: trained on {self.cell_size:g} m cells, the annotations have "
                f"{annotations.cell_size:g} m cells"
            )
        return self.cost(compute_features(annotations, self.feature_space))

    def world_cost(self, world: Any, noise: Any = None, seed: int | None = None) -> np.ndarray:
        """Annotate ``world`` on the model's cell size and slope coding and return its ``(R, C)``
        cost map."""
        from learch.terrain.annotate import annotate

        annotations = annotate(
            world, self.cell_size, noise=noise, seed=seed, slope_scale=self.slope_scale
        )
        return self.annotations_cost(annotations)

    def truncated(self, n_terms: int) -> CostModel:
        """The model made of the first ``n_terms`` regressors (training record kept whole)."""
        if not 0 <= n_terms <= self.n_terms:
            raise InputError(f"n_terms must be in [0, {self.n_terms}], got {n_terms!r}")
        model = CostModel(
            self.feature_space,
            self.normalizer,
            self.rule,
            self.c0,
            self.etas[:n_terms],
            self.regressors[:n_terms],
            self.cell_size,
            self.training,
            self.slope_scale,
        )
        model.source = self.source
        return model

    def config_dict(self) -> dict[str, Any]:
        """Everything but the weights, JSON-able (the ``config.json`` body, minus the digest)."""
        return {
            "format": MODEL_FORMAT,
            "version": MODEL_VERSION,
            "feature_space": self.feature_space,
            "n_features": self.n_features,
            "normalizer": self.normalizer.to_dict(),
            "rule": self.rule,
            "c0": self.c0,
            "etas": self.etas,
            "cell_size": self.cell_size,
            "slope_scale": self.slope_scale,
            "log_cost_clip": LOG_COST_CLIP,
            "regressors": [reg.spec() for reg in self.regressors],
            "training": self.training,
        }

    def save(self, folder: str | os.PathLike) -> Path:
        """Write ``model.safetensors`` and ``config.json`` into ``folder`` (created if missing).

        Each file is written atomically; the weights go first, and the config names their
        SHA-256, so an interrupted save is detected by :meth:`load`.
        """
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        blob = save_tensors(pack_weights(self.regressors))
        with atomic_write(folder / WEIGHTS_FILE) as handle:
            handle.write(blob)
        config = self.config_dict()
        config["weights_sha256"] = hashlib.sha256(blob).hexdigest()
        write_json(folder / CONFIG_FILE, config)
        return folder

    @classmethod
    def from_config(
        cls, config: dict[str, Any], tensors: dict[str, torch.Tensor], where: str
    ) -> CostModel:
        """Build from a :meth:`config_dict` and packed weights; FormatError naming ``where``.

        Every field's type is checked (a string is not a number, a boolean is not a cell size)
        and each error names the field; the weights must be finite floats.
        """
        if not isinstance(config, dict) or config.get("format") != MODEL_FORMAT:
            raise FormatError(f"{where}: not a roughnav cost model (field format)")
        check_format(config, MODEL_FORMAT, MODEL_VERSION, where, "cost model")
        fields = read_config_fields(config, where)
        check_tensors(tensors, where)
        regressors = unpack_weights(fields.pop("regressors"), tensors, where)
        try:
            return cls(regressors=regressors, **fields)
        except InputError as exc:
            raise FormatError(f"{where}: corrupt cost model config: {exc}") from None

    @classmethod
    def load(cls, folder: str | os.PathLike, feature_space: str | None = None) -> CostModel:
        """Read a model folder written by :meth:`save`.

        Parameters
        ----------
        folder : path-like
        feature_space : str, optional
            When given, a model of another feature space is an :class:`InputError`.

        Raises
        ------
        InputError
            Missing folder or files, or a feature-space mismatch.
        FormatError
            Corrupt or mismatched files.
        """
        folder = Path(folder)
        if not folder.is_dir():
            raise InputError(f"{folder}: cost model folder does not exist")
        config = read_json(folder / CONFIG_FILE)
        weights = folder / WEIGHTS_FILE
        if not weights.is_file():
            raise InputError(f"{weights}: file does not exist")
        blob = weights.read_bytes()
        if not isinstance(config, dict) or hashlib.sha256(blob).hexdigest() != config.get(
            "weights_sha256"
        ):
            raise FormatError(f"{weights}: weights do not match {folder / CONFIG_FILE} (digest)")
        try:
            tensors = load_tensors(blob)
        except (SafetensorError, ValueError, json.JSONDecodeError) as exc:
            raise FormatError(f"{weights}: not a readable safetensors file ({exc})") from None
        model = cls.from_config(config, tensors, str(folder))
        model.source = str(folder)
        if feature_space is not None:
            model.check_feature_space(feature_space)
        return model
