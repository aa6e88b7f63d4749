"""Scoring learned cost models on held-out demonstrations, and the figures of an evaluation.

:func:`evaluate_model` re-plans every held-out demonstration on a model's cost map and scores
the paths with :mod:`learch.evaluation.metrics`; :func:`write_evaluation_figures` draws the paper's
Fig. 1-3 and the training curves of a set of evaluations (used by ``roughnav evaluate`` and
``roughnav demo``).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from learch.checks import MAX_BOOTSTRAP, check_count, check_seed, check_unique_ids
from learch.errors import InputError
from learch.evaluation.metrics import evaluate_paths, summarize, wilson_interval
from learch.grid import check_cell_size

log = logging.getLogger(__name__)

NLL = "nll"
"""The metric of the cost map itself, beside the path metrics of
:data:`learch.evaluation.metrics.METRICS`: the negative log-likelihood of a held-out
demonstration under the maximum-entropy path distribution the cost map defines
(:func:`learch.learning.maxent.path_nll`, docs/formulation.md §8), nats; ``None`` (infinite)
where the demonstration enters a cell the map makes impassable, or where the map's costs are so
low that the sum over walks diverges."""
NLL_MAX_CELLS = 40_000
"""The largest grid (cells) :func:`evaluate_model` scores the :data:`NLL` on (200 x 200): one
sparse LU per demonstration's goal costs about 10 ms on the demo's 50 x 50 grids and 0.5 s on
200 x 200, and grows faster than the cell count."""


@dataclass(frozen=True, eq=False)
class ModelEvaluation:
    """What :func:`evaluate_model` measured for one cost model over held-out demonstrations."""

    metrics: dict
    """The JSON-safe table of :func:`evaluate_paths` over the demonstrations that got a path,
    with a ``"world_id"`` and a ``"demo_index"`` list added to ``per_trajectory``, and, unless
    turned off, the ``"nll"`` of each (:data:`NLL`) in ``per_trajectory`` and ``summary``."""
    examples: list[np.ndarray]
    """One ``(M_i, 2)`` int64 example path per demonstration, in input order."""
    planned: list[np.ndarray | None]
    """One ``(K_i, 2)`` int64 planned path per demonstration; None where there was no path."""
    cost_maps: dict[str, np.ndarray]
    """World id to the model's ``(R, C)`` cost map."""
    true_costs: dict[str, np.ndarray]
    """World id to the hidden ``(R, C)`` true cost, at the model's cell size."""

    @property
    def no_path(self) -> int:
        """Number of demonstrations the model found no path for (left out of ``metrics``)."""
        return sum(p is None for p in self.planned)

    def impassable_paths(self) -> dict:
        """How many planned paths cross (or slip diagonally past) a cell that is impassable
        under the true cost: ``count`` of ``n``, their ``share`` and its Wilson 95 % interval
        ``ci95`` (:func:`learch.evaluation.metrics.wilson_interval`)."""
        ratios = self.metrics["per_trajectory"]["cost_ratio"]
        n = len(ratios)
        count = sum(1 for r in ratios if r is None or not np.isfinite(r))
        return {
            "count": count,
            "n": n,
            "share": count / n if n else None,
            "ci95": wilson_interval(count, n) if n else [None, None],
        }


