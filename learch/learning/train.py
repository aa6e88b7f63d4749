"""LEARCH: learn a cost function whose optimal paths reproduce demonstrations.

The method is that of docs/formulation.md §2.

Each iteration ``t = 1, 2, ...`` with the current cost ``C_{t-1}``:

1. plans every training demonstration loss-augmented, all of one world at once with
   :func:`learch.planning.planner.plan_many`, on ``max(C − λ L_d, ε)`` (``ε`` the planner's default,
   1e-3 of the mean cost);
2. forms, per world, the functional gradient ``y = Σ_d (U₋ − U₊)`` from the visitations
   (:func:`learch.planning.planner.visitation`) of the planned (U₋) and example (U₊) paths;
3. fits a new regressor ``R_t`` on the cells with ``y ≠ 0`` (the cells either path visits,
   cells where the two cancel carry zero weight and are dropped), weighted by ``|y|``;
4. adds it with step ``η_t = η₀ / √t`` (``step_schedule="inv_sqrt"``) or ``η₀``
   (``"constant"``);
5. logs the objective (eq. 7) ``Σ_d [Σ_example C − min_P Σ max(C − λ L_d, ε)]`` (and the same
   over ``Σ_d Σ_example C``, free of the cost's overall scale) and the training precision
   (plain plans of the training demonstrations), both under ``C_{t-1}``, and the validation
   precision and cost excess of ``C_t`` (plain plans of the held-out validation
   demonstrations). Precisions are means over demonstrations of
   :func:`learch.evaluation.metrics.precision` and
   :func:`learch.evaluation.metrics.precision_within_one`.

Choices the formulation leaves open, fixed here:

- **Loss field** ``L_d``: ``1 − exp(−½ (d/σ)²)`` with ``d`` the distance in cells from the
  example's cells (``scipy.ndimage.distance_transform_edt``), ``σ = loss_sigma`` cells, or the 0/1
  field (``loss="binary"``). The margin ``λ = margin`` is in cost units per metre, the units
  of ``C`` (``C₀ = 1`` on open ground at the start), so the objective is eq. 7 as written.
- **Target normalisation**: the regressor fits ``sign(y)`` weighted by ``|y|``; in any
  neighbourhood of feature space its least-squares optimum is ``Σ y / Σ |y|``, the normalised
  functional gradient, in [−1, 1]. Under the ``paper`` rule negative targets are clamped to 0,
  so the logistic unit fits ``[y > 0]`` and costs only rise.
- **Subsampling**: when more than ``max_samples`` cells carry a gradient (large grids), the
  fit uses a seeded uniform subsample of them, weights unchanged: an unbiased estimate of the
  weighted least-squares objective at a bounded cost per iteration.
- **Early stopping**: ``validation_fraction`` of the demonstrations (a seeded split) are held
  out, and after each step the mean validation precision within one cell of ``C_t`` is
  measured. With tens of demonstrations that is a handful of paths, and one iteration's
  precision is noisy, so iteration ``t`` is scored by the mean of it over iterations
  ``max(1, t − smoothing + 1) … t`` (:func:`validation_score`). Iterations ``1 … min_terms``
  each become the best in turn, whatever their score; from then on an iteration becomes the
  best when its score exceeds the best one's by more than ``min_improvement``, and after
  ``patience`` iterations without a new best training stops; an iteration whose physics
  feedback saw a drive fail is a new best whatever its score. The returned model keeps the
  terms up to the best iteration: at least ``min_terms`` (all of them if fewer ran). With
  ``min_terms=0`` the constant cost ``C₀``, scored by its own precision, competes as
  iteration 0; ``smoothing=1, min_terms=0`` is the rule of earlier versions (each iteration
  scored on its own; possibly 0 terms).
- **Checkpoints**: after every iteration the whole state (all ``R_t``, the ``η_t``, the history,
  the early-stopping counters) is written atomically to one safetensors file; ``resume=True``
  continues from it and gives the same final model, weight for weight, as an uninterrupted run.
- **Determinism**: ``R_t`` is seeded by ``(seed, t)``; torch runs on ``torch_threads`` threads
  inside :func:`train` (the previous setting is restored), all in float64.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import logging
import math
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from scipy.ndimage import distance_transform_edt

from learch.checks import check_unique_ids
from learch.demonstrations.tracks import Demo
from learch.errors import InputError
from learch.evaluation.metrics import precision, precision_within_one
from learch.grid import check_cell_size
from learch.learning.checkpoint import TrainState, read_checkpoint, write_checkpoint
from learch.learning.config import TrainConfig
from learch.learning.costmodel import RULES, CostModel
from learch.learning.feedback import (
    Drive,
    Stretch,
    choose_stretches,
    negatives_of,
    off_corridor_runs,
    pieces,
)
from learch.learning.regressors import make_regressor
from learch.names import SLOPE_SCALE
from learch.planning.planner import path_cost, plan_many, visitation
from learch.terrain.annotate import check_slope_scale
from learch.terrain.features import Normalizer, n_features

log = logging.getLogger(__name__)

STOP_REASONS = ("iterations", "early_stopping", "converged")
"""Why :func:`train` stopped: the iteration cap, no validation progress, or a zero gradient."""
_PLAN_CHUNK = 32


@dataclass(frozen=True)
class FeatureMap:
    """The raw features of one world's cell grid, the input :func:`train` learns from."""

    world_id: str
    """Id of the world; demonstrations refer to it."""
    features: np.ndarray
    """(R, C, F) float64 raw features (:func:`learch.terrain.features.compute_features`)."""
    cell_size: float = 4.0
    """Cell edge, metres."""
    origin: tuple[float, float] = (0.0, 0.0)
    """South-west corner of the grid, metres."""
    slope_scale: str = SLOPE_SCALE
    """Slope coding of the annotations the features come from, one of
    :data:`learch.names.SLOPE_SCALES`."""

    def __post_init__(self) -> None:
        f = np.asarray(self.features, dtype=np.float64)
        if f.ndim != 3 or min(f.shape) < 1:
            raise InputError(
                f"FeatureMap {self.world_id!r}: features must be (R, C, F), got {f.shape}"
            )
        if not np.isfinite(f).all():
            raise InputError(f"FeatureMap {self.world_id!r}: features hold NaN or inf")
        object.__setattr__(self, "features", f)
        object.__setattr__(self, "cell_size", check_cell_size(self.cell_size))
        object.__setattr__(self, "origin", (float(self.origin[0]), float(self.origin[1])))
        check_slope_scale(self.slope_scale, f"FeatureMap {self.world_id!r}: slope_scale")

    @property
    def shape(self) -> tuple[int, int]:
        """(R, C), the grid's rows and columns."""
        return self.features.shape[:2]

    @classmethod
    def from_world(
        cls,
        world: Any,
        space: str,
        cell_size: float = 4.0,
        noise: Any = None,
        seed: Any = None,
        slope_scale: str = SLOPE_SCALE,
    ) -> FeatureMap:
        """Annotate ``world`` (optionally with annotator ``noise``) with the slope coding
        ``slope_scale`` and compute ``space``."""
        from learch.terrain.annotate import annotate
        from learch.terrain.features import compute_features

        annotations = annotate(world, cell_size, noise=noise, seed=seed, slope_scale=slope_scale)
        features = compute_features(annotations, space)
        return cls(world.world_id, features, cell_size, world.origin, slope_scale)


