"""Reproduce the paper's comparison of geometric against hybrid features (its Fig. 1-3).

For every feature space (hybrid, geometric5, geometric) and every LEARCH rule (paper,
exponentiated), train on demonstrations over training worlds and re-plan held-out
demonstrations on held-out worlds; then write the Fig. 1-3 equivalents and a results table.
The experiment itself (worlds, demonstrations and their seeds, training, baselines, evaluation)
is :mod:`learch.experiment`'s, run on :func:`paper_config`; this tool adds the statistics and
the tables.

The synthetic expert plans exact optima of the hidden true cost (no demonstration noise), so the
only question is how well each feature space lets LEARCH recover that cost. Two baselines bound
the table: ``shortest`` (a constant cost) and ``true-cost`` (the expert's own planner; below 1
only through ties between equally cheap paths). The ``<space>-supervised`` baselines add how
well each feature space can represent the true cost at all: an MLP fitted (by
Levenberg-Marquardt, as inside LEARCH) straight to log true cost on the training worlds' cells;
the table gives its R² on the held-out worlds' cells, and a linear fit's.

Usage::

    python tools/reproduce_paper.py            # the paper's scale; writes docs/results.md
    python tools/reproduce_paper.py --quick    # a small smoke run into runs/reproduce-quick/
    python tools/reproduce_paper.py --slope-scale cell   # slope coded as in earlier tables
    python tools/reproduce_paper.py --methods learch maxent --out runs/maxent   # MaxEnt rows too
    python tools/reproduce_paper.py --seeds 5 --methods learch maxent   # over seeds 0-4
    python tools/reproduce_paper.py --physics --executor dask-local:4   # physics-feedback rows too

With ``--physics`` each LEARCH model is also trained with physics feedback (its drives on
``--executor``: this machine's process pool, or a Dask or Ray cluster, docs/scale.md).

Every cost function's held-out NLL under its MaxEnt path distribution (docs/formulation.md §8)
is a column of the table; with ``--methods`` holding ``maxent`` a deep MaxEnt IRL model per
feature space is trained and compared with the LEARCH model of the first rule.

``--seeds N`` repeats the whole experiment for the seeds ``--seed`` to ``--seed + N - 1``: new
worlds, demonstrations and training each time, one folder ``seed-S/`` per seed (a seed whose
folder already holds the metrics of the same settings is reused, so an interrupted sweep
resumes). It then reports each model's numbers as their mean over the seeds with a Student-t
95 % interval, and the paired comparisons (geometric against hybrid under each rule, MaxEnt
against LEARCH per feature space and rule) as sign tests across seeds and across every held-out
demonstration of every seed (:mod:`learch.evaluation.seeds`), into ``seeds.json`` and
``results.md`` of ``--out`` (default ``runs/reproduce-seeds``).

The full run writes its models and ``metrics.json`` to ``runs/reproduce/`` and its figures to
``docs/figures/``; it replaces only the generated block of ``docs/results.md`` (between the
``<!-- reproduce:begin -->`` and ``<!-- reproduce:end -->`` markers).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import logging
import subprocess
import sys
from pathlib import Path
from typing import Any

from learch.numerics import pin_at_startup

pin_at_startup()  # the same numeric kernels as the roughnav CLI, set before numpy loads

import numpy as np
from scipy.stats import mannwhitneyu, spearmanr, wilcoxon

from learch.errors import InputError
from learch.evaluation.evaluate import aligned_table
from learch.evaluation.figures import (
    cost_difference_figure,
    cost_maps_figure,
    grid_extent,
    precision_figure,
    training_curves_figure,
)
from learch.evaluation.seeds import (
    across_seeds,
    compare_demos,
    compare_seeds,
    format_mean,
    format_paired,
    format_per_seed,
    seed_values,
)
from learch.experiment import (
    SHORTEST,
    TRUE_COST,
    ExperimentConfig,
    ExperimentResult,
    StageClock,
    fit_supervised,
    run_experiment,
)
from learch.fileio import write_json, write_text
from learch.names import FEATURE_SPACES, METHODS, RULES, SLOPE_SCALES, TRUTHS
from learch.planning.planner import cells_to_polyline
from learch.world.aerial import aerial_image

log = logging.getLogger("reproduce_paper")

ROOT = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- reproduce:begin -->", "<!-- reproduce:end -->"

PAPER = {
    "train_worlds": 4, "test_worlds": 4, "train_demos": 100, "test_demos": 100, "iterations": 50,
    "features": FEATURE_SPACES, "rules": RULES,
}  # fmt: skip
"""The paper's scale, on the :class:`ExperimentConfig` defaults for the rest (200 m ``mixed``
worlds on 4 m cells, exact demonstrations at least 100 m long, seed 0)."""
QUICK = {
    **PAPER, "size_m": 100.0, "train_worlds": 2, "test_worlds": 2, "train_demos": 16,
    "test_demos": 16, "iterations": 4, "min_separation_m": 40.0,
}  # fmt: skip
"""The ``--quick`` smoke run."""


def paper_config(quick: bool = False, **changes: Any) -> ExperimentConfig:
    """The experiment of this tool: :data:`PAPER` (or :data:`QUICK`) with ``changes``.

    Unless ``baselines`` is given, they are ``shortest``, ``true-cost`` and the supervised fit
    of every feature space.
    """
    settings = {**(QUICK if quick else PAPER), **changes}
    spaces = tuple(settings["features"])
    settings.setdefault(
        "baselines", (SHORTEST, TRUE_COST, *(f"{space}-supervised" for space in spaces))
    )
    return ExperimentConfig(**settings)


def supervised_r2(result: ExperimentResult, space: str) -> dict[str, float]:
    """Held-out R² of direct fits of log true cost from ``space``: linear and MLP (the
    ``<space>-supervised`` baseline, fitted here if the run has none)."""
    config, train_worlds = result.config, result.train_worlds
    mlp = result.baselines.get(f"{space}-supervised") or fit_supervised(config, train_worlds, space)
    linear = fit_supervised(config, train_worlds, space, regressor="linear")
    return {"linear": linear.r2(result.test_worlds), "mlp-lm": mlp.r2(result.test_worlds)}


def paired(a, b, n: int) -> dict:
    """Per-demonstration comparison of model ``a`` against model ``b`` on the same demos.

    ``mismatch`` wins/ties/losses count the demos where ``a`` plans fewer/as many/more states off
    the example (the paper's Fig. 3 count); ``p`` is the two-sided Wilcoxon signed-rank test of
    the mismatch differences (ties dropped); ``within_one`` counts the demos where ``a``'s
    precision within one cell is higher/equal/lower; ``impassable`` counts the planned paths of
    each that cross (or slip past) a cell impassable under the true cost.
    """
    ta, tb = aligned_table(a, n), aligned_table(b, n)
    both = [i for i in range(n) if ta["mismatch"][i] is not None and tb["mismatch"][i] is not None]
    d = np.array([ta["mismatch"][i] - tb["mismatch"][i] for i in both], dtype=float)
    w = np.array([ta["precision_within_one"][i] - tb["precision_within_one"][i] for i in both])
    p = float(wilcoxon(d).pvalue) if np.any(d != 0) else 1.0
    return {
        "n": len(both),
        "wins": int(np.sum(d < 0)),
        "ties": int(np.sum(d == 0)),
        "losses": int(np.sum(d > 0)),
        "p": p,
        "within_one": [int(np.sum(w > 0)), int(np.sum(w == 0)), int(np.sum(w < 0))],
        "impassable": [_impassable(a), _impassable(b)],
    }


def _impassable(ev) -> int:
    table = ev.metrics["per_trajectory"]
    return sum(v is None for v in table["cost_ratio"])


def impassable_auc(cost_maps: dict, truth: dict) -> float | None:
    """How well a cost map ranks the truly impassable cells above the passable ones (ROC AUC).

    1 means every impassable cell costs more than every passable one, 0.5 no separation.
    """
    a = np.concatenate([np.ravel(cost_maps[w]) for w in truth])
    blocked = ~np.isfinite(np.concatenate([np.ravel(truth[w]) for w in truth]))
    if not blocked.any() or blocked.all() or np.ptp(a) == 0:
        return None
    u = mannwhitneyu(np.nan_to_num(a[blocked], posinf=1e300), a[~blocked]).statistic
    return float(u / (blocked.sum() * (~blocked).sum()))


def impassable_contrast(cost_maps: dict, truth: dict) -> float | None:
    """Median cost of the truly impassable cells over the median cost of the passable ones."""
    a = np.concatenate([np.ravel(cost_maps[w]) for w in truth])
    blocked = ~np.isfinite(np.concatenate([np.ravel(truth[w]) for w in truth]))
    if not blocked.any() or blocked.all():
        return None
    ratio = float(np.median(a[blocked]) / np.median(a[~blocked]))
    return ratio if np.isfinite(ratio) else None


def rank_correlation(cost_maps: dict, truth: dict) -> float | None:
    """Spearman correlation of a model's cost with the true cost over all passable cells."""
    a = np.concatenate([np.ravel(cost_maps[w]) for w in truth])
    b = np.concatenate([np.ravel(truth[w]) for w in truth])
    keep = np.isfinite(b)
    if np.ptp(a[keep]) == 0:
        return None  # a constant cost has no ranking
    return float(spearmanr(a[keep], b[keep]).statistic)


def run(config: ExperimentConfig, out: Path, figures: Path, executor: str = "local") -> dict:
    """The experiment of ``config``, its statistics and figures; writes ``out/metrics.json``.

    With physics feedback (``config.feedback`` has ``on``) the drives run on ``executor``
    (a :func:`sim.executors.parse_executor` spec: by default this machine's process pool).
    """
    code = _code_version()  # before this run's own figures make the checkout dirty
    out.mkdir(parents=True, exist_ok=True)
    figures.mkdir(parents=True, exist_ok=True)
    clock = StageClock()
    with _drives(config, executor) as drive_factory:
        result = run_experiment(config, out / "models", clock=clock, drive_factory=drive_factory)
    evaluations, truth = result.evaluations, result.true_costs
    rows: dict[str, dict] = {}
    for name, space, rule, _ in config.models():
        m = result.models[name]
        rows[name] = {
            "feature_space": space, "rule": rule, "train_seconds": result.train_seconds[name],
            "iterations": len(m.history), "terms": m.n_terms,
            "stop_reason": m.training.get("stop_reason"),
        }  # fmt: skip
    for name, space in config.maxent_models():
        m = result.models[name]
        rows[name] = {
            "feature_space": space, "rule": "maxent", "train_seconds": result.train_seconds[name],
            "iterations": len(m.history), "terms": m.n_terms,
            "stop_reason": m.training.get("stop_reason"),
        }  # fmt: skip
    rows.update({name: {"feature_space": "-", "rule": "-"} for name in result.baselines})
    for name, ev in evaluations.items():
        rows[name]["spearman"] = rank_correlation(ev.cost_maps, truth)
        rows[name]["impassable_auc"] = impassable_auc(ev.cost_maps, truth)
        rows[name]["impassable_contrast"] = impassable_contrast(ev.cost_maps, truth)
        rows[name]["exact"] = sum(m == 0 for m in ev.metrics["per_trajectory"]["mismatch"])
    diagnostic = {space: supervised_r2(result, space) for space in config.features}
    versus = [
        (config.model_name(space, rule), config.model_name("hybrid", rule))
        for rule in config.rules
        for space in config.features
    ] + [(f"{space}-supervised", "hybrid-supervised") for space in config.features]
    versus += [(name, config.model_name(space, config.rules[0])) for name, space in
               config.maxent_models()]  # fmt: skip
    comparisons = {
        f"{a} vs {b}": paired(evaluations[a], evaluations[b], len(result.test_demos))
        for a, b in versus
        if a != b and a in evaluations and b in evaluations
    }
    written = draw(config, figures, result)
    clock.lap("statistics")
    timings = clock.to_dict()
    summary = {
        "config": config.to_dict(),
        "models": rows,
        "learning": result.learning(),
        "impassable_paths": result.impassable_paths(),
        "no_path": result.no_path(),
        "per_trajectory": {n: ev.metrics["per_trajectory"] for n, ev in evaluations.items()},
        "supervised_r2": diagnostic,
        "paired": comparisons,
        "figures": written,
        "seconds": timings["total"]["wall_s"],
        "timings": timings,
        "code": code,
    }
    write_json(out / "metrics.json", summary)
    return summary


def seed_pairs(config: ExperimentConfig) -> list[tuple[str, str]]:
    """The paired comparisons of a sweep over seeds: every feature space against hybrid under
    each rule, every MaxEnt model against the LEARCH model of its space under each rule, and
    geometric MaxEnt against hybrid MaxEnt."""
    pairs = [
        (config.model_name(space, rule), config.model_name("hybrid", rule))
        for rule in config.rules
        for space in config.features
        if space != "hybrid" and "hybrid" in config.features
    ]
    maxent = dict((space, name) for name, space in config.maxent_models())
    pairs += [
        (name, config.model_name(space, rule))
        for space, name in maxent.items()
        for rule in config.rules
        if "learch" in config.methods
    ]
    if "hybrid" in maxent and "geometric" in maxent:
        pairs.append((maxent["geometric"], maxent["hybrid"]))
    return pairs


def run_seeds(config: ExperimentConfig, n: int, out: Path, executor: str = "local") -> dict:
    """:func:`run` (physics-feedback drives on ``executor``) for ``n`` seeds from
    ``config.seed``, each into ``out/seed-S/``; then the statistics across seeds (written to
    ``out/seeds.json``)."""
    if n < 1:
        raise InputError(f"--seeds must be at least 1, got {n}")
    runs = []
    for seed in range(config.seed, config.seed + n):
        seeded = dataclasses.replace(config, seed=seed)
        folder = out / f"seed-{seed}"
        runs.append(_reuse(seeded, folder) or run(seeded, folder, folder / "figures", executor))
        log.info("seed %d done (%d of %d)", seed, len(runs), n)
    per_seed = [seed_values(r) for r in runs]
    pairs = [(a, b) for a, b in seed_pairs(config) if a in per_seed[0] and b in per_seed[0]]
    summary = {
        "config": {**config.to_dict(), "seed": None},
        "seeds": [r["config"]["seed"] for r in runs],
        "code": sorted({r["code"] for r in runs}),
        "seconds": sum(r["seconds"] for r in runs),
        "models": {name: runs[0]["models"][name] for name in per_seed[0]},
        "across_seeds": across_seeds(per_seed),
        "paired": {
            f"{a} vs {b}": {
                "seeds": compare_seeds(per_seed, a, b),
                "demonstrations": compare_demos([r["per_trajectory"] for r in runs], a, b),
            }
            for a, b in pairs
        },
    }
    write_json(out / "seeds.json", summary)
    return summary


def _reuse(config: ExperimentConfig, folder: Path) -> dict | None:
    """The metrics already in ``folder`` if they are of exactly ``config``, else None."""
    try:
        metrics = json.loads((folder / "metrics.json").read_text())
    except (OSError, ValueError):
        return None
    wanted = json.loads(json.dumps(config.to_dict()))
    if metrics.get("config") != wanted or "impassable_paths" not in metrics:
        return None
    log.info("seed %d: reusing %s", config.seed, folder / "metrics.json")
    return metrics


def seeds_table(summary: dict) -> str:
    """The Markdown tables of :func:`run_seeds`: numbers across seeds, then the comparisons."""
    n = len(summary["seeds"])
    lines = [
        f"| model | rule | precision | within one | cost ratio: median of {n} seeds (each) "
        f"| NLL (nats): median (each) | paths through impassable cells |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, row in summary["across_seeds"].items():
        model = summary["models"][name]
        label = model["feature_space"] if model["feature_space"] != "-" else name
        lines.append(
            f"| {label} | {model['rule']} | {format_mean(row.get('precision'))} "
            f"| {format_mean(row.get('within_one'))} | {format_per_seed(row.get('cost_ratio'))} "
            f"| {format_per_seed(row.get('nll'), 1)} | {format_mean(row.get('impassable'), 2)} |"
        )
    pairs = [
        "| comparison | seeds: within one | seeds: cost ratio | seeds: NLL "
        "| seeds: impassable | demos: within one | demos: mismatch | demos: cost ratio |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label, c in summary["paired"].items():
        s, d = c["seeds"], c["demonstrations"]
        pairs.append(
            f"| {label} | {format_paired(s.get('within_one'))} "
            f"| {format_paired(s.get('cost_ratio'))} "
            f"| {format_paired(s.get('nll'))} | {format_paired(s.get('impassable'))} "
            f"| {format_paired(d['precision_within_one'])} | {format_paired(d['mismatch'])} "
            f"| {format_paired(d['cost_ratio'])} |"
        )
    return "\n".join(lines) + "\n\n" + "\n".join(pairs) + "\n"


def seeds_block(summary: dict, command: str) -> str:
    """``results.md`` of a sweep: what was run, then :func:`seeds_table`."""
    s = summary["config"]
    seeds = summary["seeds"]
    return (
        f"Measured with `{command}` in {summary['seconds']:.0f} s at commit "
        f"`{', '.join(summary['code'])}`: seeds {seeds[0]}-{seeds[-1]}, each with its own "
        f"{s['train_worlds']} training and {s['test_worlds']} held-out `{s['kind']}` worlds of "
        f"{s['size_m']:g} m, {s['train_demos']} training and {s['test_demos']} held-out "
        f"demonstrations, slope coded at the `{s['slope_scale']}` scale. Precision, within one "
        f"and the share of planned paths through truly impassable cells: mean over the seeds "
        f"of each seed's mean (share) over its held-out demonstrations, Student-t 95 % "
        f"interval across seeds. Comparisons *a vs b*: wins / ties / losses of *a* (a win: "
        f"*a* better) and the exact two-sided sign test's p, seed by seed on each seed's "
        f"number, and over every held-out demonstration of every seed pooled.\n\n"
        f"{seeds_table(summary)}"
    )


def draw(config: ExperimentConfig, figures: Path, result: ExperimentResult) -> list[str]:
    """Fig. 1-3 and the training curves, one set per rule (Fig. 1-2 need hybrid and geometric)."""
    world, demos, evaluations = result.test_worlds[0], result.test_demos, result.evaluations
    first = next(i for i, d in enumerate(demos) if d.world_id == world.world_id)
    h, spaces = config.cell_size, config.features
    aerial = aerial_image(world, north_up=False)
    truth = result.true_costs[world.world_id]
    extent = grid_extent(truth.shape, h, world.origin)
    written = []
    for rule in config.rules:
        names = {s: config.model_name(s, rule) for s in spaces}
        if "hybrid" in spaces and "geometric" in spaces:
            hy, geo = evaluations[names["hybrid"]], evaluations[names["geometric"]]
            written += _draw_maps(figures, rule, hy, geo, world, first, aerial, truth, extent, h)
        precision_figure(
            figures / f"fig3_precision_{rule}.png",
            {s: aligned_table(evaluations[n], len(demos)) for s, n in names.items()},
        )
        training_curves_figure(
            figures / f"training_curves_{rule}.png",
            {s: result.models[n].history for s, n in names.items()},
        )
        written += [f"fig3_precision_{rule}.png", f"training_curves_{rule}.png"]
    return written


def _draw_maps(figures, rule, hy, geo, world, first, aerial, truth, extent, h) -> list[str]:
    """Fig. 1 (aerial, hybrid, geometric, true cost) and Fig. 2 (geometric - hybrid)."""
    wid = world.world_id
    paths = {"example": cells_to_polyline(hy.examples[first], h, world.origin)}
    for label, ev in (("hybrid", hy), ("geometric", geo)):
        if ev.planned[first] is not None:
            paths[f"{label} planned"] = cells_to_polyline(ev.planned[first], h, world.origin)
    cost_maps_figure(
        figures / f"fig1_cost_maps_{rule}.png",
        {
            "hybrid learned cost": hy.cost_maps[wid],
            "geometric learned cost": geo.cost_maps[wid],
            "true cost (hidden)": truth,
        },
        extent,
        aerial=aerial,
        paths=paths,
        title=f"held-out world {wid}, rule {rule!r}, demonstration {first}",
    )
    cost_difference_figure(
        figures / f"fig2_cost_difference_{rule}.png", geo.cost_maps[wid], hy.cost_maps[wid],
        extent, labels=(f"geometric ({rule})", f"hybrid ({rule})"),
    )  # fmt: skip
    return [f"fig1_cost_maps_{rule}.png", f"fig2_cost_difference_{rule}.png"]


def _code_version() -> str:
    """``git describe`` of the project, or ``unknown`` outside a git checkout."""
    try:
        done = subprocess.run(
            ["git", "describe", "--always", "--dirty"], cwd=ROOT, capture_output=True,
            text=True, timeout=10, check=True,
        )  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return done.stdout.strip()


def _ci(summary: dict, digits: int = 2) -> str:
    med, (lo, hi) = summary["median"], summary["ci95"]

    def f(v):
        return "inf" if v is None else f"{v:.{digits}f}"

    return f"{f(med)} [{f(lo)}, {f(hi)}]"


def _num(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.3f}"


def table(result: dict) -> str:
    """The results table in Markdown."""
    head = (
        "| model | rule | iterations (kept) | train s | precision | within one | mismatch "
        "| mismatch / \\|example\\| | MHD (m) | cost ratio | NLL (nats) | no path | exact paths "
        "| ρ(C, C*) | AUC impassable | impassable / passable cost |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for name, row in result["models"].items():
        s = result["learning"][name]
        it = f"{row['iterations']} ({row['terms']})" if "iterations" in row else "-"
        secs = f"{row['train_seconds']:.1f}" if "train_seconds" in row else "-"
        label = row["feature_space"] if row["feature_space"] != "-" else name
        lines.append(
            f"| {label} | {row['rule']} | {it} | {secs} | {_ci(s['precision'])} "
            f"| {_ci(s['precision_within_one'])} | {_ci(s['mismatch'], 0)} "
            f"| {_ci(s['relative_mismatch'])} | {_ci(s['modified_hausdorff_m'], 1)} "
            f"| {_ci(s['cost_ratio'], 3)} | {_ci(s['nll'], 1) if 'nll' in s else '-'} "
            f"| {result['no_path'][name]} "
            f"| {row['exact']} | {_num(row['spearman'])} | {_num(row['impassable_auc'])} "
            f"| {_num(row['impassable_contrast'])} |"
        )
    pairs = [
        "| comparison (same held-out demos) | fewer / equal / more mismatches | Wilcoxon p "
        "| higher / equal / lower within one | paths through impassable cells |",
        "|---|---|---|---|---|",
    ]
    for label, c in result["paired"].items():
        a, b = c["impassable"]
        pairs.append(
            f"| {label} | {c['wins']} / {c['ties']} / {c['losses']} | {c['p']:.3f} "
            f"| {' / '.join(map(str, c['within_one']))} | {a} vs {b} (of {c['n']}) |"
        )
    r2 = ["| feature space | linear R² | MLP (5 tanh, LM) R² |", "|---|---|---|"]
    for space, v in result["supervised_r2"].items():
        r2.append(f"| {space} | {v['linear']:.3f} | {v['mlp-lm']:.3f} |")
    blocks = [head + "\n".join(lines), "\n".join(pairs), "\n".join(r2)]
    return "\n\n".join(blocks) + "\n"


def generated_block(result: dict, command: str, figures_rel: str) -> str:
    s = result["config"]
    expert = "human-like" if s["human_noise"] else "exact optima of the true cost"
    figs = "\n".join(f"![{f}]({figures_rel}/{f})" for f in result["figures"])
    return (
        f"{BEGIN}\n"
        f"Measured with `{command}` in {result['seconds']:.0f} s at commit `{result['code']}`: "
        f"{s['train_worlds']} training and {s['test_worlds']} held-out `{s['kind']}` worlds of "
        f"{s['size_m']:g} m on {s['cell_size']:g} m cells, {s['train_demos']} training and "
        f"{s['test_demos']} held-out demonstrations ({expert}), at most "
        f"{s['iterations']} LEARCH iterations, seed {s['seed']} (worlds and demonstrations "
        f"seeded as in `learch.experiment`), slope coded at the `{s.get('slope_scale', 'cell')}` "
        f"scale. Medians over the held-out "
        f"demonstrations with bootstrap 95 % intervals; a cost ratio of `inf` means a planned "
        f"path crossed (or slipped diagonally past) a cell that is impassable under the true "
        f"cost; *exact paths* counts planned paths with no state off the example; ρ(C, C*) is "
        f"the Spearman correlation of the cost map with the true cost over the held-out "
        f"worlds' passable cells; *AUC impassable* is the probability that a cell impassable "
        f"under the true cost gets a higher cost than a passable one, and the last column the "
        f"ratio of their median costs.\n\n"
        f"{table(result)}\n{figs}\n{END}\n"
    )


@contextlib.contextmanager
def _drives(config: ExperimentConfig, executor: str):
    """The physics-feedback drive factory on ``executor`` (None without feedback)."""
    if "on" not in config.feedback:
        yield None
        return
    from sim.executors import open_executor, parse_executor
    from sim.feedback import physics_drive

    spec = parse_executor(executor)
    with open_executor(spec, None if spec.is_cluster else config.workers) as pool:
        yield lambda worlds: physics_drive(worlds, config.cell_size, pool)


def write_results(path: Path, block: str) -> None:
    """Replace the generated block of ``path`` (or create the file around it)."""
    text = path.read_text() if path.exists() else "# Results\n\n"
    if BEGIN in text and END in text:
        head, rest = text.split(BEGIN, 1)
        tail = rest.split(END, 1)[1].lstrip("\n")
        text = head + block + ("\n" + tail if tail else "")
    else:
        text = text.rstrip("\n") + "\n\n" + block
    write_text(path, text)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="a small smoke run")
    parser.add_argument("--out", type=Path, default=None, help="run folder (models, metrics)")
    parser.add_argument("--workers", type=int, default=None, help="planner threads")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--seeds", type=int, default=None, metavar="N",
        help="repeat the experiment over N seeds from --seed and report across seeds",
    )  # fmt: skip
    parser.add_argument("--train-demos", type=int, default=None, help="override the setup")
    parser.add_argument("--iterations", type=int, default=None, help="override the setup")
    parser.add_argument("--spaces", nargs="+", choices=FEATURE_SPACES, default=FEATURE_SPACES)
    parser.add_argument("--rules", nargs="+", choices=RULES, default=RULES)
    parser.add_argument(
        "--methods", nargs="+", choices=METHODS, default=("learch",),
        help="learners: maxent adds a deep MaxEnt IRL model per feature space",
    )  # fmt: skip
    parser.add_argument(
        "--physics", action="store_true",
        help="also train each LEARCH model with physics feedback (its drives on --executor)",
    )  # fmt: skip
    parser.add_argument(
        "--executor", default="local", metavar="SPEC",
        help="where physics feedback's drives run: local (default), dask://HOST:PORT, "
        "dask-local:N, ray://HOST:PORT or ray-local:N (docs/scale.md)",
    )  # fmt: skip
    parser.add_argument(
        "--truth",
        choices=TRUTHS,
        default="calibrated",
        help="hidden true cost (handset: the formula of the results before the calibration)",
    )
    parser.add_argument(
        "--slope-scale",
        choices=SLOPE_SCALES,
        default=ExperimentConfig().slope_scale,
        help="slope coding of the features: the steepest sample slope in a cell (robot) or the "
        "cell's best-fit plane (cell: the coding of the tables before the robot scale)",
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    overrides = {"train_demos": args.train_demos, "iterations": args.iterations}
    changes = {k: v for k, v in overrides.items() if v is not None}
    try:
        config = paper_config(
            args.quick, seed=args.seed, workers=args.workers, features=tuple(args.spaces),
            rules=tuple(args.rules), truth=args.truth, slope_scale=args.slope_scale,
            methods=tuple(args.methods), feedback=("off", "on") if args.physics else ("off",),
            **changes,
        )  # fmt: skip
        if "on" not in config.feedback and args.executor != "local":
            raise InputError(f"--executor {args.executor} runs physics feedback's drives; "
                             "give --physics too")  # fmt: skip
        from sim.executors import parse_executor

        parse_executor(args.executor)
    except InputError as exc:
        parser.error(str(exc))
    if args.seeds is not None and args.seeds < 1:
        parser.error(f"--seeds must be at least 1, got {args.seeds}")
    command = "python tools/reproduce_paper.py" + "".join(
        f" {a}" for a in (argv if argv is not None else sys.argv[1:])
    )
    if args.seeds is not None:
        out = args.out or ROOT / "runs" / "reproduce-seeds"
        summary = run_seeds(config, args.seeds, out, args.executor)
        write_text(out / "results.md", "# Results over seeds\n\n" + seeds_block(summary, command))
        print(seeds_table(summary))
        print(f"wrote {out / 'results.md'} and {out / 'seeds.json'}, one folder per seed in {out}")
        return 0
    # Only the paper-scale run with every space and rule writes into docs/.
    default = paper_config(seed=config.seed) == dataclasses.replace(config, workers=None)
    if args.quick or args.out is not None or not default:
        out = args.out or ROOT / "runs" / ("reproduce-quick" if args.quick else "reproduce-custom")
        figures, results = out / "figures", out / "results.md"
    else:
        out = ROOT / "runs" / "reproduce"
        figures, results = ROOT / "docs" / "figures", ROOT / "docs" / "results.md"
    result = run(config, out, figures, args.executor)
    rel = Path(*(figures.relative_to(results.parent).parts)).as_posix()
    write_results(results, generated_block(result, command, rel))
    print(table(result))
    print(f"wrote {results}, figures in {figures}, models and metrics.json in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
