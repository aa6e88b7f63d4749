"""Reproduce the paper's comparison of geometric against hybrid features (its Fig. 1-3).

For every feature space (hybrid, geometric5, geometric) and every LEARCH rule (paper,
exponentiated), train on demonstrations over training worlds and re-plan held-out
demonstrations on held-out worlds; then write the Fig. 1-3 equivalents and a results table.

The synthetic expert plans exact optima of the hidden true cost (no demonstration noise), so the
only question is how well each feature space lets LEARCH recover that cost. Two baselines bound
the table: the shortest path (a constant cost) and the true cost itself (the expert's own
planner; below 1 only through ties between equally cheap paths). A supervised diagnostic adds
how well each feature space can represent the true cost at all: an MLP fitted (by
Levenberg-Marquardt, as inside LEARCH) straight to log true cost on the training worlds' cells,
scored by R² on the held-out worlds' cells.

Usage::

    python tools/reproduce_paper.py            # the paper's scale; writes docs/results.md
    python tools/reproduce_paper.py --quick    # a small smoke run into runs/reproduce-quick/

The full run writes its models and ``metrics.json`` to ``runs/reproduce/`` and its figures to
``docs/figures/``; it replaces only the generated block of ``docs/results.md`` (between the
``<!-- reproduce:begin -->`` and ``<!-- reproduce:end -->`` markers).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.stats import mannwhitneyu, spearmanr, wilcoxon

from learch.demonstrations.expert import generate_demos
from learch.evaluation.evaluate import evaluate_model
from learch.evaluation.figures import (
    cost_difference_figure,
    cost_maps_figure,
    grid_extent,
    precision_figure,
    training_curves_figure,
)
from learch.fileio import write_json, write_text
from learch.learning.regressors import MLPConfig, make_regressor
from learch.learning.train import FeatureMap, TrainConfig, train
from learch.names import FEATURE_SPACES
from learch.planning.planner import cells_to_polyline
from learch.terrain.annotate import annotate
from learch.terrain.features import Normalizer, compute_features, n_features
from learch.terrain.truecost import true_cost
from learch.world.aerial import render_aerial
from learch.world.generate import generate_world

log = logging.getLogger("reproduce_paper")

ROOT = Path(__file__).resolve().parents[1]
RULES = ("paper", "exponentiated")
BEGIN, END = "<!-- reproduce:begin -->", "<!-- reproduce:end -->"


@dataclass(frozen=True)
class Setup:
    """Scale of one reproduction run."""

    size_m: float = 200.0
    """Edge of each square world, metres (the paper's 200 m)."""
    cell_size: float = 4.0
    """Cell edge, metres (the paper's 4 m: a 50 x 50 grid)."""
    kind: str = "mixed"
    """World preset of :func:`learch.world.generate.generate_world`."""
    train_worlds: int = 4
    """Number of training worlds (seeds 0, 1, ...)."""
    test_worlds: int = 4
    """Number of held-out worlds (seeds 1000, 1001, ...)."""
    train_demos: int = 100
    """Training demonstrations, spread evenly over the training worlds."""
    test_demos: int = 100
    """Held-out demonstrations, spread evenly over the held-out worlds."""
    iterations: int = 50
    """Cap on LEARCH iterations (early stopping may end sooner)."""
    min_separation_m: float = 100.0
    """Least straight-line distance between a demonstration's start and goal, metres."""
    seed: int = 0
    """Seeds the demonstrations, the training and the bootstrap."""


QUICK = Setup(
    size_m=100.0, train_worlds=2, test_worlds=2, train_demos=16, test_demos=16, iterations=4,
    min_separation_m=40.0,
)  # fmt: skip


class ConstantCost:
    """Baseline: cost 1 everywhere, so the planner returns a shortest path."""

    name = "shortest path"

    def __init__(self, cell_size: float) -> None:
        self.cell_size = cell_size

    def world_cost(self, world) -> np.ndarray:
        return np.ones_like(true_cost(world, self.cell_size))


class TrueCost:
    """Baseline: the expert's own hidden cost (impassable cells included)."""

    name = "true cost"

    def __init__(self, cell_size: float) -> None:
        self.cell_size = cell_size

    def world_cost(self, world) -> np.ndarray:
        return true_cost(world, self.cell_size)


def _spread(n: int, parts: int) -> list[int]:
    return [n // parts + (i < n % parts) for i in range(parts)]


def make_data(setup: Setup):
    """Training and held-out worlds with their demonstrations."""
    sets = {}
    for split, n_worlds, n_demos, base in (
        ("train", setup.train_worlds, setup.train_demos, 0),
        ("test", setup.test_worlds, setup.test_demos, 1000),
    ):
        worlds = [generate_world(base + i, setup.size_m, setup.kind) for i in range(n_worlds)]
        demos = []
        for i, (w, n) in enumerate(zip(worlds, _spread(n_demos, n_worlds), strict=True)):
            demos += generate_demos(
                w, n, seed=setup.seed * 7919 + base + i, cell_size=setup.cell_size,
                min_separation_m=setup.min_separation_m,
            )  # fmt: skip
        sets[split] = (worlds, demos)
    return sets


class SupervisedCost:
    """Diagnostic: ``exp`` of an MLP fitted straight to log true cost from one feature space.

    It sees the hidden cost LEARCH never sees, so it shows what a feature space can express
    when the learning problem is taken out of the way.
    """

    def __init__(self, space: str, cell_size: float, normalizer, regressor) -> None:
        self.name = f"{space} supervised"
        self.space, self.cell_size = space, cell_size
        self.normalizer, self.regressor = normalizer, regressor

    def world_cost(self, world) -> np.ndarray:
        f = compute_features(annotate(world, self.cell_size), self.space)
        return np.exp(self.regressor.predict(self.normalizer.apply(f)))


def _cells(worlds, space: str, cell_size: float) -> tuple[np.ndarray, np.ndarray]:
    """Features and log true cost of every passable cell of ``worlds``."""
    xs, ys = [], []
    for w in worlds:
        f = compute_features(annotate(w, cell_size), space).reshape(-1, n_features(space))
        c = true_cost(w, cell_size).ravel()
        keep = np.isfinite(c)
        xs.append(f[keep])
        ys.append(np.log(c[keep]))
    return np.concatenate(xs), np.concatenate(ys)


def supervised(setup: Setup, train_worlds, test_worlds, space: str):
    """Held-out R² of direct fits of log true cost (linear and MLP), and the MLP as a baseline."""
    x_tr, y_tr = _cells(train_worlds, space, setup.cell_size)
    x_te, y_te = _cells(test_worlds, space, setup.cell_size)
    norm = Normalizer.fit([x_tr[None]], space)
    r2, mlp = {}, None
    for kind, config in (("linear", None), ("mlp-lm", MLPConfig(hidden=(5,)))):
        reg = make_regressor(kind, n_features(space), config=config, seed=setup.seed)
        reg.fit(norm.apply(x_tr), y_tr, np.ones_like(y_tr))
        pred = reg.predict(norm.apply(x_te))
        r2[kind] = float(1.0 - np.sum((y_te - pred) ** 2) / np.sum((y_te - y_te.mean()) ** 2))
        mlp = reg
    return r2, SupervisedCost(space, setup.cell_size, norm, mlp)


def paired(a, b, n: int) -> dict:
    """Per-demonstration comparison of model ``a`` against model ``b`` on the same demos.

    ``mismatch`` wins/ties/losses count the demos where ``a`` plans fewer/as many/more states off
    the example (the paper's Fig. 3 count); ``p`` is the two-sided Wilcoxon signed-rank test of
    the mismatch differences (ties dropped); ``within_one`` counts the demos where ``a``'s
    precision within one cell is higher/equal/lower; ``impassable`` counts the planned paths of
    each that cross (or slip past) a cell impassable under the true cost.
    """
    ta, tb = _aligned(a, n), _aligned(b, n)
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


def run(
    setup: Setup,
    out: Path,
    figures: Path,
    workers: int | None,
    spaces: tuple[str, ...] = FEATURE_SPACES,
    rules: tuple[str, ...] = RULES,
) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    figures.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    data = make_data(setup)
    (train_worlds, train_demos), (test_worlds, test_demos) = data["train"], data["test"]
    log.info(
        "data: %d + %d worlds, %d + %d demonstrations (%.1f s)", len(train_worlds),
        len(test_worlds), len(train_demos), len(test_demos), time.perf_counter() - t0,
    )  # fmt: skip
    models, evaluations, rows = {}, {}, {}
    for rule in rules:
        for space in spaces:
            name = f"{space}-{rule}"
            maps = [FeatureMap.from_world(w, space, setup.cell_size) for w in train_worlds]
            config = TrainConfig(
                features=space, rule=rule, iterations=setup.iterations, seed=setup.seed,
                workers=workers,
            )  # fmt: skip
            t = time.perf_counter()
            model = train(maps, train_demos, config)
            seconds = time.perf_counter() - t
            model.save(out / "models" / name)
            models[name] = model
            evaluations[name] = evaluate_model(
                model, test_worlds, test_demos, seed=setup.seed, workers=workers
            )
            rows[name] = {
                "feature_space": space,
                "rule": rule,
                "train_seconds": seconds,
                "iterations": len(model.history),
                "terms": model.n_terms,
                "stop_reason": model.training.get("stop_reason"),
            }
            log.info("%s: %d iterations in %.1f s", name, len(model.history), seconds)
    diagnostic, baselines = {}, [ConstantCost(setup.cell_size), TrueCost(setup.cell_size)]
    for space in spaces:
        diagnostic[space], fitted = supervised(setup, train_worlds, test_worlds, space)
        baselines.append(fitted)
    for baseline in baselines:
        evaluations[baseline.name] = evaluate_model(
            baseline, test_worlds, test_demos, seed=setup.seed, workers=workers
        )
        rows[baseline.name] = {"feature_space": "-", "rule": "-"}
    truth = evaluations["true cost"].true_costs
    for name, ev in evaluations.items():
        rows[name]["spearman"] = rank_correlation(ev.cost_maps, truth)
        rows[name]["impassable_auc"] = impassable_auc(ev.cost_maps, truth)
        rows[name]["impassable_contrast"] = impassable_contrast(ev.cost_maps, truth)
        rows[name]["exact"] = sum(m == 0 for m in ev.metrics["per_trajectory"]["mismatch"])
    versus = [
        (f"{space}{suffix}", f"hybrid{suffix}")
        for suffix in [f"-{rule}" for rule in rules] + [" supervised"]
        for space in spaces
        if space != "hybrid" and "hybrid" in spaces
    ]
    comparisons = {
        f"{a} vs {b}": paired(evaluations[a], evaluations[b], len(test_demos)) for a, b in versus
    }
    written = draw(setup, figures, models, evaluations, test_worlds, test_demos, spaces, rules)
    result = {
        "setup": dataclasses.asdict(setup),
        "models": rows,
        "learning": {n: ev.metrics["summary"] for n, ev in evaluations.items()},
        "no_path": {n: ev.no_path for n, ev in evaluations.items()},
        "per_trajectory": {n: ev.metrics["per_trajectory"] for n, ev in evaluations.items()},
        "supervised_r2": diagnostic,
        "paired": comparisons,
        "figures": written,
        "seconds": time.perf_counter() - t0,
        "code": _code_version(),
    }
    write_json(out / "metrics.json", result)
    return result


def draw(setup, figures: Path, models, evaluations, worlds, demos, spaces, rules) -> list[str]:
    """Fig. 1-3 and the training curves, one set per rule (Fig. 1-2 need hybrid and geometric)."""
    world = worlds[0]
    first = next(i for i, d in enumerate(demos) if d.world_id == world.world_id)
    wid, h = world.world_id, setup.cell_size
    aerial = render_aerial(world, north_up=False)
    truth = evaluations["true cost"].cost_maps[wid]
    extent = grid_extent(truth.shape, h, world.origin)
    written = []
    for rule in rules:
        if "hybrid" in spaces and "geometric" in spaces:
            written += _draw_maps(
                figures, rule, evaluations, world, first, aerial, truth, extent, h
            )
        precision_figure(
            figures / f"fig3_precision_{rule}.png",
            {s: _aligned(evaluations[f"{s}-{rule}"], len(demos)) for s in spaces},
        )
        training_curves_figure(
            figures / f"training_curves_{rule}.png",
            {s: models[f"{s}-{rule}"].history for s in spaces},
        )
        written += [f"fig3_precision_{rule}.png", f"training_curves_{rule}.png"]
    return written


def _draw_maps(figures, rule, evaluations, world, first, aerial, truth, extent, h) -> list[str]:
    """Fig. 1 (aerial, hybrid, geometric, true cost) and Fig. 2 (geometric - hybrid)."""
    wid = world.world_id
    hy, geo = evaluations[f"hybrid-{rule}"], evaluations[f"geometric-{rule}"]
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
        figures / f"fig2_cost_difference_{rule}.png",
        geo.cost_maps[wid],
        hy.cost_maps[wid],
        extent,
        labels=(f"geometric ({rule})", f"hybrid ({rule})"),
    )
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


def _aligned(ev, n: int) -> dict[str, list]:
    table = ev.metrics["per_trajectory"]
    out = {}
    for key in ("mismatch", "precision", "precision_within_one"):
        column = [None] * n
        for i, v in zip(table["demo_index"], table[key], strict=True):
            column[i] = v
        out[key] = column
    return out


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
        "| mismatch / \\|example\\| | MHD (m) | cost ratio | no path | exact paths | ρ(C, C*) "
        "| AUC impassable | impassable / passable cost |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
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
            f"| {_ci(s['cost_ratio'], 3)} | {result['no_path'][name]} "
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
    s = result["setup"]
    figs = "\n".join(f"![{f}]({figures_rel}/{f})" for f in result["figures"])
    return (
        f"{BEGIN}\n"
        f"Measured with `{command}` in {result['seconds']:.0f} s at commit `{result['code']}`: "
        f"{s['train_worlds']} training and {s['test_worlds']} held-out `{s['kind']}` worlds of "
        f"{s['size_m']:g} m on {s['cell_size']:g} m cells, {s['train_demos']} training and "
        f"{s['test_demos']} held-out demonstrations (exact optima of the true cost), at most "
        f"{s['iterations']} LEARCH iterations, seed {s['seed']}. Medians over the held-out "
        f"demonstrations with bootstrap 95 % intervals; a cost ratio of `inf` means a planned "
        f"path crossed (or slipped diagonally past) a cell that is impassable under the true "
        f"cost; *exact paths* counts planned paths with no state off the example; ρ(C, C*) is "
        f"the Spearman correlation of the cost map with the true cost over the held-out "
        f"worlds' passable cells; *AUC impassable* is the probability that a cell impassable "
        f"under the true cost gets a higher cost than a passable one, and the last column the "
        f"ratio of their median costs.\n\n"
        f"{table(result)}\n{figs}\n{END}\n"
    )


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
    parser.add_argument("--train-demos", type=int, default=None, help="override the setup")
    parser.add_argument("--iterations", type=int, default=None, help="override the setup")
    parser.add_argument("--spaces", nargs="+", choices=FEATURE_SPACES, default=FEATURE_SPACES)
    parser.add_argument("--rules", nargs="+", choices=RULES, default=RULES)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    setup = dataclasses.replace(QUICK if args.quick else Setup(), seed=args.seed)
    overrides = {"train_demos": args.train_demos, "iterations": args.iterations}
    setup = dataclasses.replace(setup, **{k: v for k, v in overrides.items() if v is not None})
    spaces, rules = tuple(args.spaces), tuple(args.rules)
    command = "python tools/reproduce_paper.py" + "".join(
        f" {a}" for a in (argv if argv is not None else sys.argv[1:])
    )
    # Only the paper-scale run with every space and rule writes into docs/.
    default = Setup(seed=setup.seed) == setup and (spaces, rules) == (FEATURE_SPACES, RULES)
    if args.quick or args.out is not None or not default:
        out = args.out or ROOT / "runs" / ("reproduce-quick" if args.quick else "reproduce-custom")
        figures, results = out / "figures", out / "results.md"
    else:
        out = ROOT / "runs" / "reproduce"
        figures, results = ROOT / "docs" / "figures", ROOT / "docs" / "results.md"
    result = run(setup, out, figures, args.workers, spaces, rules)
    rel = Path(*(figures.relative_to(results.parent).parts)).as_posix()
    write_results(results, generated_block(result, command, rel))
    print(table(result))
    print(f"wrote {results}, figures in {figures}, models and metrics.json in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