def evaluate_model(
    model,
    worlds: Sequence,
    demos: Sequence,
    *,
    seed: int = 0,
    n_boot: int = 2000,
    workers: int | None = None,
    truth=None,
    nll: bool = True,
) -> ModelEvaluation:
    """Plan every held-out demonstration with a cost model and score the paths.

    For each world the model's cost map comes from ``model.world_cost(world)`` (for a
    :class:`learch.learning.costmodel.CostModel`: the world's annotations and features at the
    model's cell size), and each demonstration is re-planned between the first and the last cell of
    its rasterised track (:func:`learch.planning.planner.plan_many`). Demonstrations that get no
    path are
    counted in :attr:`ModelEvaluation.no_path` and left out of the metrics.

    Parameters
    ----------
    model : learch.learning.costmodel.CostModel
        Or any baseline with ``cell_size`` (m) and ``world_cost(world) -> (R, C)``.
    worlds : sequence of learch.world.world.World
        The held-out worlds; their ``world_id`` values must be distinct.
    demos : sequence of learch.demonstrations.tracks.Demo
        Held-out demonstrations; each must name one of ``worlds`` and lie on its grid.
    seed, n_boot :
        Bootstrap settings of :func:`summarize`.
    workers : int, optional
        Planner threads (:func:`learch.planning.planner.plan_many`).
    truth : str, TrueCostConfig or CalibratedTruth, optional
        The true cost the paths are scored against (:func:`learch.terrain.truecost.true_cost`);
        None for the calibrated one.
    nll : bool
        Also score each demonstration's :data:`NLL` under the cost map (one sparse
        factorisation per goal: about 10 ms on a 50 x 50 grid); left out (with a log message)
        when a grid has more than :data:`NLL_MAX_CELLS` cells.

    Raises
    ------
    InputError
        A demonstration of a world not given, or one that leaves its world's grid.
    """
    from learch.learning.maxent import path_nll
    from learch.planning.planner import plan_many, polyline_to_cells
    from learch.terrain.truecost import true_cost

    seed = check_seed(seed, "seed")  # before any planning: the bootstrap needs them last
    n_boot = check_count(n_boot, "n_boot", MAX_BOOTSTRAP)
    by_id = dict(zip(check_unique_ids([w.world_id for w in worlds], "worlds"), worlds, strict=True))
    if not demos:
        raise InputError("demos: no demonstrations to evaluate")
    for i, d in enumerate(demos):
        if d.world_id not in by_id:
            raise InputError(
                f"demos[{i}] belongs to world {d.world_id!r}, but the worlds given are "
                f"{sorted(by_id)}"
            )
    h = check_cell_size(model.cell_size, "model.cell_size")
    examples: list[np.ndarray | None] = [None] * len(demos)
    planned: list[np.ndarray | None] = [None] * len(demos)
    cost_maps: dict[str, np.ndarray] = {}
    true_costs: dict[str, np.ndarray] = {}
    nlls = np.full(len(demos), np.inf)
    for wid, world in by_id.items():
        index = [i for i, d in enumerate(demos) if d.world_id == wid]
        if not index:
            continue
        cost = np.asarray(model.world_cost(world), dtype=np.float64)
        if np.isnan(cost).any():
            raise InputError(
                f"{getattr(model, 'source', 'the model')}: its cost map of world {wid!r} holds "
                f"{int(np.count_nonzero(np.isnan(cost)))} NaN costs"
            )
        cost_maps[wid] = cost
        true_costs[wid] = np.asarray(true_cost(world, h, truth), dtype=np.float64)
        for i in index:
            try:
                examples[i] = polyline_to_cells(demos[i].xy, h, world.origin, cost.shape)
            except InputError as exc:
                raise InputError(f"demos[{i}] on world {wid!r}: {exc}") from None
        ends = np.array([[examples[i][0], examples[i][-1]] for i in index])
        results = plan_many(cost, ends[:, 0], ends[:, 1], h, workers=workers, on_no_path="none")
        for i, result in zip(index, results, strict=True):
            planned[i] = None if result is None else result[0]
    largest = max(c.size for c in cost_maps.values()) if cost_maps else 0
    if nll and largest > NLL_MAX_CELLS:
        log.info("NLL left out: a grid of %d cells is above NLL_MAX_CELLS", largest)
        nll = False
    for wid, cost in cost_maps.items() if nll else ():
        # a one-cell demonstration is no walk: its NLL is left out
        scored = [
            i
            for i, d in enumerate(demos)
            if d.world_id == wid and (examples[i][0] != examples[i][-1]).any()
        ]
        if scored:
            nlls[scored] = path_nll(cost, [examples[i] for i in scored], h)
    got = [i for i, p in enumerate(planned) if p is not None]
    metrics = evaluate_paths(
        [planned[i] for i in got],
        [examples[i] for i in got],
        h,
        true_costs=[true_costs[demos[i].world_id] for i in got],
        seed=seed,
        n_boot=n_boot,
    )
    metrics["per_trajectory"]["world_id"] = [demos[i].world_id for i in got]
    metrics["per_trajectory"]["demo_index"] = got
    if nll:
        values = [float(nlls[i]) for i in got]
        metrics["per_trajectory"][NLL] = [v if np.isfinite(v) else None for v in values]
        metrics["summary"][NLL] = summarize(values, seed=seed, n_boot=n_boot)
    metrics["no_path"] = len(demos) - len(got)
    return ModelEvaluation(metrics, examples, planned, cost_maps, true_costs)


