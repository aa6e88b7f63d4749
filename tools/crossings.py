"""How many of a demo run's held-out planned paths cross an impassable cell, under each truth.

Usage::

    python tools/crossings.py --run RUN [--seed 0] [--models geometric hybrid]
                              [--truths calibrated calibrated-footprint calibrated-fine]
                              [--out runs/crossings.json]

``RUN`` is the folder of a ``roughnav demo --seed S`` (its ``models/``). The held-out worlds and
demonstrations of ``ExperimentConfig(seed=S)`` are made again, every model re-plans every
held-out pair (:func:`learch.evaluation.evaluate.evaluate_model`, as ``roughnav evaluate``), and
each set of planned paths is scored against each truth: the share of paths that cross (or slip
diagonally past) a cell the truth calls impassable, with its Wilson 95 % interval. The paths are
the same under every truth; only the cells called impassable change. Nothing is driven: where
the run's ``metrics.json`` holds its MuJoCo verdicts (a demo with physics), they are split by
whether the path crosses such a cell, which says how well each truth's "impassable" predicts a
failed drive.

The upright-costs issue asks for at most 5 of 100 such paths. How often a truth's impassable
cells really stop the robot is what ``tools/bench/probe.py`` measures (``docs/benchmarks.md``,
"probe").
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from pathlib import Path

import sim  # noqa: F401  (pins the numeric kernels first)
from learch.errors import InputError
from learch.evaluation.evaluate import evaluate_model
from learch.experiment.config import ExperimentConfig
from learch.experiment.data import make_demos, make_worlds
from learch.fileio import write_json
from learch.learning.costmodel import CostModel
from learch.names import TRUTHS


def _run_verdicts(path: Path) -> dict[str, dict[int, str]]:
    """Each model's MuJoCo verdict per held-out demonstration, from a run's ``metrics.json``
    (empty where the run has none, as without physics)."""
    if not path.is_file():
        return {}
    try:
        rollouts = json.loads(path.read_text()).get("rollouts", {})
        return {m: {int(r["demo"]): r["verdict"] for r in rs} for m, rs in rollouts.items()}
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        raise InputError(f"{path}: not a demo run's metrics ({exc})") from None


def _reached_by_crossing(ev, verdicts: dict[int, str]) -> dict[str, list[int]]:
    """``[reached, driven]`` over the paths that cross an impassable cell and over the rest."""
    ratios = ev.metrics["per_trajectory"]["cost_ratio"]
    out = {"crossing": [0, 0], "clear": [0, 0]}
    for demo, ratio in zip(ev.metrics["per_trajectory"]["demo_index"], ratios, strict=True):
        if demo not in verdicts:
            continue
        key = "crossing" if ratio is None or not math.isfinite(ratio) else "clear"
        out[key][0] += verdicts[demo] == "reached"
        out[key][1] += 1
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run", type=Path, required=True, help="a roughnav demo run folder")
    parser.add_argument("--seed", type=int, default=0, help="the demo's seed (0)")
    parser.add_argument("--models", nargs="+", default=["geometric", "hybrid"])
    parser.add_argument(
        "--truths",
        nargs="+",
        choices=[t for t in TRUTHS if t != "handset"],
        default=["calibrated", "calibrated-footprint", "calibrated-fine"],
    )
    parser.add_argument("--out", type=Path, default=Path("runs/crossings.json"))
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    try:
        models = {}
        for name in args.models:
            folder = args.run / "models" / name
            if not folder.is_dir():
                raise InputError(f"{folder}: no such model folder (is --run a demo run?)")
            models[name] = CostModel.load(folder)
        verdicts = _run_verdicts(args.run / "metrics.json")
        config = ExperimentConfig(seed=args.seed)
        worlds = make_worlds(config, "test")
        demos = make_demos(config, "test", worlds)
        table = {}
        for name, model in models.items():
            for truth in args.truths:
                ev = evaluate_model(model, worlds, demos, truth=truth, nll=False, n_boot=10)
                row = table.setdefault(name, {})[truth] = ev.impassable_paths()
                line = (
                    f"{name:>18} under {truth:<21}: {row['count']:>3} / {row['n']} paths "
                    f"cross an impassable cell ({row['share']:.0%}, Wilson 95 % "
                    f"[{row['ci95'][0]:.2f}, {row['ci95'][1]:.2f}])"
                )
                if name in verdicts:
                    row["reached"] = reached = _reached_by_crossing(ev, verdicts[name])
                    line += (
                        f"; reached {reached['crossing'][0]}/{reached['crossing'][1]} of those, "
                        f"{reached['clear'][0]}/{reached['clear'][1]} of the others"
                    )
                print(line)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    write_json(args.out, {"run": str(args.run), "seed": args.seed, "crossings": table})
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
