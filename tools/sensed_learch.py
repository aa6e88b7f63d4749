"""LEARCH on sensed entities against LEARCH on annotated ones, same worlds and pairs.

Usage::

    python tools/sensed_learch.py [--seed 0] [--rollouts 50] [--workers 2]
                                  [--out runs/sensed-learch.json]

The full demo's setup (``ExperimentConfig(seed=s)``: 2 training and 2 held-out ``mixed``
worlds, 100 + 100 exact demonstrations under the calibrated truth) is made once. Each world is
then coded twice:

- ``annotated``: :func:`learch.terrain.annotate.annotate`, from the ground truth (the default
  of every command);
- ``sensed``: an aerial LiDAR survey of the world (:func:`sim.lidar.survey`, the default
  :class:`sim.configs.LidarConfig`) coded by :func:`learch.terrain.sensed.annotate_cloud`.

For each feature space (hybrid, geometric) and each coding, LEARCH (exponentiated rule, the
demo's settings) is trained on the training worlds' features of that coding and evaluated on
the held-out worlds' features of the *same* coding: the demonstrations, their start and goal
cells and the hidden true cost they are scored against are the same for both. The first
``--rollouts`` held-out planned paths of every model are driven in MuJoCo on the held-out
worlds (:func:`sim.batch.drive_batch`, the demo's rollout settings). Printed: a table of mean
precision, mean precision within one cell, planned paths through impassable cells and reached
/ flipped rollouts (Wilson 95 % intervals); everything also goes to ``--out`` as JSON.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from learch.numerics import pin_at_startup

pin_at_startup()  # the CLI's numeric kernels, set before numpy loads (learch.numerics)

import numpy as np

from learch.evaluation.evaluate import evaluate_model
from learch.evaluation.metrics import wilson_interval
from learch.experiment import CodedCost, ExperimentConfig, feature_maps
from learch.experiment.data import make_demos, make_worlds
from learch.experiment.run import train_model
from learch.fileio import write_json
from learch.planning.planner import cells_to_polyline
from learch.terrain.annotate import annotate
from learch.terrain.sensed import annotate_cloud
from sim.batch import drive_batch
from sim.lidar import survey
from sim.workers import process_pool

CODINGS = ("annotated", "sensed")
SPACES = ("hybrid", "geometric")


def code_worlds(config: ExperimentConfig, worlds: list) -> dict:
    """``{coding: {world_id: Annotations}}`` for ``worlds``; also the seconds the sensing took."""
    out: dict = {c: {} for c in CODINGS}
    seconds = 0.0
    for w in worlds:
        out["annotated"][w.world_id] = annotate(w, config.cell_size, slope_scale=config.slope_scale)
        tic = time.perf_counter()
        cloud = survey(w)
        ann, report = annotate_cloud(cloud, w, config.cell_size, slope_scale=config.slope_scale)
        seconds += time.perf_counter() - tic
        out["sensed"][w.world_id] = ann
        sparse = int(np.count_nonzero(report.sparse))
        print(
            f"  {w.world_id}: {len(cloud.xyz)} returns, {sparse} sparse cells, sensed in "
            f"{time.perf_counter() - tic:.1f} s"
        )
    out["seconds"] = seconds
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rollouts", type=int, default=50)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--out", type=Path, default=Path("runs/sensed-learch.json"))
    args = parser.parse_args(argv)
    config = ExperimentConfig(seed=args.seed, workers=args.workers)
    train_worlds, test_worlds = make_worlds(config, "train"), make_worlds(config, "test")
    train_demos = make_demos(config, "train", train_worlds)
    test_demos = make_demos(config, "test", test_worlds)
    print("coding the worlds")
    coded = code_worlds(config, train_worlds + test_worlds)
    by_id = {w.world_id: w for w in test_worlds}
    rows: dict = {}
    pool = process_pool(max_workers=args.workers)
    try:
        for space in SPACES:
            for coding in CODINGS:
                name = f"{space} [{coding}]"
                maps = feature_maps(config, train_worlds, space, coded[coding])
                tic = time.perf_counter()
                model = train_model(config, space, "exponentiated", maps, train_demos)
                train_s = time.perf_counter() - tic
                ev = evaluate_model(
                    CodedCost(model, coded[coding]), test_worlds, test_demos, workers=args.workers
                )
                crossing = ev.impassable_paths()
                paths: dict = {}
                for demo, cells in list(zip(test_demos, ev.planned, strict=True))[: args.rollouts]:
                    if cells is not None:
                        origin = by_id[demo.world_id].origin
                        paths.setdefault(demo.world_id, []).append(
                            cells_to_polyline(cells, config.cell_size, origin)
                        )
                verdicts: dict = {}
                for wid, world_paths in paths.items():
                    for rollout in drive_batch(by_id[wid], world_paths, executor=pool):
                        verdicts[rollout.verdict] = verdicts.get(rollout.verdict, 0) + 1
                driven = sum(verdicts.values())
                summary = ev.metrics["summary"]
                rows[name] = {
                    "precision": summary["precision"]["mean"],
                    "within_one": summary["precision_within_one"]["mean"],
                    "terms": model.n_terms,
                    "train_s": train_s,
                    "impassable_paths": [crossing["count"], crossing["n"]],
                    "verdicts": verdicts,
                    "reached_ci95": wilson_interval(verdicts.get("reached", 0), driven),
                    "flipped_ci95": wilson_interval(verdicts.get("flipped", 0), driven),
                    "driven": driven,
                }
                print(f"{name}: {rows[name]}", flush=True)
    finally:
        pool.shutdown(cancel_futures=True)
    lines = [
        "| model [coding] | precision | within one | paths through impassable cells "
        "| reached | flipped | terms |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, r in rows.items():
        n = r["driven"]
        reached, flipped = r["verdicts"].get("reached", 0), r["verdicts"].get("flipped", 0)
        lo, hi = r["reached_ci95"]
        lines.append(
            f"| {name} | {r['precision']:.3f} | {r['within_one']:.3f} "
            f"| {r['impassable_paths'][0]}/{r['impassable_paths'][1]} "
            f"| {reached}/{n} [{lo:.2f}, {hi:.2f}] | {flipped}/{n} | {r['terms']} |"
        )
    table = "\n".join(lines)
    print(table)
    command = "python tools/sensed_learch.py " + " ".join(
        argv if argv is not None else sys.argv[1:]
    )
    write_json(
        args.out,
        {
            "command": command.strip(),
            "seed": args.seed,
            "sensing_seconds": coded["seconds"],
            "rows": rows,
            "table": table,
        },
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
