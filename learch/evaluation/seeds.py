"""Statistics across repeated experiments: per-seed values, intervals and paired sign tests.

One experiment (one seed: its own worlds, demonstrations and training) reduces each model to a
handful of numbers: the mean precision and precision within one cell over its held-out
demonstrations, the median cost ratio and NLL, the count of planned paths through truly
impassable cells, and, where its paths were driven, the count that reached the goal. Over
several seeds this module gives

- :func:`t_interval`: the mean of one such number over the seeds with a Student-t 95 % interval,
  the uncertainty a new seed (new worlds) would meet, not only new demonstrations;
- :func:`sign_test`: the exact two-sided binomial sign test of paired wins against losses;
- :func:`compare_seeds`: model ``a`` against model ``b``, seed by seed, per number;
- :func:`compare_demos`: the same over every held-out demonstration of every seed, pooled.

The per-seed numbers come from the JSON of an experiment (:func:`seed_values`): a ``learning``
summary per model (:func:`learch.evaluation.metrics.summarize` of each metric), optionally its
``impassable_paths`` and, for driven models, ``traversal``. A cost ratio or NLL that is infinite
is ``None`` in JSON and counts as ``+inf`` here: worse than any finite value, equal to another
infinite one.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Mapping, Sequence

HIGHER, LOWER = "higher", "lower"

NUMBERS = {
    "precision": HIGHER,
    "within_one": HIGHER,
    "cost_ratio": LOWER,
    "nll": LOWER,
    "impassable": LOWER,
    "reached": HIGHER,
}
"""The per-seed numbers of a model and which direction is better."""

T95 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262}
"""Two-sided 95 % quantiles of Student's t by degrees of freedom (10 and more: 2.228 and less)."""


def t_interval(values: Sequence[float]) -> dict:
    """Mean of ``values`` with its Student-t 95 % interval (``None`` bounds for one value).

    Infinite values give an infinite mean and no interval.

    >>> t_interval([0.5, 0.7, 0.6])["ci95"]
    [0.3516, 0.8484]
    >>> t_interval([2.0])
    {'mean': 2.0, 'ci95': [None, None], 'n': 1}
    """
    n = len(values)
    if n == 0:
        return {"mean": None, "ci95": [None, None], "n": 0}
    mean = sum(values) / n
    if n < 2 or not math.isfinite(mean):
        return {"mean": mean if math.isfinite(mean) else None, "ci95": [None, None], "n": n}
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    half = T95.get(n - 1, 2.228) * sd / math.sqrt(n)
    return {"mean": mean, "ci95": [round(mean - half, 4), round(mean + half, 4)], "n": n}


def sign_test(wins: int, losses: int) -> float:
    """Exact two-sided sign test: the probability, with wins and losses equally likely, of a
    split at least as uneven as ``wins`` against ``losses`` (ties are left out beforehand).

    With 5 paired seeds the smallest possible p is 2 / 2**5 = 0.0625: five seeds can show a
    consistent direction but never reach p < 0.05 on their own.

    >>> sign_test(5, 0)
    0.0625
    >>> sign_test(3, 2)
    1.0
    >>> sign_test(0, 0)
    1.0
    """
    n = wins + losses
    if n == 0:
        return 1.0
    k = min(wins, losses)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2**n
    return min(1.0, 2 * tail)


def _finite_or_inf(value: float | None) -> float:
    return math.inf if value is None else float(value)


def seed_values(metrics: Mapping) -> dict[str, dict[str, float]]:
    """The numbers of :data:`NUMBERS` for every model of one experiment's JSON.

    ``metrics["learning"][name]`` holds the summaries of ``precision``,
    ``precision_within_one``, ``cost_ratio`` and optionally ``nll``; ``impassable_paths`` and
    ``traversal`` (``{"verdicts": {...}, "n": ...}``) are optional, per model. Precision and
    within one are means over the held-out demonstrations, cost ratio and NLL medians
    (``inf`` where infinite), ``impassable`` and ``reached`` shares of their counts.

    >>> s = {"mean": 0.5, "median": 0.4}
    >>> m = {"learning": {"a": {"precision": s, "precision_within_one": s,
    ...                         "cost_ratio": {"median": None}}}}
    >>> seed_values(m)["a"]
    {'precision': 0.5, 'within_one': 0.5, 'cost_ratio': inf}
    """
    out: dict[str, dict[str, float]] = {}
    impassable = metrics.get("impassable_paths", {})
    traversal = metrics.get("traversal", {})
    for name, learning in metrics["learning"].items():
        row = {
            "precision": float(learning["precision"]["mean"]),
            "within_one": float(learning["precision_within_one"]["mean"]),
            "cost_ratio": _finite_or_inf(learning["cost_ratio"]["median"]),
        }
        if "nll" in learning:
            row["nll"] = _finite_or_inf(learning["nll"]["median"])
        if name in impassable and impassable[name]["n"]:
            row["impassable"] = impassable[name]["count"] / impassable[name]["n"]
        if name in traversal and traversal[name]["n"]:
            t = traversal[name]
            row["reached"] = t["verdicts"].get("reached", 0) / t["n"]
        out[name] = row
    return out


def _paired(pairs: Sequence[tuple[float, float]], better: str) -> dict:
    """Wins/ties/losses of the first value against the second and their sign test."""
    wins = ties = losses = 0
    for x, y in pairs:
        if x == y:
            ties += 1
        elif (x > y) == (better == HIGHER):
            wins += 1
        else:
            losses += 1
    return {"wins": wins, "ties": ties, "losses": losses, "p": sign_test(wins, losses)}


