"""``roughnav demo [--quick] [--out runs/demo] [--seed S] [--force]``: the whole story.

Builds training and held-out worlds, makes expert demonstrations, trains a hybrid and a
geometric LEARCH cost model, evaluates them on the held-out demonstrations against the
shortest-path baseline, drives every planned path and the expert's own in MuJoCo, and writes
``metrics.json``, the figures, ``run.rrd`` and ``report.md`` into the run folder. See
:mod:`sim.demo` for the stages and :class:`sim.demo.DemoConfig` for the settings.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from sim.commands._common import progress, staged_run_folder


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``demo`` command."""
    p = subparsers.add_parser(
        "demo",
        help="run the whole pipeline on the bundled defaults (train, evaluate, drive, report)",
        description=__doc__.split("\n\n")[1],
    )
    p.add_argument("--quick", action="store_true", help="a reduced run (about a minute or two)")
    p.add_argument("--out", default="runs/demo", metavar="RUN/", help="run folder (runs/demo)")
    p.add_argument("--seed", type=int, default=0, help="seed of every random choice (0)")
    p.add_argument("--force", action="store_true", help="replace an existing run folder")
    p.add_argument("--rule", choices=("paper", "exponentiated"), default=None, help="LEARCH rule")
    p.add_argument("--workers", type=int, default=None, help="processes/threads (all cores)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``roughnav demo``."""
    from sim.demo import BASELINE, EXPERT, DemoConfig, run_demo

    changes = {"seed": args.seed, "workers": args.workers}
    if args.rule:
        changes["rule"] = args.rule
    config = DemoConfig.quick(**changes) if args.quick else DemoConfig(**changes)
    out = Path(args.out)
    if not out.parent.exists():
        out.parent.mkdir(parents=True)
    started = time.perf_counter()
    with staged_run_folder(out, args.force) as stage:
        metrics = run_demo(config, stage, progress=lambda items, desc: progress(items, desc))
    minutes = (time.perf_counter() - started) / 60
    print(f"roughnav demo finished in {minutes:.1f} min -> {out}/")
    for name, summary in metrics["learning"].items():
        p1 = _fmt(summary["precision_within_one"]["median"], ".2f")
        cr = _fmt(summary.get("cost_ratio", {}).get("median"), ".3f")
        print(f"  {name:>10}: held-out precision within one cell {p1}, true-cost ratio {cr}")
    for name in (EXPERT, *config.features, BASELINE):
        t = metrics["traversal"].get(name)
        if t and t["n"]:
            print(f"  {name:>10}: {t['success_rate']:.0%} of {t['n']} rollouts reached the goal")
    print(f"  report: {out}/report.md   recording: rerun {out}/run.rrd")
    return 0


def _fmt(value, spec: str) -> str:
    """A number for the summary; ``None`` (a non-finite value in metrics.json) reads "inf"."""
    return "inf" if value is None else format(value, spec)
