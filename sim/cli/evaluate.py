"""``roughnav evaluate`` and ``roughnav plan``: score learned cost models, plan with one.

``roughnav evaluate --model M/ [--model M2/ ...] --world W.npz [--world ...] --demos D.geojson
--out E/`` re-plans every held-out demonstration with each model and writes, into the run
folder ``E/`` (built in a staged sibling and moved into place only when complete):

- ``metrics.json``: ``learning`` (model name to metric to median, bootstrap 95 % interval,
  mean and count), ``per_trajectory`` (model name to per-demonstration lists, ``None`` where a
  model found no path or a value is not finite), ``models``, ``no_path`` and the inputs;
- ``fig1_cost_maps.png`` (aerial image, each model's cost, the true cost, with one demonstration
  and its planned paths), ``fig2_cost_difference.png`` (when a hybrid and a geometric model are
  both given), ``fig3_precision.png`` and, when the models carry training logs,
  ``training_curves.png``.

``roughnav plan --model M/ --world W.npz --start X,Y --goal X,Y --out path.geojson`` plans one
path on the model's cost map and writes it as a GeoJSON LineString of cell centres in metres.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from learch.errors import InputError
from learch.names import FEATURE_SPACES
from sim.cli._checks import check_workers, parse_xy, read_tracks
from sim.cli._options import add_truth_options, truth_from_args
from sim.cli._outputs import (
    add_output_options,
    check_output_file,
    check_run_folder,
    staged_run_folder,
)

log = logging.getLogger(__name__)


EVALUATION_FORMAT = "roughnav.evaluation"
EVALUATION_VERSION = 1


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``evaluate`` and ``plan`` commands."""
    p = subparsers.add_parser(
        "evaluate",
        help="score learned cost models on held-out demonstrations (metrics.json + figures)",
        description="Re-plan every held-out demonstration with each model and write "
        "metrics.json (medians with bootstrap 95% intervals, per-trajectory lists) and the "
        "figures (Fig. 1-3, training curves) into the run folder OUT. The folder is built "
        "beside OUT and moved into place only when complete.",
    )
    p.add_argument(
        "--model",
        action="append",
        required=True,
        metavar="M/",
        help="a cost model folder (repeat to compare models)",
    )
    p.add_argument(
        "--world",
        action="append",
        required=True,
        metavar="W.npz",
        help="a held-out world (repeat for several)",
    )
    p.add_argument(
        "--demos",
        required=True,
        metavar="D.geojson",
        help="held-out demonstrations on those worlds (GeoJSON), or one track (.csv of x,y "
        "rows) with a single --world",
    )
    add_output_options(
        p,
        required=True,
        metavar="E/",
        help="run folder to write",
        force_help="replace an existing run folder",
    )
    p.add_argument(
        "--features",
        choices=FEATURE_SPACES,
        default=None,
        help="refuse models trained on another feature space",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap intervals")
    from learch.checks import MAX_BOOTSTRAP

    p.add_argument(
        "--n-boot", type=int, default=2000, help=f"bootstrap resamples, 1 to {MAX_BOOTSTRAP} (2000)"
    )
    p.add_argument("--workers", type=int, default=None, help="planner threads (default: all)")
    add_truth_options(p)
    p.set_defaults(func=run_evaluate)

    q = subparsers.add_parser(
        "plan",
        help="plan one path on a model's learned cost map (GeoJSON out)",
        description="Plan the cheapest 8-connected path between two points (metres) on the "
        "cost map a model assigns to a world, and write it as a GeoJSON LineString of cell "
        "centres.",
        epilog="Write a negative coordinate with '=', e.g. --start=-5,3.",
    )
    q.add_argument("--model", required=True, metavar="M/", help="a cost model folder")
    q.add_argument("--world", required=True, metavar="W.npz", help="the world to plan on")
    q.add_argument("--start", required=True, metavar="X,Y", help="start point, metres")
    q.add_argument("--goal", required=True, metavar="X,Y", help="goal point, metres")
    add_output_options(
        q,
        required=True,
        metavar="path.geojson",
        help="file to write",
        force_help="replace an existing output file",
    )
    q.add_argument(
        "--features",
        choices=FEATURE_SPACES,
        default=None,
        help="refuse a model trained on another feature space",
    )
    add_truth_options(q)
    q.set_defaults(func=run_plan)


def _model_names(folders: list[str]) -> list[str]:
    """Short, distinct names for model folders: the folder name, suffixed on a clash."""
    names: list[str] = []
    for folder in folders:
        base = Path(folder).resolve().name or "model"
        name, k = base, 2
        while name in names:
            name, k = f"{base}-{k}", k + 1
        names.append(name)
    return names


def _load_model(folder: str, feature_space: str | None):
    """Load a cost model; with ``feature_space``, refuse one trained on another space."""
    from learch.learning.costmodel import CostModel

    model = CostModel.load(folder)
    if feature_space is not None and model.feature_space != feature_space:
        raise InputError(
            f"--model {folder}: trained on feature space {model.feature_space!r}, but --features "
            f"asks for {feature_space!r}"
        )
    return model


def _model_info(model, folder: str) -> dict:
    return {
        "path": str(folder),
        "feature_space": model.feature_space,
        "rule": model.rule,
        "cell_size": model.cell_size,
        "slope_scale": model.slope_scale,
        "n_terms": model.n_terms,
        "iterations": len(model.history),
    }


def _load_worlds(paths: list[str]) -> list:
    from learch.checks import check_unique_ids
    from learch.world.world import load_world

    worlds = [load_world(path) for path in paths]
    check_unique_ids([w.world_id for w in worlds], "--world", paths)
    return worlds


def run_evaluate(args: argparse.Namespace) -> int:
    """Evaluate each ``--model`` on the held-out ``--demos``; write metrics and figures."""
    from learch.checks import MAX_BOOTSTRAP, check_count, check_seed
    from learch.evaluation.evaluate import aligned_table, evaluate_model, write_evaluation_figures
    from learch.fileio import write_json

    seed = check_seed(args.seed, "--seed")
    n_boot = check_count(args.n_boot, "--n-boot", limit=MAX_BOOTSTRAP)
    workers = check_workers(args.workers)
    inputs = [*args.model, *args.world, args.demos]
    check_run_folder(args.out, inputs, args.force)
    truth = truth_from_args(args)
    names = _model_names(args.model)
    models = [_load_model(folder, args.features) for folder in args.model]
    worlds = _load_worlds(args.world)
    demos = read_tracks(args.demos, worlds, cell_size=min(m.cell_size for m in models))
    with staged_run_folder(args.out, args.force, inputs) as stage:
        evaluations = {}
        for name, model, folder in zip(names, models, args.model, strict=True):
            log.info(
                "evaluating %s (%s) on %d demonstrations", name, model.feature_space, len(demos)
            )
            try:
                evaluations[name] = evaluate_model(
                    _FiniteCosts(model, folder),
                    worlds,
                    demos,
                    seed=seed,
                    n_boot=n_boot,
                    workers=workers,
                    truth=truth,
                )
            except BadModelError:
                raise
            except InputError as exc:
                raise InputError(f"--model {name} with --demos {args.demos}: {exc}") from None
        result = {
            "format": EVALUATION_FORMAT,
            "version": EVALUATION_VERSION,
            "demos": str(args.demos),
            "n_demos": len(demos),
            "worlds": [w.world_id for w in worlds],
            "bootstrap": {"seed": seed, "n_boot": n_boot},
            "models": {
                n: _model_info(m, f) for n, m, f in zip(names, models, args.model, strict=True)
            },
            "learning": {n: ev.metrics["summary"] for n, ev in evaluations.items()},
            "per_trajectory": {n: aligned_table(ev, len(demos)) for n, ev in evaluations.items()},
            "no_path": {n: ev.no_path for n, ev in evaluations.items()},
        }
        result["figures"] = write_evaluation_figures(
            stage, names, models, worlds, demos, evaluations
        )
        write_json(stage / "metrics.json", result)
    for name in names:
        s = result["learning"][name]
        print(
            f"{name}: precision {_fmt(s['precision']['median'])}, within one "
            f"{_fmt(s['precision_within_one']['median'])}, cost ratio "
            f"{_fmt(s['cost_ratio']['median'])}"
            + (f", NLL {_fmt(s['nll']['median'])}" if "nll" in s else "")
            + f" (medians over {s['precision']['n']})"
        )
    print(f"wrote {args.out}")
    return 0


class BadModelError(InputError):
    """A cost model whose costs are not numbers: the model is at fault, not the terrain."""


def check_costs(cost, folder, world) -> None:
    """Refuse a cost map of the model in ``folder`` that holds NaN (a broken model)."""
    import numpy as np

    bad = int(np.count_nonzero(np.isnan(cost)))
    if bad:
        raise BadModelError(
            f"--model {folder}: the model gives NaN costs on {bad} of {cost.size} cells of "
            f"world {world.world_id!r}; it is not a usable model"
        )


class _FiniteCosts:
    """A cost model whose every cost map goes through :func:`check_costs`."""

    def __init__(self, model, folder) -> None:
        self._model, self._folder = model, folder

    def __getattr__(self, name: str):
        return getattr(self._model, name)

    def world_cost(self, world):
        import numpy as np

        cost = np.asarray(self._model.world_cost(world), dtype=np.float64)
        check_costs(cost, self._folder, world)
        return cost


def _fmt(value) -> str:
    return "n/a" if value is None else f"{value:.3f}"


def run_plan(args: argparse.Namespace) -> int:
    """Plan one path from ``--start`` to ``--goal`` on the model's cost map of ``--world``."""
    import numpy as np

    from learch.demonstrations.tracks import Demo, save_geojson
    from learch.grid import inside, xy_to_cells
    from learch.planning.planner import cells_to_polyline, plan
    from learch.terrain.truecost import true_cost
    from learch.world.world import load_world

    start, goal = parse_xy(args.start, "--start"), parse_xy(args.goal, "--goal")
    out = check_output_file(args.out, (args.model, args.world), args.force)
    truth_model = truth_from_args(args)
    model = _load_model(args.model, args.features)
    world = load_world(args.world)
    h = model.cell_size
    cost = np.asarray(model.world_cost(world), dtype=np.float64)
    check_costs(cost, args.model, world)
    truth = np.asarray(true_cost(world, h, truth_model))
    x0, y0 = world.origin
    x1, y1 = x0 + cost.shape[1] * h, y0 + cost.shape[0] * h
    cells = []
    for name, xy in (("--start", start), ("--goal", goal)):
        outside = not (x0 <= xy[0] < x1 and y0 <= xy[1] < y1)
        cell = None if outside else xy_to_cells(np.array(xy), h, world.origin)
        if cell is None or not inside(cell, cost.shape):
            raise InputError(
                f"{name} {xy} m lies outside the map of {args.world}: x must be in "
                f"[{x0:g}, {x1:g}) and y in [{y0:g}, {y1:g}) m"
            )
        r, c = (int(v) for v in cell)
        if not np.isfinite(truth[r, c]) or not np.isfinite(cost[r, c]) or cost[r, c] <= 0:
            raise InputError(
                f"{name} {xy} m lies in an impassable area of {args.world} (cell ({r}, {c}) of "
                f"{h:g} m); choose a passable point"
            )
        cells.append((r, c))
    path, total = plan(cost, cells[0], cells[1], h)
    xy = cells_to_polyline(path, h, world.origin)
    save_geojson([Demo(world.world_id, xy)], out, crs=world.crs)
    print(
        f"wrote {out}: {len(path)} cells, {_length(xy):.1f} m, learned cost {total:.3g}, "
        f"true cost {_true(truth, path, h)}"
    )
    return 0


def _length(xy) -> float:
    import numpy as np

    return float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum())


def _true(truth, path, h) -> str:
    from learch.planning.planner import path_cost

    return f"{path_cost(truth, path, h):.3g}"
