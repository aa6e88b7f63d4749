"""Training checkpoints: the whole LEARCH state in one atomic safetensors file.

The tensors are every regressor's weights (named as in
:func:`learch.learning.costmodel.pack_weights`);
the file's metadata entry ``"state"`` holds JSON with the format and version, the training
configuration, a digest of the training data, the normaliser, the iteration reached, the ``η_t``,
the regressor specs, the history and the early-stopping counters. One file, written by
:func:`learch.fileio.atomic_write`, so a run killed at any moment leaves either the previous
checkpoint or the new one, never a mixture, and loses at most the iteration in progress.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import save as save_tensors

from learch.checks import check_finite, check_history, check_integer
from learch.errors import FormatError, InputError
from learch.fileio import atomic_write
from learch.learning.config import MaxEntConfig
from learch.learning.costmodel import pack_weights, unpack_weights
from learch.learning.feedback import check_negatives
from learch.terrain.features import Normalizer

CHECKPOINT_FORMAT = "roughnav.checkpoint"
CHECKPOINT_VERSION = 1
FREE_SETTINGS = ("iterations", "workers")
"""Settings a resumed run may change: a larger cap continues; plans do not depend on threads."""
_LATER_SETTINGS = {"method": "learch", "maxent": dataclasses.asdict(MaxEntConfig())}
"""Settings added after checkpoints were first written, with the values those checkpoints ran."""


@dataclass
class TrainState:
    """Everything :func:`learch.learning.train.train` needs to continue a run exactly."""

    iteration: int = 0
    """Iterations completed."""
    etas: list[float] = field(default_factory=list)
    """η_t of each completed iteration."""
    regressors: list[Any] = field(default_factory=list)
    """R_t of each completed iteration."""
    history: list[dict[str, Any]] = field(default_factory=list)
    """One :class:`learch.learning.train.IterationLog` dict per completed iteration."""
    best_iteration: int = 0
    """Iteration of the best validation score so far (0: the constant cost)."""
    best_score: float = -math.inf
    """That score (:func:`learch.learning.train.validation_score`)."""
    stale: int = 0
    """Iterations since the best score."""
    stop_reason: str | None = None
    """Why the run ended, or None while it goes on."""
    negatives: list[dict[str, Any]] = field(default_factory=list)
    """Physics feedback's negative examples so far
    (:func:`learch.learning.feedback.negatives_of`)."""
    driven: list[str] = field(default_factory=list)
    """Keys of the stretches driven so far (:meth:`learch.learning.feedback.Stretch.key`)."""


def _read(path: Path) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
    try:
        with safe_open(str(path), framework="pt") as handle:
            meta = handle.metadata() or {}
            tensors = {k: handle.get_tensor(k) for k in handle.keys()}  # noqa: SIM118
        state = json.loads(meta["state"])
    except (SafetensorError, OSError, ValueError, KeyError, json.JSONDecodeError) as exc:
        raise FormatError(f"{path}: corrupt or unreadable checkpoint ({exc!r})") from None
    if not isinstance(state, dict) or (state.get("format"), state.get("version")) != (
        CHECKPOINT_FORMAT,
        CHECKPOINT_VERSION,
    ):
        raise FormatError(f"{path}: not a roughnav checkpoint of version {CHECKPOINT_VERSION}")
    return state, tensors


def write_checkpoint(
    path: Path, state: TrainState, config: dict[str, Any], digest: str, normalizer: Normalizer
) -> None:
    """Atomically write ``state`` with the run's ``config`` dict, data ``digest`` and normaliser."""
    body = {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "config": config,
        "digest": digest,
        "normalizer": normalizer.to_dict(),
        "iteration": state.iteration,
        "etas": state.etas,
        "regressors": [r.spec() for r in state.regressors],
        "history": state.history,
        "best_iteration": state.best_iteration,
        "best_score": state.best_score if math.isfinite(state.best_score) else None,
        "stale": state.stale,
        "stop_reason": state.stop_reason,
        "negatives": state.negatives,
        "driven": state.driven,
    }
    blob = save_tensors(pack_weights(state.regressors), metadata={"state": json.dumps(body)})
    with atomic_write(path) as handle:
        handle.write(blob)


def read_checkpoint(
    path: Path, config: dict[str, Any], digest: str
) -> tuple[TrainState, Normalizer]:
    """Read a checkpoint of the run with settings ``config`` on data ``digest``.

    Raises
    ------
    FormatError
        The file is corrupt or not a checkpoint of this version.
    InputError
        It was made with other settings (beyond :data:`FREE_SETTINGS`) or other data.
    """
    body, tensors = _read(path)
    saved = body.get("config", {})
    if not isinstance(saved, dict):
        raise FormatError(
            f"{path}: checkpoint's config must be an object, got {type(saved).__name__}"
        )
    saved = {**_LATER_SETTINGS, **saved}  # a checkpoint from before they existed ran LEARCH
    differ = sorted(k for k in config if k not in FREE_SETTINGS and saved.get(k) != config[k])
    if differ:
        raise InputError(f"{path}: checkpoint was made with other settings: {', '.join(differ)}")
    if body.get("digest") != digest:
        raise InputError(f"{path}: checkpoint was made with other worlds or demonstrations")
    try:
        state = TrainState(
            iteration=check_integer(body["iteration"], "iteration"),
            etas=[check_finite(e, "etas") for e in body["etas"]],
            regressors=unpack_weights(body["regressors"], tensors, str(path)),
            history=check_history(body["history"], "history"),
            best_iteration=check_integer(body["best_iteration"], "best_iteration"),
            best_score=-math.inf
            if body["best_score"] is None
            else check_finite(body["best_score"], "best_score"),
            stale=check_integer(body["stale"], "stale"),
            stop_reason=body["stop_reason"],
            negatives=check_negatives(body.get("negatives", []), str(path)),
            driven=[str(k) for k in body.get("driven", [])],
        )
        normalizer = Normalizer.from_dict(body["normalizer"])
    except (KeyError, TypeError, ValueError, OverflowError) as exc:
        raise FormatError(f"{path}: corrupt checkpoint state ({exc!r})") from None
    return state, normalizer
