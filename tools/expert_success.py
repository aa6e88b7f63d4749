"""How often the expert's own held-out paths arrive, over several seeds of the demo's setup.

Usage::

    python tools/expert_success.py [--seeds 0 1 2] [--truth calibrated] [--rollouts 100]
                                   [--workers 2] [--out runs/expert-success.json]

For each seed, the held-out worlds and demonstrations of ``ExperimentConfig(seed=s, truth=...)``
(the full demo's configuration: what ``roughnav demo --seed s`` drives as ``expert``) are made,
the first ``--rollouts`` demonstrations are driven exactly as the demo drives them
(:func:`sim.pipeline.drive_all`), and every failure is explained by class
(:mod:`sim.failures`). Nothing is trained, so a seed costs about two minutes on two cores.
"""

from __future__ import annotations

import argparse
import collections
import os
import sys
import time
from pathlib import Path

import sim  # noqa: F401  (pins the numeric kernels first)
from learch.evaluation.metrics import wilson_interval
from learch.experiment.config import ExperimentConfig
from learch.experiment.data import make_demos, make_worlds
from learch.fileio import write_json
from learch.names import TRUTHS
from sim.failures import explain_failures
from sim.pipeline import EXPERT, drive_all, failure_truth
from sim.workers import worker_pool


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--truth", choices=TRUTHS, default="calibrated")
    parser.add_argument("--rollouts", type=int, default=100)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--out", type=Path, default=Path("runs/expert-success.json"))
    args = parser.parse_args(argv)
    per_seed, total, reached = {}, 0, 0
    for seed in args.seeds:
        started = time.perf_counter()
        config = ExperimentConfig(seed=seed, truth=args.truth)
        worlds = make_worlds(config, "test")
        demos = make_demos(config, "test", worlds)
        paths = {EXPERT: [d.xy if i < args.rollouts else None for i, d in enumerate(demos)]}
        with worker_pool(max_workers=args.workers) as pool:
            driven = drive_all(worlds, paths, demos, pool, lambda items, _: items)
        failures = explain_failures(worlds, demos, driven, failure_truth(config))[EXPERT]
        verdicts = collections.Counter(r.verdict for _, r in driven[EXPERT])
        n, k = sum(verdicts.values()), verdicts.get("reached", 0)
        total, reached = total + n, reached + k
        per_seed[seed] = {
            "rollouts": n,
            "reached": k,
            "success_rate": k / n,
            "wilson95": wilson_interval(k, n),
            "verdicts": dict(verdicts),
            "failures": failures,
            "wall_s": time.perf_counter() - started,
        }
        print(
            f"seed {seed}: {k}/{n} reached ({k / n:.0%}), failures by class "
            f"{dict(collections.Counter(f['class'] for f in failures))}",
            flush=True,
        )
        for f in failures:
            print(f"  demo {f['demo']} on {f['world']}: {f['class']}, {f['detail']}")
    result = {
        "truth": args.truth,
        "seeds": per_seed,
        "all": {
            "rollouts": total,
            "reached": reached,
            "success_rate": reached / total,
            "wilson95": wilson_interval(reached, total),
        },
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_json(args.out, result)
    print(
        f"all seeds: {reached}/{total} reached ({reached / total:.1%}, Wilson 95 % "
        f"[{result['all']['wilson95'][0]:.3f}, {result['all']['wilson95'][1]:.3f}]); wrote "
        f"{args.out}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