@dataclass(frozen=True)
class IterationLog:
    """One LEARCH iteration, as passed to the progress callback and kept in the history."""

    iteration: int
    """t, from 1."""
    eta: float
    """η_t."""
    objective: float
    """Eq. 7 summed over the training demonstrations, under C_{t-1}."""
    relative_objective: float
    """``objective`` over the examples' summed cost: eq. 7 free of the cost's overall scale."""
    train_precision: float
    """Mean precision of plain plans on the training demonstrations, under C_{t-1}."""
    train_precision_within_one: float
    """The same within one cell."""
    val_precision: float | None
    """Mean precision of plain plans on the validation demonstrations, under C_t."""
    val_precision_within_one: float | None
    """The same within one cell (the early-stopping score, see :func:`validation_score`)."""
    n_samples: int
    """Cells the regressor was fitted on (after any subsampling)."""
    fit_loss: float
    """The regressor's final weighted mean squared error."""
    fit_reason: str
    """Why the regressor's fit stopped."""
    seconds: float
    """Wall time of the iteration, s."""
    val_cost_excess: float | None = None
    """How far the validation examples are from optimal under C_t: ``Σ_val [C(example) −
    C(plain plan)] / Σ_val C(example)``, eq. 7 with λ = 0 over the examples' cost, in [0, 1)
    (0 when every example is an optimal path). A diagnostic; early stopping does not use it."""
    drives: int = 0
    """Stretches driven for physics feedback in this iteration."""
    drive_failures: int = 0
    """Of those, the drives that failed (and gave negatives)."""
    negative_cells: int = 0
    """Negative-example cells in the functional gradient, all feedback rounds so far."""
    drive_seconds: float = 0.0
    """Wall time of this iteration's drives, s."""

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict."""
        return dataclasses.asdict(self)


@dataclass
class _Example:
    world: str
    cells: np.ndarray
    visited: np.ndarray
    """(V,) flat indices of the cells the example visits."""
    u_plus: np.ndarray
    """(V,) the example's visitation of those cells, metres."""
    loss: np.ndarray
    """(R, C) float32 loss field."""


