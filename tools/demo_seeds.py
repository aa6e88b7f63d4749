"""Compare the models of several ``roughnav demo`` runs (one per seed) across seeds.

Usage::

    for s in 0 1 2 3 4; do roughnav demo --methods learch,maxent --rollouts 50 --seed $s \\
        --out runs/demo-s$s; done
    python tools/demo_seeds.py runs/demo-s0 runs/demo-s1 runs/demo-s2 runs/demo-s3 runs/demo-s4

Each run folder holds the ``metrics.json`` of one demo. Per model: precision and precision
within one cell (mean over the seeds of each seed's mean over its held-out demonstrations,
Student-t 95 % interval across seeds), the median cost ratio and NLL of each seed, the planned
paths through truly impassable cells and, for the driven models, the MuJoCo rollouts that reached
the goal and that flipped, pooled over the seeds with Wilson 95 % intervals. The paired
comparisons (geometric against hybrid, each MaxEnt model against the LEARCH model of its feature
space, geometric MaxEnt against hybrid MaxEnt) are sign tests seed by seed
(:mod:`learch.evaluation.seeds`) and, for reaching the goal, also rollout by rollout over the
same held-out pairs (a win: ``a`` reached and ``b`` did not).

Writes the tables to stdout and the numbers to ``--json`` (default
``tools/bench/results/demo_seeds.json``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from learch.numerics import pin_at_startup

pin_at_startup()  # the CLI's numeric kernels, set before numpy loads (learch.numerics)

from learch.errors import InputError
from learch.evaluation.metrics import wilson_interval
from learch.evaluation.seeds import (
    across_seeds,
    compare_seeds,
    format_mean,
    format_paired,
    format_per_seed,
    seed_values,
    sign_test,
)
from learch.fileio import write_json

EXPERT = "expert"


def load(folders: list[Path]) -> list[dict]:
    """The ``metrics.json`` of each demo run folder, in the order given; one seed each."""
    runs = []
    for folder in folders:
        path = folder / "metrics.json"
        try:
            runs.append(json.loads(path.read_text()))
        except (OSError, ValueError) as exc:
            raise InputError(f"cannot read {path}: {exc}") from None
    seeds = [r["config"]["seed"] for r in runs]
    if len(set(seeds)) != len(seeds):
        raise InputError(f"the runs must have different seeds, got {seeds}")
    return runs


def pairs(names: list[str]) -> list[tuple[str, str]]:
    """The comparisons among ``names`` (the models present in every run)."""
    out = [(a, b) for a, b in (("geometric", "hybrid"), ("geometric-maxent", "hybrid-maxent"))]
    out += [(f"{space}-maxent", space) for space in ("hybrid", "geometric", "geometric5")]
    return [(a, b) for a, b in out if a in names and b in names]


def reached_by_rollout(runs: list[dict], a: str, b: str) -> dict:
    """Wins/ties/losses of ``a`` against ``b`` on the same held-out pairs of every seed: a win
    is a pair that ``a`` drove to the goal and ``b`` did not."""
    wins = ties = losses = 0
    for run in runs:
        ra = {r["demo"]: r["verdict"] == "reached" for r in run["rollouts"][a]}
        rb = {r["demo"]: r["verdict"] == "reached" for r in run["rollouts"][b]}
        for demo in ra.keys() & rb.keys():
            if ra[demo] == rb[demo]:
                ties += 1
            elif ra[demo]:
                wins += 1
            else:
                losses += 1
    return {"wins": wins, "ties": ties, "losses": losses, "p": sign_test(wins, losses)}


def pooled_verdicts(runs: list[dict], name: str) -> dict:
    """Rollouts of ``name`` that reached the goal and that flipped, over every run."""
    n = sum(r["traversal"][name]["n"] for r in runs)
    reached = sum(r["traversal"][name]["verdicts"].get("reached", 0) for r in runs)
    flipped = sum(r["traversal"][name]["verdicts"].get("flipped", 0) for r in runs)
    return {
        "n": n,
        "reached": reached,
        "reached_ci95": wilson_interval(reached, n),
        "flipped": flipped,
        "flipped_ci95": wilson_interval(flipped, n),
    }


def summarise(runs: list[dict]) -> dict:
    """Across-seed numbers, pooled verdicts and paired comparisons of ``runs``."""
    per_seed = [seed_values(r) for r in runs]
    across = across_seeds(per_seed)
    driven = [n for n in runs[0]["traversal"] if all(n in r["traversal"] for r in runs)]
    comparisons = {}
    for a, b in pairs(list(across)):
        entry = {"seeds": compare_seeds(per_seed, a, b)}
        if a in driven and b in driven:
            entry["rollouts_reached"] = reached_by_rollout(runs, a, b)
        comparisons[f"{a} vs {b}"] = entry
    return {
        "seeds": [r["config"]["seed"] for r in runs],
        "across_seeds": across,
        "verdicts": {name: pooled_verdicts(runs, name) for name in driven},
        "impassable": {
            name: [
                sum(r["impassable_paths"][name]["count"] for r in runs),
                sum(r["impassable_paths"][name]["n"] for r in runs),
            ]
            for name in across
            if all(name in r.get("impassable_paths", {}) for r in runs)
        },
        "paired": comparisons,
    }


def _share(count: int, n: int, interval: list[float] | None = None) -> str:
    text = f"{count}/{n}"
    return text if interval is None else f"{text} [{interval[0]:.2f}, {interval[1]:.2f}]"


def tables(summary: dict) -> str:
    """The two Markdown tables: numbers per model, then the comparisons."""
    n = len(summary["seeds"])
    lines = [
        f"| model | precision | within one | cost ratio: median of {n} seeds (each) "
        "| NLL (nats): median (each) | paths through impassable cells | reached | flipped |",
        "|---|---|---|---|---|---|---|---|",
    ]
    names = list(summary["across_seeds"]) + [
        n for n in summary["verdicts"] if n not in summary["across_seeds"]
    ]
    for name in names:
        row = summary["across_seeds"].get(name, {})
        v = summary["verdicts"].get(name)
        imp = summary["impassable"].get(name)
        lines.append(
            f"| {name} | {format_mean(row.get('precision'))} "
            f"| {format_mean(row.get('within_one'))} | {format_per_seed(row.get('cost_ratio'))} "
            f"| {format_per_seed(row.get('nll'), 1)} | {_share(*imp) if imp else '-'} "
            f"| {_share(v['reached'], v['n'], v['reached_ci95']) if v else '-'} "
            f"| {_share(v['flipped'], v['n']) if v else '-'} |"
        )
    compare = [
        "| comparison | seeds: within one | seeds: cost ratio | seeds: NLL | seeds: impassable "
        "| seeds: reached | rollouts: reached |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, c in summary["paired"].items():
        s = c["seeds"]
        compare.append(
            f"| {label} | {format_paired(s.get('within_one'))} "
            f"| {format_paired(s.get('cost_ratio'))} | {format_paired(s.get('nll'))} "
            f"| {format_paired(s.get('impassable'))} | {format_paired(s.get('reached'))} "
            f"| {format_paired(c.get('rollouts_reached'))} |"
        )
    return "\n".join(lines) + "\n\n" + "\n".join(compare) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="demo run folders, one per seed")
    parser.add_argument("--json", type=Path, default=Path("tools/bench/results/demo_seeds.json"))
    args = parser.parse_args(argv)
    try:
        runs = load(args.runs)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    summary = summarise(runs)
    summary["runs"] = [str(p) for p in args.runs]
    write_json(args.json, summary)
    print(tables(summary))
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