def compare_seeds(per_seed: Sequence[Mapping[str, Mapping[str, float]]], a: str, b: str) -> dict:
    """Model ``a`` against ``b`` seed by seed: per number of :data:`NUMBERS` that both have on
    every seed, wins/ties/losses (a win: ``a`` better on that seed) and the sign test's p.

    >>> seeds = [{"a": {"within_one": 0.8}, "b": {"within_one": 0.7}}] * 5
    >>> compare_seeds(seeds, "a", "b")["within_one"]
    {'wins': 5, 'ties': 0, 'losses': 0, 'p': 0.0625}
    """
    out = {}
    for number, better in NUMBERS.items():
        if all(number in s[a] and number in s[b] for s in per_seed):
            out[number] = _paired([(s[a][number], s[b][number]) for s in per_seed], better)
    return out


DEMO_NUMBERS = {"precision_within_one": HIGHER, "mismatch": LOWER, "cost_ratio": LOWER}
"""The per-demonstration metrics :func:`compare_demos` pairs, and which direction is better."""


def compare_demos(
    per_trajectory: Sequence[Mapping[str, Mapping[str, list]]], a: str, b: str
) -> dict:
    """Model ``a`` against ``b`` on every held-out demonstration of every seed, pooled.

    ``per_trajectory[k][name][metric]`` is seed ``k``'s list over its demonstrations (``None``
    where a model found no path, and for a cost ratio, where infinite). Demonstrations that
    either model found no path for are left out (``mismatch`` is ``None`` there).

    >>> t = [{"a": {"mismatch": [1, 2, None], "precision_within_one": [1, 1, None],
    ...             "cost_ratio": [1.0, None, None]},
    ...       "b": {"mismatch": [2, 2, 3], "precision_within_one": [0.5, 1, 1],
    ...             "cost_ratio": [1.1, 1.0, 1.0]}}]
    >>> compare_demos(t, "a", "b")["mismatch"]
    {'wins': 1, 'ties': 1, 'losses': 0, 'p': 1.0, 'n': 2}
    """
    out = {}
    for metric, better in DEMO_NUMBERS.items():
        pairs = []
        for seed in per_trajectory:
            ta, tb = seed[a], seed[b]
            for i, (ma, mb) in enumerate(zip(ta["mismatch"], tb["mismatch"], strict=True)):
                if ma is None or mb is None:
                    continue
                x, y = ta[metric][i], tb[metric][i]
                if metric == "cost_ratio":
                    x, y = _finite_or_inf(x), _finite_or_inf(y)
                pairs.append((x, y))
        out[metric] = {**_paired(pairs, better), "n": len(pairs)}
    return out


def across_seeds(per_seed: Sequence[Mapping[str, Mapping[str, float]]]) -> dict:
    """Per model and number: the per-seed values, and their mean with a Student-t 95 % interval
    (for ``cost_ratio`` and ``nll``, whose per-seed medians may be infinite, also the median of
    the per-seed values). Models or numbers missing from a seed are left out.

    >>> out = across_seeds([{"a": {"cost_ratio": 1.0}}, {"a": {"cost_ratio": math.inf}},
    ...                     {"a": {"cost_ratio": 1.2}}])
    >>> out["a"]["cost_ratio"]["median"], out["a"]["cost_ratio"]["mean"]
    (1.2, None)
    """
    names = [n for n in per_seed[0] if all(n in s for s in per_seed)]
    out: dict[str, dict] = {}
    for name in names:
        row = {}
        for number in NUMBERS:
            if not all(number in s[name] for s in per_seed):
                continue
            values = [s[name][number] for s in per_seed]
            entry = {"values": [v if math.isfinite(v) else None for v in values]}
            entry.update(t_interval(values))
            if number in ("cost_ratio", "nll"):
                median = statistics.median(values)
                entry["median"] = median if math.isfinite(median) else None
            row[number] = entry
        out[name] = row
    return out


def format_mean(entry: Mapping | None, digits: int = 3) -> str:
    """``mean [low, high]`` of a :func:`t_interval` entry (``inf`` for an infinite mean).

    >>> format_mean(t_interval([0.5, 0.7, 0.6]))
    '0.600 [0.352, 0.848]'
    """
    if entry is None:
        return "-"
    if entry["mean"] is None:
        return "inf"
    lo, hi = entry["ci95"]
    interval = "" if lo is None else f" [{lo:.{digits}f}, {hi:.{digits}f}]"
    return f"{entry['mean']:.{digits}f}{interval}"


def format_per_seed(entry: Mapping | None, digits: int = 3) -> str:
    """``median (value / value / ...)`` of an :func:`across_seeds` entry of a ratio.

    >>> entry = across_seeds([{"a": {"nll": 2.0}}, {"a": {"nll": math.inf}}])["a"]["nll"]
    >>> format_per_seed(entry, 1)
    'inf (2.0 / inf)'
    """
    if entry is None:
        return "-"
    values = " / ".join("inf" if v is None else f"{v:.{digits}f}" for v in entry["values"])
    median = entry.get("median")
    return f"{'inf' if median is None else f'{median:.{digits}f}'} ({values})"


def format_paired(c: Mapping | None) -> str:
    """``wins / ties / losses (p ...)`` of a comparison.

    >>> format_paired({"wins": 5, "ties": 0, "losses": 0, "p": 0.0625})
    '5 / 0 / 0 (p 0.0625)'
    """
    if c is None:
        return "-"
    return f"{c['wins']} / {c['ties']} / {c['losses']} (p {c['p']:.3g})"