@contextlib.contextmanager
def _torch_threads(n: int) -> Iterator[None]:
    old = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(old)


def _check_maps(maps: Sequence[FeatureMap], space: str) -> dict[str, FeatureMap]:
    if not maps:
        raise InputError("train needs at least one FeatureMap")
    width = n_features(space)
    check_unique_ids([m.world_id for m in maps], "maps")
    out: dict[str, FeatureMap] = {}
    for m in maps:
        if m.features.shape[2] != width:
            raise InputError(
                f"world {m.world_id!r}: features have {m.features.shape[2]} columns, feature "
                f"space {space!r} has {width}"
            )
        if m.cell_size != maps[0].cell_size:
            raise InputError(
                f"world {m.world_id!r}: cell_size {m.cell_size} m differs from "
                f"{maps[0].cell_size} m of world {maps[0].world_id!r}"
            )
        out[m.world_id] = m
    return out


def _check_slope_scale(maps: Sequence[FeatureMap], config: TrainConfig) -> None:
    for m in maps:
        if m.slope_scale != config.slope_scale:
            raise InputError(
                f"world {m.world_id!r}: features of slope coding {m.slope_scale!r}, but "
                f"TrainConfig.slope_scale is {config.slope_scale!r}"
            )


def _loss_field(cells: np.ndarray, shape: tuple[int, int], config: TrainConfig) -> np.ndarray:
    on_path = np.zeros(shape, dtype=bool)
    on_path[cells[:, 0], cells[:, 1]] = True
    if config.loss == "binary":
        return (~on_path).astype(np.float32)
    dist = distance_transform_edt(~on_path)  # in cells
    return (1.0 - np.exp(-0.5 * (dist / config.loss_sigma) ** 2)).astype(np.float32)


def demo_cells(maps: dict[str, FeatureMap], demos: Sequence[Demo]) -> list[np.ndarray]:
    """The ``(K, 2)`` cells of every demonstration on its world's map, in order; refused (naming
    the demonstration) without demonstrations, for a world not in ``maps``, a track that leaves
    its grid or one of a single cell."""
    if not demos:
        raise InputError("train needs at least one demonstration")
    out = []
    for i, demo in enumerate(demos):
        m = maps.get(demo.world_id)
        if m is None:
            raise InputError(
                f"demonstration {i}: world_id {demo.world_id!r} is not among the given worlds "
                f"{sorted(maps)}"
            )
        try:
            cells = demo.cells(m.cell_size, m.origin, m.shape)
        except InputError as exc:
            raise InputError(f"demonstration {i} (world {demo.world_id!r}): {exc}") from None
        if len(cells) < 2:
            raise InputError(f"demonstration {i}: start and goal are the same cell")
        out.append(cells)
    return out


def _examples(
    maps: dict[str, FeatureMap], demos: Sequence[Demo], config: TrainConfig
) -> list[_Example]:
    out = []
    for demo, cells in zip(demos, demo_cells(maps, demos), strict=True):
        m = maps[demo.world_id]
        u_plus = visitation(cells, m.shape, m.cell_size).ravel()
        visited = np.flatnonzero(u_plus)
        loss = _loss_field(cells, m.shape, config)
        out.append(_Example(demo.world_id, cells, visited, u_plus[visited], loss))
    return out


