"""How should a learned cost say "impassable"? The candidate representations, measured.

Usage::

    python tools/impassable_options.py [--seeds 0 1 2] [--out runs/impassable-options.json]
                                       [--slope-scale robot]

For each seed, the full demo's worlds and demonstrations (``ExperimentConfig(seed=s)``) are made
and LEARCH is trained from the demonstrations alone (hybrid and geometric, paper and
exponentiated rules). Each trained cost ``C`` is then turned into each candidate below, and
the held-out demonstrations are planned on it. Reported per candidate: the planned paths through
cells the true cost calls impassable (of 100 per seed) and the mean precision within one cell.

- ``learned``: ``C`` as trained (the exponentiated rule's cost is unbounded above, the paper
  rule's rises by at most ``η_t`` per term);
- ``bound-κ``: the MMP cost bound: a cell costing more than ``κ`` times the most a training
  demonstration paid for any of its cells is impassable (priced :data:`BLOCKED` per metre, so
  that a start or goal there still plans);
- ``support-q``: a separate learned traversability term: a logistic MLP (LM, 5 tanh units)
  fitted to tell the training demonstrations' cells from all others (positives weighted to
  balance); a cell that scores below the ``q`` quantile of the demonstrations' own cells lies
  outside what was ever demonstrated and is impassable;
- ``spread-p``: ``C^p``, the same ranking with a wider spread (the exponentiated rule's cost
  with ``p`` times its score).

Beside them, ``oracle-AUC``: how well *any* function of a feature space can separate impassable
from passable cells, the ROC AUC on the held-out worlds of a logistic MLP fitted on the
training worlds' true labels (labels LEARCH never sees).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from learch.numerics import pin_at_startup

pin_at_startup()  # the CLI's numeric kernels, set before numpy loads (learch.numerics)

import numpy as np

from learch.evaluation.metrics import cost_ratio, precision_within_one
from learch.experiment import ExperimentConfig
from learch.experiment.data import make_demos, make_worlds
from learch.experiment.run import feature_maps, train_model
from learch.fileio import write_json
from learch.learning.regressors import MLPConfig, make_regressor
from learch.names import SLOPE_SCALES
from learch.planning.planner import plan_many, polyline_to_cells
from learch.terrain.truecost import true_cost

BLOCKED = 1e4
"""Cost per metre of a cell a candidate calls impassable."""
BOUNDS = (1.0, 1.5)
QUANTILES = (0.02, 0.05, 0.1)
POWERS = (2, 4, 8)


def _demo_cells(maps, demos, h):
    """Per training world, the boolean map of the cells its demonstrations visit."""
    out = {}
    for m in maps:
        on = np.zeros(m.shape, dtype=bool)
        for d in demos:
            if d.world_id == m.world_id:
                cells = polyline_to_cells(d.xy, h, m.origin, m.shape)
                on[cells[:, 0], cells[:, 1]] = True
        out[m.world_id] = on
    return out


def _auc(pos: np.ndarray, neg: np.ndarray) -> float:
    """The probability that a positive scores above a negative (ties count half)."""
    values = np.concatenate([pos, neg])
    ranks = np.empty(len(values))
    order = np.argsort(values, kind="mergesort")
    ranks[order] = np.arange(1, len(values) + 1)
    for v in np.unique(values):  # average the ranks of ties
        tie = values == v
        ranks[tie] = ranks[tie].mean()
    return float((ranks[: len(pos)].sum() - len(pos) * (len(pos) + 1) / 2) / (len(pos) * len(neg)))


def _classifier(x: np.ndarray, y: np.ndarray, seed: int):
    w = np.where(y > 0, 0.5 / y.mean(), 0.5 / (1 - y.mean()))
    reg = make_regressor("mlp-lm", x.shape[1], "logistic", MLPConfig(hidden=(5,)), seed)
    reg.fit(x, y.astype(np.float64), w)
    return reg


def _score(costs, worlds, demos, truths, h):
    crossing, near = 0, []
    for w in worlds:
        cost = costs[w.world_id]
        ex = [
            polyline_to_cells(d.xy, h, w.origin, cost.shape)
            for d in demos
            if d.world_id == w.world_id
        ]
        plans = plan_many(cost, np.array([e[0] for e in ex]), np.array([e[-1] for e in ex]), h)
        for (cells, _), e in zip(plans, ex, strict=True):
            near.append(precision_within_one(cells, e))
            crossing += not np.isfinite(cost_ratio(truths[w.world_id], cells, e, h))
    return {"impassable_paths": crossing, "within_one": float(np.mean(near))}


def measure(seed: int, slope_scale: str) -> dict:
    """Every candidate of every model of one seed."""
    config = ExperimentConfig(seed=seed, slope_scale=slope_scale)
    h, truth = config.cell_size, config.truth_model()
    train_worlds, test_worlds = make_worlds(config, "train"), make_worlds(config, "test")
    train_demos = make_demos(config, "train", train_worlds)
    test_demos = make_demos(config, "test", test_worlds)
    truths = {w.world_id: true_cost(w, h, truth) for w in test_worlds}
    train_truths = {w.world_id: true_cost(w, h, truth) for w in train_worlds}
    out = {}
    for space in ("hybrid", "geometric"):
        maps = feature_maps(config, train_worlds, space)
        test_maps = feature_maps(config, test_worlds, space)
        on_demo = _demo_cells(maps, train_demos, h)
        norm = None
        for rule in ("paper", "exponentiated"):
            model = train_model(config, space, rule, maps, train_demos)
            norm = model.normalizer
            learned = {m.world_id: model.cost(m.features) for m in test_maps}
            most = max(model.cost(m.features)[on_demo[m.world_id]].max() for m in maps)
            rows = {"learned": _score(learned, test_worlds, test_demos, truths, h)}
            for k in BOUNDS:
                bounded = {w: np.where(c > k * most, BLOCKED, c) for w, c in learned.items()}
                rows[f"bound-{k:g}"] = _score(bounded, test_worlds, test_demos, truths, h)
            flat = [norm.apply(m.features).reshape(-1, m.features.shape[2]) for m in maps]
            x = np.concatenate(flat)
            y = np.concatenate([on_demo[m.world_id].ravel() for m in maps])
            support = _classifier(x, y, seed)
            demo_scores = support.predict(x[y])
            for q in QUANTILES:
                floor = np.quantile(demo_scores, q)
                blocked = {}
                for m in test_maps:
                    s = support.predict(norm.apply(m.features).reshape(-1, m.features.shape[2]))
                    c = learned[m.world_id]
                    blocked[m.world_id] = np.where(s.reshape(m.shape) < floor, BLOCKED, c)
                rows[f"support-{q:g}"] = _score(blocked, test_worlds, test_demos, truths, h)
            for p in POWERS:
                spread = {w: c**p for w, c in learned.items()}
                rows[f"spread-{p}"] = _score(spread, test_worlds, test_demos, truths, h)
            out[f"{space}-{rule}"] = rows
        labels = np.concatenate([~np.isfinite(train_truths[m.world_id]).ravel() for m in maps])
        x = np.concatenate([norm.apply(m.features).reshape(-1, m.features.shape[2]) for m in maps])
        oracle = _classifier(x, labels, seed)
        aucs = []
        for m in test_maps:
            s = oracle.predict(norm.apply(m.features).reshape(-1, m.features.shape[2]))
            blocked = ~np.isfinite(truths[m.world_id]).ravel()
            aucs.append(_auc(s[blocked], s[~blocked]))
        out[f"{space}-oracle-auc"] = float(np.mean(aucs))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--slope-scale", choices=SLOPE_SCALES, default="robot")
    parser.add_argument("--out", type=Path, default=Path("runs/impassable-options.json"))
    args = parser.parse_args(argv)
    started = time.perf_counter()
    per_seed = {}
    for seed in args.seeds:
        per_seed[seed] = measure(seed, args.slope_scale)
        print(f"seed {seed} done after {time.perf_counter() - started:.0f} s", flush=True)
    models = [k for k in per_seed[args.seeds[0]] if not k.endswith("auc")]
    options = list(per_seed[args.seeds[0]][models[0]])
    print(f"\nmean over seeds {args.seeds} ({args.slope_scale} slope coding): paths through "
          "impassable cells of 100 / precision within one")  # fmt: skip
    print("| option | " + " | ".join(models) + " |")
    print("|---|" + "---|" * len(models))
    for opt in options:
        cells = []
        for m in models:
            rows = [per_seed[s][m][opt] for s in args.seeds]
            cross = np.mean([r["impassable_paths"] for r in rows])
            near = np.mean([r["within_one"] for r in rows])
            cells.append(f"{cross:.1f} / {near:.3f}")
        print(f"| {opt} | " + " | ".join(cells) + " |")
    for space in ("hybrid", "geometric"):
        aucs = [per_seed[s][f"{space}-oracle-auc"] for s in args.seeds]
        print(f"{space}: oracle AUC of impassable cells {np.mean(aucs):.3f} (per seed {aucs})")
    write_json(
        args.out,
        {
            "command": "python tools/impassable_options.py " + " ".join(sys.argv[1:]),
            "slope_scale": args.slope_scale,
            "seconds": time.perf_counter() - started,
            "seeds": per_seed,
        },
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
