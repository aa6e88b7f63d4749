"""The run report: traversal summaries of rollouts and ``report.md`` from ``metrics.json``.

``metrics.json`` of a run folder holds::

    {"config": {...},
     "learning": {model: {metric: {"median", "ci95": [lo, hi], "mean", "n"}}},
     "impassable_paths": {model: {"count", "n", "share", "ci95": [lo, hi]}},
     "traversal": {planner: {"n", "success_rate", "success_ci95", "verdicts": {verdict: count},
                             "time_s": summary, "energy_j": summary}},
     "figures": {name: path relative to the run folder},
     "recording": "run.rrd",
     "timings": {stage: {"wall_s", "cpu_s", "children_cpu_s"}}}

``figures`` may also be a list of relative paths, named by their file stems. Without a
``config`` field, the top-level fields other than :data:`RESULT_FIELDS` make the configuration
table.

:func:`summarize_rollouts` builds its ``traversal`` part; :func:`write_report` renders the whole
of it as ``report.md``.

Numbers are written one way everywhere (:func:`format_number`): counts as integers; other
numbers with 3 decimals below 1000 in magnitude and rounded to integers from 1000 on; success
rates as percentages with one decimal; a missing or non-finite value (JSON ``null``) as ``n/a``.
A summary reads ``median [lo, hi]``, its bootstrap 95 % confidence interval in brackets.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from learch.errors import InputError
from learch.evaluation.evaluate import NLL
from learch.evaluation.metrics import METRICS, summarize, wilson_interval
from learch.fileio import write_text
from sim.outcomes import FAILURE_CLASSES, VERDICTS

METRIC_TITLES = {
    "precision": "precision",
    "precision_within_one": "precision within one cell",
    "mismatch": "mismatch (cells)",
    "relative_mismatch": "relative mismatch",
    "modified_hausdorff_m": "modified Hausdorff (m)",
    "cost_ratio": "cost ratio",
    "nll": "NLL of the demonstrations (nats)",
}
"""Row titles of the learning metrics of :data:`learch.evaluation.metrics.METRICS`; others keep
their key."""

REPORT_NAME = "report.md"

RESULT_FIELDS = (
    "learning",
    "impassable_paths",
    "traversal",
    "figures",
    "recording",
    "per_trajectory",
    "timings",
    "environment",
)
"""Fields of ``metrics.json`` that are results, not configuration."""


def summarize_rollouts(
    rollouts: Mapping[str, Sequence[Any]], seed: int = 0, n_boot: int = 2000
) -> dict[str, dict]:
    """Success rate, verdict counts, time and energy of the rollouts of each planner.

    Parameters
    ----------
    rollouts : dict of str to list of Rollout
        Per planner (cost function) name, objects with ``verdict``, ``time_s`` (s) and
        ``energy_j`` (J), as :class:`sim.rollout.Rollout`.
    seed, n_boot :
        Bootstrap settings of :func:`learch.evaluation.metrics.summarize`.

    Returns
    -------
    dict, JSON-safe
        Per planner ``{"n", "success_rate", "success_ci95", "verdicts", "time_s", "energy_j"}``
        (``success_ci95`` the Wilson 95 % interval of the success rate). ``verdicts``
        counts every verdict of :data:`sim.outcomes.VERDICTS` (zeros included) and any other one
        met. The time and energy summaries are over the rollouts that reached their goal only (their
        ``n``); ``success_rate`` is ``None`` for a planner without rollouts.

    Examples
    --------
    >>> from types import SimpleNamespace as R
    >>> runs = [R(verdict="reached", time_s=10.0, energy_j=50.0), R(verdict="stuck", time_s=3.0,
    ...         energy_j=9.0), R(verdict="reached", time_s=12.0, energy_j=70.0)]
    >>> s = summarize_rollouts({"hybrid": runs}, n_boot=100)["hybrid"]
    >>> s["n"], round(s["success_rate"], 3), s["verdicts"]["stuck"], s["time_s"]["median"]
    (3, 0.667, 1, 11.0)
    """
    out: dict[str, dict] = {}
    for planner, runs in rollouts.items():
        runs = list(runs)
        verdicts = {v: 0 for v in VERDICTS}
        times, energies = [], []
        for i, run in enumerate(runs):
            verdict = getattr(run, "verdict", None)
            if not isinstance(verdict, str):
                raise InputError(
                    f"rollouts[{planner!r}][{i}].verdict must be a str, got {verdict!r}"
                )
            verdicts[verdict] = verdicts.get(verdict, 0) + 1
            if verdict == "reached":
                times.append(float(run.time_s))
                energies.append(float(run.energy_j))
        out[str(planner)] = {
            "n": len(runs),
            "success_rate": verdicts["reached"] / len(runs) if runs else None,
            "success_ci95": wilson_interval(verdicts["reached"], len(runs))
            if runs
            else [None, None],
            "verdicts": verdicts,
            "time_s": summarize(times, seed=seed, n_boot=n_boot),
            "energy_j": summarize(energies, seed=seed, n_boot=n_boot),
        }
    return out


def format_number(value: Any) -> str:
    """One number as every table of the report writes it (see the module docstring).

    Examples
    --------
    >>> [format_number(v) for v in (3, 0.81234, 12.0, 15432.6, None, float("inf"))]
    ['3', '0.812', '12.000', '15433', 'n/a', 'inf']
    """
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, int):
        return str(value)
    x = float(value)
    if math.isnan(x):
        return "n/a"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:.0f}" if abs(x) >= 1000 else f"{x:.3f}"


def format_rate(value: float | None) -> str:
    """A fraction in [0, 1] as a percentage with one decimal (``0.8`` -> ``'80.0 %'``)."""
    return "n/a" if value is None else f"{100 * float(value):.1f} %"


def format_share(share: Mapping[str, Any] | None) -> str:
    """``count/n [lo, hi]`` of a count among ``n``, its Wilson interval as percentages.

    >>> format_share({"count": 5, "n": 100, "ci95": [0.0215, 0.1118]})
    '5/100 [2.1 %, 11.2 %]'
    """
    if not share or share.get("n") is None:
        return "n/a"
    lo, hi = (share.get("ci95") or [None, None])[:2]
    return f"{share['count']}/{share['n']} [{format_rate(lo)}, {format_rate(hi)}]"


def format_summary(summary: Mapping[str, Any] | None) -> str:
    """``median [lo, hi]`` of a summary dict, or ``n/a`` when it has no values.

    Examples
    --------
    >>> format_summary({"median": 0.5, "ci95": [0.25, 0.75], "mean": 0.5, "n": 4})
    '0.500 [0.250, 0.750]'
    """
    if not summary or not summary.get("n"):
        return "n/a"
    lo, hi = summary.get("ci95") or (None, None)
    return f"{format_number(summary.get('median'))} [{format_number(lo)}, {format_number(hi)}]"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |" for row in rows]
    return lines


def _section(metrics: Mapping[str, Any], name: str) -> dict:
    value = metrics.get(name) or {}
    if not isinstance(value, Mapping):
        raise InputError(f"metrics field {name!r} must be an object, got {type(value).__name__}")
    return dict(value)


def _flatten(config: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    items: list[tuple[str, Any]] = []
    for key in sorted(config):
        value = config[key]
        if isinstance(value, Mapping) and value:
            items += _flatten(value, f"{prefix}{key}.")
        else:
            items.append((f"{prefix}{key}", value))
    return items


def configuration_lines(metrics: Mapping[str, Any]) -> list[str]:
    """The configuration as a two-column table of dotted keys and JSON values."""
    if "config" in metrics:
        config = _section(metrics, "config")
    else:  # a metrics.json without a config block: its other settings stand in
        config = {k: v for k, v in metrics.items() if k not in RESULT_FIELDS}
    if not config:
        return ["No configuration was recorded."]
    rows = [
        (f"`{k}`", v if isinstance(v, str) else json.dumps(v, sort_keys=True))
        for k, v in _flatten(config)
    ]
    return _table(("setting", "value"), rows)


def learning_lines(metrics: Mapping[str, Any]) -> list[str]:
    """A table of metrics (rows) by model (columns), each ``median [95 % CI]``."""
    learning = _section(metrics, "learning")
    if not learning:
        return ["No learning metrics in this run."]
    models = list(learning)
    names: list[str] = [m for m in (*METRICS, NLL) if any(m in learning[k] for k in models)]
    names += sorted({m for k in models for m in learning[k]} - set(names))
    rows = [["n (trajectories)"] + [format_number(_first_n(learning[k])) for k in models]]
    for m in names:
        rows.append(
            [METRIC_TITLES.get(m, m)] + [format_summary(learning[k].get(m)) for k in models]
        )
    crossing = metrics.get("impassable_paths") or {}
    if crossing:
        rows.append(
            ["paths through impassable cells"] + [format_share(crossing.get(k)) for k in models]
        )
    lines = [
        "Median over trajectories [bootstrap 95 % confidence interval]. `n/a` marks a value that "
        "is not finite: for the cost ratio, planned paths that cross a cell impassable under the "
        "true cost. Paths through impassable cells: their count of all planned paths [Wilson 95 % "
        "interval of the share].",
        "",
    ]
    return lines + _table(["metric", *models], rows)


def _first_n(per_metric: Mapping[str, Any]) -> int | None:
    ns = [s.get("n") for s in per_metric.values() if isinstance(s, Mapping)]
    return max((n for n in ns if n is not None), default=None)


def traversal_lines(metrics: Mapping[str, Any]) -> list[str]:
    """A table of the rollout verdicts, time and energy by cost function (planner)."""
    traversal = _section(metrics, "traversal")
    if not traversal:
        return ["No rollouts in this run."]
    seen = {v for s in traversal.values() for v in (s.get("verdicts") or {})}
    verdicts = [*VERDICTS, *sorted(seen - set(VERDICTS))]
    header = ["cost function", "n", "success rate", *verdicts, "time (s)", "energy (J)"]
    rows = []
    for planner, s in traversal.items():
        counts = s.get("verdicts") or {}
        lo, hi = (s.get("success_ci95") or [None, None])[:2]
        rate = format_rate(s.get("success_rate"))
        if lo is not None:
            rate += f" [{format_rate(lo)}, {format_rate(hi)}]"
        rows.append(
            [planner, format_number(s.get("n")), rate]
            + [format_number(int(counts.get(v, 0))) for v in verdicts]
            + [format_summary(s.get("time_s")), format_summary(s.get("energy_j"))]
        )
    lines = [
        "Success rate [Wilson 95 % interval]. Time and energy: median over the rollouts that "
        "reached their goal [bootstrap 95 % confidence interval].",
        "",
    ]
    return lines + _table(header, rows)


def navigation_lines(metrics: Mapping[str, Any]) -> list[str]:
    """The navigation row: per cost function, navigating with sensing beside following the
    full-map plan, on the same held-out pairs (``metrics["navigation"]``)."""
    navigation = _section(metrics, "navigation")
    header = [
        "cost function",
        "n",
        "success, sensing",
        "success, full map",
        "time (s), sensing",
        "time (s), full map",
        "distance ratio",
        "replans",
        "map seen",
    ]
    rows = [
        [
            name,
            format_number(s.get("n")),
            format_rate(s.get("success_rate")),
            format_rate(s.get("full_map_success_rate")),
            format_summary(s.get("time_s")),
            format_summary(s.get("full_map_time_s")),
            format_number(s.get("distance_ratio")),
            format_number(s.get("replans_mean")),
            format_rate(s.get("seen_mean")),
        ]
        for name, s in navigation.items()
    ]
    lines = [
        "Navigating with the mast LiDAR and replanning on the sensed map (sim.navigate), "
        "beside driving the plan made once on the whole map, between the same cells. Time: "
        "median over the rollouts that reached their goal; distance ratio: distance driven "
        "navigating over that of the full-map rollout, on the pairs both reached; replans and "
        "map seen: means.",
        "",
    ]
    return lines + _table(header, rows)


def timing_lines(metrics: Mapping[str, Any]) -> list[str]:
    """A table of the wall and CPU seconds of each stage (:class:`learch.experiment.StageClock`),
    in the order the stages ran (by ``start_s``), ``total`` last.

    Examples
    --------
    >>> timing_lines({"timings": {"train": {"wall_s": 2.5, "cpu_s": 4.0, "children_cpu_s": 0}}})[-1]
    '| train | 2.500 | 4.000 | 0 |'
    """
    timings = _section(metrics, "timings")
    if not timings:
        return ["No timings in this run."]
    order = sorted(
        timings, key=lambda s: (s == "total", (timings[s] or {}).get("start_s", math.inf))
    )
    rows = [
        [stage]
        + [format_number(timings[stage].get(k)) for k in ("wall_s", "cpu_s", "children_cpu_s")]
        for stage in order
    ]
    lines = [
        "Seconds. CPU is this process's, over all its threads; worker processes' CPU is apart, "
        "counted once they have exited. The writing of this report comes after the clock stops.",
        "",
    ]
    return lines + _table(("stage", "wall (s)", "CPU (s)", "worker processes' CPU (s)"), rows)


def environment_lines(metrics: Mapping[str, Any]) -> list[str]:
    """The library versions and numeric kernels a run's numbers depend on (``environment``).

    Examples
    --------
    >>> environment_lines({"environment": {"machine": "x86_64", "versions": {"numpy": "2.4.6"},
    ...                    "kernels": {"MKL_CBWR": "AVX2"}}})[-1]
    '- kernels: MKL_CBWR=AVX2'
    """
    env = _section(metrics, "environment")
    if not env:
        return ["No environment recorded in this run."]
    versions = env.get("versions") or {}
    kernels = env.get("kernels") or {}
    return [
        f"- machine: {env.get('machine', 'n/a')}, Python {env.get('python', 'n/a')}",
        "- versions: " + ", ".join(f"{k} {v}" for k, v in versions.items()),
        "- kernels: " + ", ".join(f"{k}={v}" for k, v in kernels.items()),
    ]


def figure_lines(metrics: Mapping[str, Any], run_dir: Path) -> list[str]:
    """Links to, and inline images of, the figures of ``metrics`` and any other PNG present."""
    raw = metrics.get("figures") or {}
    if isinstance(raw, list | tuple):  # a plain list of relative paths, named by their stems
        raw = {Path(str(v)).stem: v for v in raw}
    if not isinstance(raw, Mapping):
        raise InputError(f"metrics field 'figures' must be an object or a list, got {raw!r}")
    figures = {str(k): str(v) for k, v in raw.items()}
    listed = {Path(v).as_posix() for v in figures.values()}
    for png in sorted(run_dir.rglob("*.png")):
        rel = png.relative_to(run_dir).as_posix()
        if rel not in listed:
            figures[png.stem] = rel
    if not figures:
        return ["No figures in this run."]
    lines: list[str] = []
    for name, rel in figures.items():
        if (run_dir / rel).is_file():
            lines += [f"### {name}", "", f"[{rel}]({rel})", "", f"![{name}]({rel})", ""]
        else:
            lines += [f"### {name}", "", f"`{rel}` was not written.", ""]
    return lines[:-1]


def recording_lines(metrics: Mapping[str, Any], run_dir: Path) -> list[str]:
    """A link to the recording and the commands that open it."""
    rel = metrics.get("recording")
    if not rel:
        return ["No recording in this run."]
    path = run_dir / str(rel)
    if not path.is_file():
        return [f"`{rel}` was not written."]
    size_mb = path.stat().st_size / 1e6
    return [
        f"[{rel}]({rel}) ({size_mb:.1f} MB), a rerun recording of the terrain, the cost maps, "
        "the demonstrated, planned and driven paths, and the robots over simulated time.",
        "",
        f"Open it with `rerun {rel}` from this folder, or `roughnav review RUN/`, which prints "
        "these tables where no display is available.",
    ]


def failure_lines(metrics: Mapping[str, Any]) -> list[str]:
    """Failed rollouts by class (:mod:`sim.failures`) per cost function, and the expert's one
    by one, each with where it ended (marked on the ``failures_<world>.png`` maps)."""
    failures = metrics.get("failures")
    if not isinstance(failures, Mapping) or not failures:
        return ["No failure analysis in this run."]
    seen = {str(f.get("class")) for rows in failures.values() for f in rows}
    classes = [*FAILURE_CLASSES, *sorted(seen - set(FAILURE_CLASSES))]
    rows = []
    for planner, found in failures.items():
        counts = {c: sum(f.get("class") == c for f in found) for c in classes}
        rows.append(
            [planner, format_number(len(found))] + [format_number(counts[c]) for c in classes]
        )
    lines = [
        "Each failed rollout is classed by the hazard found within 1.5 m of where it ended, "
        "against the robot's calibrated limits: `start` (failed within 1 s, set down where it "
        "cannot stand), `vegetation`, `slope`, `rock` (at 90 % of a limit or more), or "
        "`control` (the ground there is within the limits).",
        "",
        *_table(["cost function", "failed", *classes], rows),
    ]
    expert = failures.get("expert") or []
    if expert:
        lines += ["", "The expert's failures (maps: `failures_<world>.png`):", ""]
        lines += [
            f"- demo {f.get('demo')} on {f.get('world')}: **{f.get('class')}**, {f.get('detail')}"
            for f in expert
        ]
    return lines


def render_report(metrics: Mapping[str, Any], run_dir: str | os.PathLike = ".") -> str:
    """The markdown of ``report.md`` for ``metrics`` (the ``metrics.json`` schema)."""
    if not isinstance(metrics, Mapping):
        raise InputError(f"metrics must be an object, got {type(metrics).__name__}")
    run_dir = Path(run_dir)
    parts = [
        ("Configuration", configuration_lines(metrics)),
        ("Learning metrics", learning_lines(metrics)),
        ("Traversal verdicts by cost function", traversal_lines(metrics)),
        *(
            [("Navigation with sensing", navigation_lines(metrics))]
            if metrics.get("navigation")
            else []
        ),
        ("Failures explained", failure_lines(metrics)),
        ("Figures", figure_lines(metrics, run_dir)),
        ("Recording", recording_lines(metrics, run_dir)),
        ("Stage timings", timing_lines(metrics)),
        ("Environment", environment_lines(metrics)),
    ]
    lines = ["# roughnav run report", ""]
    for title, body in parts:
        lines += [f"## {title}", "", *body, ""]
    return "\n".join(lines)


def summary_text(metrics: Mapping[str, Any]) -> str:
    """The learning and traversal tables alone, for a terminal."""
    lines = ["Learning metrics", "", *learning_lines(metrics), ""]
    lines += ["Traversal verdicts by cost function", "", *traversal_lines(metrics)]
    return "\n".join(lines) + "\n"


def write_report(run_dir: str | os.PathLike, metrics: Mapping[str, Any]) -> Path:
    """Write ``report.md`` into ``run_dir`` atomically and return its path.

    Raises
    ------
    InputError
        If ``run_dir`` is not a folder or ``metrics`` does not follow the schema.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     text = write_report(folder, {"config": {"seed": 0}}).read_text()
    >>> [line for line in text.splitlines() if line.startswith("## ")][:2]
    ['## Configuration', '## Learning metrics']
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise InputError(f"{run_dir}: run folder does not exist")
    path = run_dir / REPORT_NAME
    write_text(path, render_report(metrics, run_dir))
    return path