def _digest(maps: dict[str, FeatureMap], demos: Sequence[Demo]) -> str:
    h = hashlib.sha256()
    for wid, m in maps.items():
        h.update(json.dumps([wid, m.cell_size, m.origin, m.features.shape]).encode())
        h.update(np.ascontiguousarray(m.features).tobytes())
    for demo in demos:
        h.update(demo.world_id.encode())
        h.update(np.ascontiguousarray(demo.xy).tobytes())
    return h.hexdigest()


def _split(n: int, config: TrainConfig) -> np.ndarray:
    """Boolean (n,) mask of the validation demonstrations (at least one training demo)."""
    n_val = min(round(config.validation_fraction * n), n - 1)
    mask = np.zeros(n, dtype=bool)
    if n_val > 0:
        rng = np.random.default_rng([config.seed, 0x5EED])
        mask[rng.permutation(n)[:n_val]] = True
    return mask


def _plan(
    cost: np.ndarray,
    group: list[_Example],
    h: float,
    workers: int | None,
    loss: bool,
    margin: float,
) -> list[tuple[np.ndarray, float]]:
    """Plan the examples of one world, loss-augmented or plain, in chunks of bounded memory."""
    out = []
    for lo in range(0, len(group), _PLAN_CHUNK):
        chunk = group[lo : lo + _PLAN_CHUNK]
        starts = np.array([ex.cells[0] for ex in chunk])
        goals = np.array([ex.cells[-1] for ex in chunk])
        field_ = None
        if loss:
            field_ = np.stack([ex.loss for ex in chunk]).astype(np.float64)
        out += plan_many(cost, starts, goals, h, loss=field_, margin=margin, workers=workers)
    return out


def _precisions(pairs: list[tuple[np.ndarray, np.ndarray]]) -> tuple[float, float]:
    exact = [precision(p, e) for p, e in pairs]
    near = [precision_within_one(p, e) for p, e in pairs]
    return float(np.mean(exact)), float(np.mean(near))


