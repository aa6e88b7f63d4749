"""``roughnav demo``: the whole pipeline on the bundled defaults (see :data:`DESCRIPTION`)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from learch.names import FEATURE_SOURCES, REGRESSORS, SLOPE_SCALES, TRUTHS, WORLD_KINDS
from sim.cli._checks import add_executor_option, progress
from sim.cli._options import add_config_options, config_from_args
from sim.cli._outputs import add_output_options, staged_run_folder

DESCRIPTION = """\
Builds training and held-out worlds, makes expert demonstrations, trains a hybrid and a
geometric LEARCH cost model, evaluates them on the held-out demonstrations against the
shortest-path baseline, drives every planned path and the expert's own in MuJoCo, and writes
metrics.json, the figures, run.rrd (rerun), report.md and the MuJoCo scene into the run folder.

Every field of the demo configuration is also an option (--train-demos 50, --features
hybrid,geometric5, --no-human-noise, ...); options given with --quick change the quick
configuration."""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``demo`` command."""
    p = subparsers.add_parser(
        "demo",
        help="run the whole pipeline on the bundled defaults (train, evaluate, drive, report)",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--quick", action="store_true", help="a reduced run (a few minutes at most)")
    add_output_options(
        p,
        default="runs/demo",
        metavar="RUN/",
        help="run folder (runs/demo)",
        force_help="replace an existing run folder",
    )
    add_executor_option(p, "the rollouts and physics feedback's drives")
    from sim.pipeline import DemoConfig

    add_config_options(
        p,
        DemoConfig,
        title="settings (DemoConfig fields; defaults: the full demo)",
        choices={
            "kind": WORLD_KINDS,
            "regressor": REGRESSORS,
            "truth": TRUTHS,
            "slope_scale": SLOPE_SCALES,
            "features_from": FEATURE_SOURCES,
        },
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``roughnav demo``."""
    from sim.executors import open_executor, parse_executor
    from sim.pipeline import DemoConfig, run_demo

    spec = parse_executor(args.executor)
    config = config_from_args(args, DemoConfig, base=DemoConfig.quick() if args.quick else None)
    out = Path(args.out)
    started = time.perf_counter()
    with staged_run_folder(out, args.force, parents=True) as stage:
        if not spec.is_cluster:  # the demo's own pool, whose CPU its timings count
            metrics = run_demo(config, stage, progress=progress)
        else:
            with open_executor(spec) as executor:
                metrics = run_demo(config, stage, progress, executor, executor_name=str(spec))
    minutes = (time.perf_counter() - started) / 60
    print(f"roughnav demo finished in {minutes:.1f} min -> {out}/")
    for name, summary in metrics["learning"].items():
        p1 = _fmt(summary["precision_within_one"]["median"], ".2f")
        cr = _fmt(summary.get("cost_ratio", {}).get("median"), ".3f")
        print(f"  {name:>10}: held-out precision within one cell {p1}, true-cost ratio {cr}")
    for name, t in metrics["traversal"].items():
        if t["n"]:
            print(f"  {name:>10}: {t['success_rate']:.0%} of {t['n']} rollouts reached the goal")
    print(f"  report: {out}/report.md   recording: rerun {out}/run.rrd")
    return 0


def _fmt(value, spec: str) -> str:
    """A number for the summary; ``None`` (a non-finite value in metrics.json) reads "inf"."""
    return "inf" if value is None else format(value, spec)
