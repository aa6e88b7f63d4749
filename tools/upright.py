"""Side by side over seeds: do the learned costs keep the robot upright?

Usage::

    python tools/upright.py [--seeds 0 1 2] [--rollouts 50] [--workers 2]
                            [--out runs/upright]

For each seed, the full demo's setup (``DemoConfig(seed=s)``: 2 training and 2 held-out `mixed`
worlds, 100 + 100 demonstrations, calibrated truth) is run with :func:`sim.pipeline.run_demo`
once per *group* below, into ``OUT/seed-<s>/<group>/``, and the first ``--rollouts`` held-out
pairs of every model are driven in MuJoCo:

- ``cell``: LEARCH from the demonstrations alone, paper and exponentiated rules, on the
  cell-scale slope coding of earlier results (``slope_scale="cell"``);
- ``robot``: the exponentiated rule on the robot-scale slope coding, without and with physics
  feedback (``feedback=("off", "on")``).

Each model is reported, hybrid and geometric, with: the held-out precision and precision within
one cell (per seed the mean over demonstrations; across seeds their mean and a Student-t 95 %
interval), the planned paths through truly impassable cells and the rollouts that reached their
goal or flipped (counts pooled over the seeds, Wilson 95 % intervals), and the expert's own
rollouts beside them. Everything goes to ``OUT/upright.json`` and, as a table, ``OUT/upright.md``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import sim  # noqa: F401  (pins the numeric kernels first)
from learch.evaluation.metrics import wilson_interval
from learch.evaluation.seeds import t_interval
from learch.fileio import write_json, write_text
from sim.pipeline import EXPERT, DemoConfig, run_demo

ROOT = Path(__file__).resolve().parents[1]

GROUPS = {
    "cell": {"slope_scale": "cell", "rules": ("paper", "exponentiated"), "feedback": ("off",)},
    "robot": {
        "slope_scale": "robot",
        "rules": ("exponentiated",),
        "feedback": ("off", "on"),
        "driven_baselines": (),
    },
}
"""The demo runs of one seed: name to the :class:`DemoConfig` settings that differ."""


def pooled(count: int, n: int) -> dict:
    """A count among ``n`` with its share and Wilson 95 % interval."""
    return {"count": count, "n": n, "share": count / n, "ci95": wilson_interval(count, n)}


def _commit() -> str:
    try:
        done = subprocess.run(
            ["git", "describe", "--always", "--dirty"], cwd=ROOT, capture_output=True, text=True
        )
    except OSError:
        return "unknown"
    return done.stdout.strip() or "unknown"


def _collect(metrics: dict, group: str, rows: dict) -> None:
    """Add one demo run's models (and its expert) to ``rows``, keyed by display name."""
    for name, learning in metrics["learning"].items():
        if name not in metrics["training"]:
            continue  # a baseline
        training = metrics["training"][name]
        row = rows.setdefault(f"{name} [{group}]", _empty())
        row["precision"].append(learning["precision"]["mean"])
        row["within_one"].append(learning["precision_within_one"]["mean"])
        crossing = metrics["impassable_paths"][name]
        row["impassable"][0] += crossing["count"]
        row["impassable"][1] += crossing["n"]
        row["terms"].append(training["terms"])
        history = training["history"]
        row["drives"] += sum(h.get("drives", 0) for h in history)
        row["drive_failures"] += sum(h.get("drive_failures", 0) for h in history)
        _verdicts(row, metrics["traversal"][name])
    _verdicts(rows.setdefault(f"{EXPERT} [{group}]", _empty()), metrics["traversal"][EXPERT])


def _empty() -> dict:
    return {
        "precision": [],
        "within_one": [],
        "impassable": [0, 0],
        "terms": [],
        "drives": 0,
        "drive_failures": 0,
        "reached": [0, 0],
        "flipped": 0,
    }


def _verdicts(row: dict, traversal: dict) -> None:
    row["reached"][0] += traversal["verdicts"].get("reached", 0)
    row["reached"][1] += traversal["n"]
    row["flipped"] += traversal["verdicts"].get("flipped", 0)


def summarise(rows: dict) -> dict:
    """The table of :func:`main`: per row, intervals across seeds or pooled over them."""
    out = {}
    for name, row in rows.items():
        entry = {
            "reached": pooled(*row["reached"]),
            "flipped": pooled(row["flipped"], row["reached"][1]),
        }
        if row["within_one"]:
            entry.update(
                precision=t_interval(row["precision"]),
                within_one=t_interval(row["within_one"]),
                impassable_paths=pooled(*row["impassable"]),
                terms=t_interval(row["terms"]),
                drives=row["drives"],
                drive_failures=row["drive_failures"],
            )
        out[name] = entry
    return out


def _pct(share: dict) -> str:
    lo, hi = share["ci95"]
    share_pct = 100 * share["share"]
    return f"{share['count']}/{share['n']} ({share_pct:.0f} %) [{100 * lo:.0f}, {100 * hi:.0f}]"


def _mean(t: dict | None) -> str:
    if t is None:
        return "-"
    lo, hi = t["ci95"]
    interval = "" if lo is None else f" [{lo:.2f}, {hi:.2f}]"
    return f"{t['mean']:.3f}{interval}"


def _terms(t: dict | None) -> str:
    return "-" if t is None else f"{t['mean']:.1f}"


def table(summary: dict) -> str:
    """The markdown table of ``summary``."""
    lines = [
        "| model [group] | precision | within one | paths through impassable cells "
        "| reached | flipped | terms kept | feedback drives (failed) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, e in summary.items():
        drives = f"{e['drives']} ({e['drive_failures']})" if e.get("drives") else "-"
        crossing = _pct(e["impassable_paths"]) if "impassable_paths" in e else "-"
        lines.append(
            f"| {name} | {_mean(e.get('precision'))} | {_mean(e.get('within_one'))} "
            f"| {crossing} | {_pct(e['reached'])} | {_pct(e['flipped'])} "
            f"| {_terms(e.get('terms'))} | {drives} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--rollouts", type=int, default=50)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--out", type=Path, default=Path("runs/upright"))
    args = parser.parse_args(argv)
    commit, started = _commit(), time.perf_counter()
    rows: dict = {}
    runs = {}
    for seed in args.seeds:
        for group, settings in GROUPS.items():
            folder = args.out / f"seed-{seed}" / group
            folder.mkdir(parents=True, exist_ok=False)
            config = DemoConfig(
                seed=seed,
                rollouts=args.rollouts,
                record_rollouts=0,
                workers=args.workers,
                **settings,
            )
            tic = time.perf_counter()
            metrics = run_demo(config, folder)
            runs[f"seed-{seed}/{group}"] = {
                "wall_s": time.perf_counter() - tic,
                "timings": metrics["timings"],
            }
            _collect(metrics, group, rows)
            print(f"seed {seed} {group}: {time.perf_counter() - tic:.0f} s", flush=True)
    summary = summarise(rows)
    command = "python tools/upright.py " + " ".join(argv if argv is not None else sys.argv[1:])
    result = {
        "command": command.strip(),
        "commit": commit,
        "seeds": args.seeds,
        "rollouts_per_seed": args.rollouts,
        "seconds": time.perf_counter() - started,
        "runs": runs,
        "summary": summary,
    }
    write_json(args.out / "upright.json", result)
    text = (
        f"Measured with `{result['command']}` at commit `{commit}` in "
        f"{result['seconds'] / 60:.0f} min, seeds {args.seeds}, {args.rollouts} held-out pairs "
        f"driven per model and seed.\n\n{table(summary)}\n"
    )
    write_text(args.out / "upright.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