class _Trainer:
    """The LEARCH state over many worlds; :func:`train` drives it."""

    def __init__(
        self, maps, examples, val_mask, normalizer, config: TrainConfig, state, drive=None
    ) -> None:
        self.maps, self.config, self.normalizer = maps, config, normalizer
        self.state, self.drive = state, drive
        self.h = next(iter(maps.values())).cell_size
        self.x = {
            w: normalizer.apply(m.features).reshape(-1, m.features.shape[2])
            for w, m in maps.items()
        }
        self.score = {w: np.zeros(m.shape) for w, m in maps.items()}
        self.train = self._group([ex for ex, v in zip(examples, val_mask, strict=True) if not v])
        self.val = self._group([ex for ex, v in zip(examples, val_mask, strict=True) if v])
        self.model = CostModel(config.features, normalizer, config.rule, config.c0, [], [], self.h)

    def _group(self, examples: list[_Example]) -> dict[str, list[_Example]]:
        groups: dict[str, list[_Example]] = {}
        for ex in examples:
            groups.setdefault(ex.world, []).append(ex)
        return groups

    def add(self, eta: float, reg: Any) -> None:
        for w, m in self.maps.items():
            self.score[w] += eta * reg.predict(self.x[w]).reshape(m.shape)

    def cost(self, w: str) -> np.ndarray:
        return self.model.cost_from_score(self.score[w])

    def validate(self) -> tuple[float | None, float | None, float | None]:
        """Mean precision, precision within one cell and the cost excess of the validation
        demonstrations under the current cost (Nones without validation demonstrations)."""
        if not self.val:
            return None, None, None
        pairs, example_cost, plan_cost = [], 0.0, 0.0
        for w, group in self.val.items():
            cost = self.cost(w)
            plans = _plan(cost, group, self.h, self.config.workers, False, 0.0)
            pairs += [(cells, ex.cells) for (cells, _), ex in zip(plans, group, strict=True)]
            example_cost += sum(path_cost(cost, ex.cells, self.h) for ex in group)
            plan_cost += sum(total for _, total in plans)
        return (*_precisions(pairs), (example_cost - plan_cost) / example_cost)

    def step(self, t: int) -> tuple[IterationLog, Any, float] | None:
        """One iteration; None when the gradient vanishes (every plan equals its example)."""
        tic, cfg = time.perf_counter(), self.config
        objective, example_cost, pairs, xs, ys = 0.0, 0.0, [], [], []
        grads, plains = {}, {}
        for w, group in self.train.items():
            cost, shape = self.cost(w), self.maps[w].shape
            plans = _plan(cost, group, self.h, cfg.workers, True, cfg.margin)
            grad = np.zeros(shape)
            flat = grad.reshape(-1)  # a view: writes go to grad
            for (cells, aug_total), ex in zip(plans, group, strict=True):
                grad += visitation(cells, shape, self.h)
                flat[ex.visited] -= ex.u_plus
                demo_cost = path_cost(cost, ex.cells, self.h)
                objective += demo_cost - aug_total
                example_cost += demo_cost
            plain = _plan(cost, group, self.h, cfg.workers, False, 0.0)
            pairs += [(cells, ex.cells) for (cells, _), ex in zip(plain, group, strict=True)]
            grads[w], plains[w] = grad, plain
        drives, failures, drive_seconds = self._feedback(t, plains)
        for rec in self.state.negatives:
            cells = np.asarray(rec["cells"], dtype=np.int64)
            grads[rec["world"]][cells[:, 0], cells[:, 1]] += cfg.feedback_weight * np.asarray(
                rec["u"]
            )
        for w, grad in grads.items():
            idx = np.flatnonzero(np.abs(grad.ravel()) > 1e-9 * self.h)
            xs.append(self.x[w][idx])
            ys.append(grad.ravel()[idx])
        y = np.concatenate(ys)
        train_p, train_p1 = _precisions(pairs)
        if y.size == 0:
            return None
        x = np.concatenate(xs)
        if cfg.max_samples is not None and y.size > cfg.max_samples:
            rng = np.random.default_rng([cfg.seed, t, 1])
            keep = np.sort(rng.choice(y.size, cfg.max_samples, replace=False))
            x, y = x[keep], y[keep]
        target = (y > 0).astype(np.float64) if cfg.rule == "paper" else np.sign(y)
        output = "logistic" if cfg.rule == "paper" else "linear"
        seed = int(np.random.SeedSequence([cfg.seed, t]).generate_state(1)[0])
        reg = make_regressor(cfg.regressor, self.model.n_features, output, cfg.mlp, seed)
        report = reg.fit(x, target, np.abs(y))
        eta = cfg.eta(t)
        self.add(eta, reg)
        val_p, val_p1, val_excess = self.validate()
        entry = IterationLog(
            t,
            eta,
            objective,
            objective / example_cost,
            train_p,
            train_p1,
            val_p,
            val_p1,
            int(y.size),
            report.loss,
            report.reason,
            time.perf_counter() - tic,
            val_cost_excess=val_excess,
            drives=drives,
            drive_failures=failures,
            negative_cells=sum(len(rec["cells"]) for rec in self.state.negatives),
            drive_seconds=drive_seconds,
        )
        return entry, reg, eta

    def _feedback(self, t: int, plains: dict) -> tuple[int, int, float]:
        """Drive the stretches of this iteration's plans, if a feedback round is due, and add
        the failures to the negatives; returns (drives, failures, seconds)."""
        cfg = self.config
        if self.drive is None or cfg.feedback_every == 0 or t % cfg.feedback_every:
            return 0, 0, 0.0
        tic = time.perf_counter()
        candidates, demo = [], 0
        for w, group in self.train.items():
            for (cells, _), ex in zip(plains[w], group, strict=True):
                runs = off_corridor_runs(cells, ex.cells)
                cut = [p for run in runs for p in pieces(run, cfg.feedback_cells)]
                candidates.append([Stretch(w, demo, p) for p in cut])
                demo += 1
        chosen = choose_stretches(
            candidates, cfg.feedback_drives, (cfg.seed, t, 2), set(self.state.driven)
        )
        if not chosen:
            return 0, 0, time.perf_counter() - tic
        outcomes = list(self.drive(chosen))
        if len(outcomes) != len(chosen):
            raise InputError(f"the drive function gave {len(outcomes)} outcomes for {len(chosen)}")
        failures = 0
        for stretch, outcome in zip(chosen, outcomes, strict=True):
            self.state.driven.append(stretch.key())
            m = self.maps[stretch.world_id]
            rec = negatives_of(
                stretch, outcome, m.shape, m.cell_size, m.origin, cfg.feedback_radius
            )
            if rec is not None:
                self.state.negatives.append(rec)
                failures += 1
        log.info("iteration %d: %d of %d drives failed", t, failures, len(chosen))
        return len(chosen), failures, time.perf_counter() - tic