def aligned_table(ev: ModelEvaluation, n: int) -> dict[str, list]:
    """Per-demonstration lists over all ``n`` demos, ``None`` where the model found no path."""
    table = ev.metrics["per_trajectory"]
    out: dict[str, list] = {}
    for key, values in table.items():
        if key == "demo_index":
            continue
        column: list = [None] * n
        for i, v in zip(table["demo_index"], values, strict=True):
            column[i] = v
        out[key] = column
    out["planned"] = [p is not None for p in ev.planned]
    return out


def write_evaluation_figures(stage: Path, names, models, worlds, demos, evaluations) -> list[str]:
    """Fig. 1-3 and the training curves into the folder ``stage``; returns the file names.

    ``names`` name the ``models`` (in order), ``evaluations`` maps each name to its
    :class:`ModelEvaluation` over ``demos`` on ``worlds``. Fig. 1 shows the first
    demonstration's world; Fig. 2 needs a hybrid and a geometric model.
    """
    from learch.evaluation.figures import (
        cost_difference_figure,
        cost_maps_figure,
        grid_extent,
        precision_figure,
        training_curves_figure,
    )
    from learch.planning.planner import cells_to_polyline
    from learch.world.aerial import aerial_image

    written = []
    first = next(i for i, d in enumerate(demos) if d.world_id in evaluations[names[0]].cost_maps)
    world = next(w for w in worlds if w.world_id == demos[first].world_id)
    wid, ev0 = world.world_id, evaluations[names[0]]
    h0 = models[0].cell_size
    extent = grid_extent(ev0.cost_maps[wid].shape, h0, world.origin)
    maps = {
        f"{n} ({m.feature_space}) learned cost": evaluations[n].cost_maps[wid]
        for n, m in zip(names, models, strict=True)
        if evaluations[n].cost_maps[wid].shape == ev0.cost_maps[wid].shape
    }
    maps["true cost (hidden)"] = ev0.true_costs[wid]
    paths = {"example": cells_to_polyline(ev0.examples[first], h0, world.origin)}
    for n, m in zip(names, models, strict=True):
        p = evaluations[n].planned[first]
        if p is not None:
            paths[f"{n} planned"] = cells_to_polyline(p, m.cell_size, world.origin)
    cost_maps_figure(
        stage / "fig1_cost_maps.png",
        maps,
        extent,
        aerial=aerial_image(world, north_up=False),
        paths=paths,
        title=f"world {wid}: learned and true costs, demonstration {first}",
    )
    written.append("fig1_cost_maps.png")

    hybrid = next(
        (n for n, m in zip(names, models, strict=True) if m.feature_space == "hybrid"), None
    )
    geometric = next(
        (n for n, m in zip(names, models, strict=True) if m.feature_space.startswith("geometric")),
        None,
    )
    if hybrid and geometric:
        g, hy = evaluations[geometric].cost_maps[wid], evaluations[hybrid].cost_maps[wid]
        if g.shape == hy.shape:
            cost_difference_figure(
                stage / "fig2_cost_difference.png", g, hy, extent, labels=(geometric, hybrid)
            )
            written.append("fig2_cost_difference.png")
    else:
        log.info("fig. 2 needs a hybrid and a geometric model; not drawn")

    table = {n: aligned_table(evaluations[n], len(demos)) for n in names}
    precision_figure(stage / "fig3_precision.png", table)
    written.append("fig3_precision.png")

    histories = {
        n: m.history for n, m in zip(names, models, strict=True) if getattr(m, "history", None)
    }
    if histories:
        training_curves_figure(stage / "training_curves.png", histories)
        written.append("training_curves.png")
    return written