def _train_maxent(maps, demos, config, checkpoint, resume, progress, drive) -> CostModel:
    from learch.learning.maxent import train_maxent

    if config.feedback_every or drive is not None:
        raise InputError(
            "physics feedback (feedback_every) trains LEARCH models; method 'maxent' takes none"
        )
    if resume:
        raise InputError("resume continues a LEARCH checkpoint; method 'maxent' writes none")
    del checkpoint  # MaxEnt trains in one go (seconds to minutes) and writes no checkpoint
    return train_maxent(maps, demos, config, progress=progress)


def validation_score(history: Sequence[dict[str, Any]], smoothing: int) -> float | None:
    """The early-stopping score after the last iteration of ``history``: the mean validation
    precision within one cell of its last ``smoothing`` iterations (fewer at the start).

    Parameters
    ----------
    history : sequence of dict
        :class:`IterationLog` dicts, iteration 1 first; not empty.
    smoothing : int
        Width of the trailing mean, >= 1 (1: the last iteration's own precision).

    Returns
    -------
    float or None
        None without validation demonstrations.

    Examples
    --------
    >>> history = [{"val_precision_within_one": p} for p in (0.2, 0.8, 0.5)]
    >>> round(validation_score(history, 2), 3), validation_score(history, 1)
    (0.65, 0.5)
    """
    scores = [h["val_precision_within_one"] for h in history[-smoothing:]]
    if any(s is None for s in scores):
        return None
    return math.fsum(scores) / len(scores)


def _track_best(state: TrainState, config: TrainConfig) -> None:
    """Early stopping's bookkeeping after iteration ``state.iteration`` (its log the last of
    ``state.history``): a new best iteration, or one more stale one and, after ``patience`` of
    them, ``stop_reason = "early_stopping"``.

    An iteration whose physics-feedback round saw a drive fail becomes the best whatever its
    score: its term is the first to carry those negatives, and keeping an earlier best would
    drop what the physics taught (the demonstrations' precision cannot see it)."""
    t = state.iteration
    score = validation_score(state.history, config.smoothing)
    taught = state.history[-1].get("drive_failures", 0) > 0
    if (
        t <= config.min_terms
        or taught
        or score is None
        or score > state.best_score + config.min_improvement
    ):
        state.best_iteration, state.stale = t, 0
        state.best_score = -math.inf if score is None else score
    else:
        state.stale += 1
        if state.stale >= config.patience:
            state.stop_reason = "early_stopping"


def _resume(path: Path, config: TrainConfig, digest: str) -> tuple[TrainState, Normalizer]:
    state, normalizer = read_checkpoint(path, config.to_dict(), digest)
    if state.stop_reason == "iterations" and state.iteration < config.iterations:
        state.stop_reason = None  # a larger cap continues the run
    return state, normalizer


def train(
    maps: Sequence[FeatureMap],
    demos: Sequence[Demo],
    config: TrainConfig | None = None,
    *,
    checkpoint: str | Path | None = None,
    resume: bool = False,
    progress: Callable[[IterationLog, int], None] | None = None,
    drive: Drive | None = None,
) -> CostModel:
    """Learn a cost model by LEARCH (see the module docstring for the algorithm).

    Parameters
    ----------
    maps : sequence of FeatureMap
        Raw features of every world the demonstrations walk on (all in ``config.features``,
        all with one cell size). The normaliser is fitted on all of them.
        Their slope coding must be ``config.slope_scale``; the model carries it.
    demos : sequence of Demo
        Demonstrations; each ``world_id`` must name one of ``maps``.
    config : TrainConfig, optional
    checkpoint : path, optional
        A file written atomically after every iteration.
    resume : bool
        Continue from ``checkpoint`` if it exists (its settings, except ``iterations`` and
        ``workers``, and its data must match); a missing checkpoint starts afresh.
    progress : callable, optional
        Called as ``progress(log, config.iterations)`` after every iteration.
    drive : callable, optional
        Drives stretches for physics feedback (:data:`learch.learning.feedback.Drive`), called
        every ``config.feedback_every`` iterations; needed when that is not 0.

    With ``config.method == "maxent"`` it trains by deep MaxEnt IRL instead
    (:func:`learch.learning.maxent.train_maxent`): no checkpoint, no resume, no physics feedback,
    and ``progress`` gets :class:`learch.learning.maxent.MaxEntLog` records.

    Returns
    -------
    CostModel
        Truncated to the best validation iteration; ``training`` records the configuration,
        the history, ``stop_reason`` (one of :data:`STOP_REASONS`) and ``best_iteration``.

    Raises
    ------
    InputError
        Bad maps or demonstrations (a demonstration on an unknown world, or leaving its map),
        or a checkpoint that does not belong to this run.
    FormatError
        A corrupt checkpoint.
    """
    config = config or TrainConfig()
    if config.method == "maxent":
        return _train_maxent(maps, demos, config, checkpoint, resume, progress, drive)
    if config.feedback_every and drive is None:
        raise InputError("feedback_every needs a drive function (physics feedback)")
    by_id = _check_maps(list(maps), config.features)
    _check_slope_scale(list(by_id.values()), config)
    examples = _examples(by_id, demos, config)
    digest = _digest(by_id, demos)
    ckpt = Path(checkpoint) if checkpoint is not None else None
    state, normalizer = TrainState(), None
    if resume and ckpt is not None and ckpt.exists():
        state, normalizer = _resume(ckpt, config, digest)
        log.info("resuming from %s at iteration %d", ckpt, state.iteration)
    if normalizer is None:
        normalizer = Normalizer.fit([m.features for m in by_id.values()], config.features)
    with _torch_threads(config.torch_threads):
        val_mask = _split(len(examples), config)
        trainer = _Trainer(by_id, examples, val_mask, normalizer, config, state, drive)
        for eta, reg in zip(state.etas, state.regressors, strict=True):
            trainer.add(eta, reg)
        if state.iteration == 0 and config.min_terms == 0:
            base = trainer.validate()[1]  # the constant cost C0 competes only without min_terms
            state.best_score = -math.inf if base is None else base
        while state.stop_reason is None and state.iteration < config.iterations:
            t = state.iteration + 1
            result = trainer.step(t)
            if result is None:
                state.stop_reason = "converged"
                if ckpt is not None:
                    write_checkpoint(ckpt, state, config.to_dict(), digest, normalizer)
                break
            entry, reg, eta = result
            state.iteration = t
            state.etas.append(eta)
            state.regressors.append(reg)
            state.history.append(entry.to_dict())
            _track_best(state, config)
            if state.stop_reason is None and t >= config.iterations:
                state.stop_reason = "iterations"
            if ckpt is not None:
                write_checkpoint(ckpt, state, config.to_dict(), digest, normalizer)
            if progress is not None:
                progress(entry, config.iterations)
        if state.stop_reason is None:
            state.stop_reason = "iterations"
    n = state.best_iteration
    training = {
        "config": config.to_dict(),
        "history": state.history,
        "stop_reason": state.stop_reason,
        "best_iteration": n,
        "iterations_run": state.iteration,
    }
    if config.feedback_every:
        training["feedback"] = {"negatives": state.negatives, "driven": len(state.driven)}
    return CostModel(
        config.features,
        normalizer,
        config.rule,
        config.c0,
        state.etas[:n],
        state.regressors[:n],
        trainer.h,
        training,
        slope_scale=config.slope_scale,
    )


__all__ = [
    "RULES",
    "STOP_REASONS",
    "FeatureMap",
    "IterationLog",
    "TrainConfig",
    "train",
    "validation_score",
]
