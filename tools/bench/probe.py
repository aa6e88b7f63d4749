"""Probe benchmark: does the robot get across the cells the true cost calls passable, and not the
others?

Usage::

    python tools/bench/probe.py [--seed 0] [--cells 600] [--workers 2] [--heading axis|swath]
                                [--offsets 0 0.1 -0.1] [--truth calibrated]
                                [--out tools/bench/results/probe.json]

The held-out worlds of the full demo's configuration (``ExperimentConfig(seed=--seed)``, its
``test`` split) are costed by the calibrated truth (``--truth``: ``calibrated``, the default,
``calibrated-footprint`` or ``calibrated-fine``; its scores are reported under ``calibrated``).
``--cells`` cells are drawn from them, half among those it calls passable and half among those
it calls impassable (seeded, away from the map's edge). Each cell is probed by a short straight
drive across it, through its centre, from 1 m before it to 1 m beyond it, at its *worst
heading*:

- where the cell holds samples too steep to drive, along the fall line of that ground, uphill
  or downhill or across, whichever the calibration's limits make hardest (the least limit);
- otherwise, where the truth finds a crossing of the cell's window that no free region makes
  (:func:`learch.terrain.truecost.blocked_axes`: a wall of rocks or a thicket from side to
  side), across it: north or south where nothing joins the south and north sides, east or west
  where nothing joins the west and east sides;
- otherwise, where the cell's ground plane is tilted by more than 10 deg, along its fall line
  as above;
- otherwise the one of eight compass headings whose robot-wide swath through the cell meets the
  most blocked samples (rocks and vegetation beyond the limits), east on a tie.

``--heading swath`` keeps the rule of earlier runs, for comparison: no crossing test, so a cell
blocked by rocks or vegetation is probed along the swath that meets the most blocked samples,
which runs along a wall rather than across it.

The drive is the demo's own (:func:`sim.batch.drive_batch`, the local planner on): a cell that
the robot can get round inside its corridor counts as crossed. A probe succeeds when the
verdict is ``reached``. The peer, side by side on the same cells and drives, is the hand-set
truth (``handset``): each truth's labels are scored against the same verdicts.

``--offsets`` (metres, default ``0``) drives every probe again with its line moved sideways by
each offset, the heading and the ends' rule unchanged. The scores are those of the first offset;
beside them the benchmark reports how often the verdicts of one cell agree across the offsets
(*repeatability*): a cell whose verdict changes when the line moves 10 cm is one whose outcome
no label of the cell can predict, so the share of such cells bounds how well *any* cell-level
truth can agree with the probe.

Targets (issue: physics-grounded truth): a cell called passable is crossed >= 98 % of the time,
one called impassable fails >= 95 % of the time, on >= 500 cells.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import platform
import sys
import time
from pathlib import Path

# This folder holds a sim.py; run as a script, it would shadow the sim package.
if sys.path and Path(sys.path[0] or ".").resolve() == Path(__file__).resolve().parent:
    sys.path.pop(0)

from learch.numerics import pin_at_startup

pin_at_startup()  # the CLI's numeric kernels, set before numpy loads (learch.numerics)

import numpy as np

from learch.evaluation.metrics import wilson_interval
from learch.experiment.config import ExperimentConfig
from learch.experiment.data import make_worlds
from learch.fileio import write_json
from learch.names import TRUTHS
from learch.terrain.truecost import BLOCK_REASONS, blocked_axes, calibrated_truth, true_cost
from sim.batch import drive_batch
from sim.workers import worker_pool

LEAD_M = 1.0
"""Length of the drive before and beyond the cell, metres."""
TILTED_DEG = 10.0
"""A cell whose ground plane is tilted more than this is probed along its fall line."""


HEADING_RULES = ("swath", "axis")
"""How :func:`worst_heading` picks the heading of a cell without steep samples."""

_ACROSS = {1: (2, 6), 2: (0, 4), 3: (0, 2, 4, 6)}
"""Compass headings (multiples of 45 deg) across each :func:`blocked_axes` code."""


def worst_heading(
    truth, gradient, r: int, c: int, k: int, res: float, limits: dict, axes: int = 0
) -> float:
    """The heading (rad) of the probe of cell ``(r, c)``; see the module docstring.

    ``gradient`` is ``(gy, gx)``, the ground's slope along y and x at each sample; ``axes`` the
    cell's :func:`learch.terrain.truecost.blocked_axes` code (0 with ``--heading swath``).
    """
    rows = slice(r * k, (r + 1) * k)
    cols = slice(c * k, (c + 1) * k)
    steep = truth.sample_slope_deg[rows, cols] > limits["slope_deg"]
    gy, gx = gradient[0][rows, cols], gradient[1][rows, cols]
    tilted = math.degrees(math.atan(math.hypot(gx.mean(), gy.mean()))) > TILTED_DEG
    if steep.any() or (tilted and not axes):
        pick = steep if steep.any() else np.ones_like(steep)
        downhill = math.atan2(-gy[pick].mean(), -gx[pick].mean())
        hardest = min(("climb_deg", "descend_deg", "cross_deg"), key=lambda n: limits[n])
        turn = {"climb_deg": math.pi, "descend_deg": 0.0, "cross_deg": math.pi / 2}[hardest]
        return downhill + turn
    blocked = truth.sample_blocked[rows, cols]
    ys, xs = np.mgrid[0:k, 0:k]
    u, v = (xs + 0.5) * res - k * res / 2, (ys + 0.5) * res - k * res / 2
    best, heading = -1, 0.0
    for i in _ACROSS.get(axes, range(8)):
        a = i * math.pi / 4
        across = np.abs(-math.sin(a) * u + math.cos(a) * v)
        hits = int(np.count_nonzero(blocked & (across <= 0.5)))
        if hits > best:
            best, heading = hits, a
    return heading


def _free_ends(truth, world, centre, d, h) -> np.ndarray | None:
    """The probe's ends: ``LEAD_M`` before and beyond the cell, moved out along the line (up to
    1 m more) until the robot's centre can stand there; None where it cannot."""
    x0, y0 = world.origin
    res = world.resolution
    rows, cols = truth.sample_blocked.shape

    def free(p) -> bool:
        r, c = int((p[1] - y0) // res), int((p[0] - x0) // res)
        return 0 <= r < rows and 0 <= c < cols and not truth.sample_blocked[r, c]

    ends = []
    for sign in (-1.0, 1.0):
        for extra in np.arange(0.0, 1.01, 0.25):
            p = centre + sign * (h / 2 + LEAD_M + extra) * d
            if free(p):
                ends.append(p)
                break
        else:
            return None
    return np.array(ends)


def repeatability(probes: list[dict], offsets: list[float]) -> dict:
    """Per truth label: cells whose verdicts agree at every offset, and the best share of
    verdicts (over all cells and offsets) that one label per cell could agree with.

    >>> ps = [{"truth": "passable", "verdicts": ["reached", "reached"]},
    ...       {"truth": "passable", "verdicts": ["reached", "stuck"]}]
    >>> r = repeatability(ps, [0.0, 0.1])["passable"]
    >>> r["same_at_every_offset"], r["label_ceiling"]
    (1, 0.75)
    """
    out = {}
    for label in ("passable", "impassable"):
        group = [p for p in probes if p["truth"] == label]
        reached = [sum(v == "reached" for v in p["verdicts"]) / len(offsets) for p in group]
        out[label] = {
            "cells": len(group),
            "same_at_every_offset": sum(f in (0.0, 1.0) for f in reached),
            "label_ceiling": float(np.mean([max(f, 1.0 - f) for f in reached]))
            if group
            else math.nan,
        }
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cells", type=int, default=600)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument(
        "--heading", choices=HEADING_RULES, default="swath", help="the rule of worst headings"
    )
    parser.add_argument(
        "--truth",
        choices=[t for t in TRUTHS if t != "handset"],
        default="calibrated",
        help="the calibrated truth to score (calibrated)",
    )
    parser.add_argument(
        "--offsets",
        type=float,
        nargs="+",
        default=[0.0],
        help="sideways shifts of every probe's line, metres (the first is scored; 0)",
    )
    parser.add_argument("--out", type=Path, default=Path("tools/bench/results/probe.json"))
    args = parser.parse_args(argv)
    if not all(math.isfinite(o) and abs(o) <= LEAD_M for o in args.offsets):
        parser.error(f"--offsets must be finite shifts of at most {LEAD_M} m")
    logging.basicConfig(level=logging.WARNING)

    config = ExperimentConfig(seed=args.seed, truth=args.truth)
    h = config.cell_size
    worlds = make_worlds(config, "test")
    model = config.truth_model()
    limits = model.limits() | {
        n: model.robot.limit(n) for n in ("climb_deg", "descend_deg", "cross_deg")
    }
    rng = np.random.default_rng(args.seed)
    started = time.perf_counter()
    candidates = {"passable": [], "impassable": []}
    maps = {}
    for wi, world in enumerate(worlds):
        truth = calibrated_truth(world, h, model)
        gradient = np.gradient(world.elevation, world.resolution)
        if args.heading == "axis":
            margin = round(model.around_m / world.resolution)
            axes = blocked_axes(~truth.sample_blocked, round(h / world.resolution), margin)
        else:
            axes = np.zeros(truth.cost.shape, dtype=np.int64)
        maps[world.world_id] = (truth, gradient, true_cost(world, h, "handset"), axes)
        rows, cols = truth.cost.shape
        inner = np.zeros((rows, cols), dtype=bool)
        inner[1:-1, 1:-1] = True
        for label, mask in (
            ("passable", np.isfinite(truth.cost)),
            ("impassable", ~np.isfinite(truth.cost)),
        ):
            candidates[label] += [(wi, int(r), int(c)) for r, c in np.argwhere(mask & inner)]
    chosen = []
    for label, pool in candidates.items():
        take = min(args.cells // 2, len(pool))
        picks = rng.choice(len(pool), size=take, replace=False)
        chosen += [(label, *pool[i]) for i in sorted(picks)]

    k = round(h / worlds[0].resolution)
    probes = []
    for label, wi, r, c in chosen:
        world = worlds[wi]
        truth, gradient, handset, axes = maps[world.world_id]
        heading = worst_heading(truth, gradient, r, c, k, world.resolution, limits, int(axes[r, c]))
        middle = np.array(world.origin) + (np.array([c, r]) + 0.5) * h
        d = np.array([math.cos(heading), math.sin(heading)])
        lines = []
        for offset in args.offsets:
            centre = middle + offset * np.array([-d[1], d[0]])
            ends = _free_ends(truth, world, centre, d, h)
            if not lines:
                on_free = ends is not None  # of the scored (first) line
            if ends is None:
                reach = h / 2 + LEAD_M
                ends = np.array([centre - reach * d, centre + reach * d])
            lines.append(ends)
        ends = lines[0]
        probes.append(
            {
                "world": world.world_id,
                "cell": [r, c],
                "truth": label,
                "reason": BLOCK_REASONS[int(truth.reason[r, c])],
                "handset": "passable" if np.isfinite(handset[r, c]) else "impassable",
                "heading_deg": math.degrees(heading) % 360.0,
                "sides": int(truth.sides[r, c]),
                "blocked_axes": int(axes[r, c]),
                "free": float(truth.free[r, c]),
                "ends_free": on_free,
                "path": ends,
                "lines": lines,
            }
        )
    with worker_pool(max_workers=args.workers) as pool:
        for world in worlds:
            mine = [p for p in probes if p["world"] == world.world_id]
            paths = [line for p in mine for line in p.pop("lines")]
            rollouts = iter(drive_batch(world, paths, executor=pool))
            for p in mine:
                p["verdicts"] = [next(rollouts).verdict for _ in args.offsets]
                p["verdict"] = p["verdicts"][0]
                p["path"] = p["path"].tolist()
    wall = time.perf_counter() - started

    def score(key: str, free_ends: bool = False) -> dict:
        out = {}
        for label, want in (("passable", True), ("impassable", False)):
            group = [p for p in probes if p[key] == label and (p["ends_free"] or not free_ends)]
            right = sum((p["verdict"] == "reached") == want for p in group)
            out[label] = {
                "cells": len(group),
                "agree": right,
                "rate": right / len(group) if group else math.nan,
                "wilson95": wilson_interval(right, len(group)),
            }
        return out

    by_reason = {}
    for reason in BLOCK_REASONS[1:]:
        group = [p for p in probes if p["reason"] == reason]
        if group:
            by_reason[reason] = {
                "cells": len(group),
                "failed": sum(p["verdict"] != "reached" for p in group),
            }
    repeat = repeatability(probes, args.offsets)
    verdicts = {}
    for p in probes:
        verdicts.setdefault(p["truth"], {}).setdefault(p["verdict"], 0)
        verdicts[p["truth"]][p["verdict"]] += 1
    result = {
        "benchmark": "probe",
        "seed": args.seed,
        "heading": args.heading,
        "truth": args.truth,
        "worlds": [w.world_id for w in worlds],
        "cells": len(probes),
        "free_ends": score("truth", free_ends=True),
        "calibrated": score("truth"),
        "handset": score("handset"),
        "impassable_by_reason": by_reason,
        "verdicts": verdicts,
        "offsets_m": list(args.offsets),
        "repeatability": repeat,
        "wall_s": wall,
        "workers": args.workers,
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
        "probes": probes,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_json(args.out, result)
    for key in ("calibrated", "handset", "free_ends"):
        s = result[key]
        print(
            f"{key:>10}: passable crossed {s['passable']['agree']}/{s['passable']['cells']} "
            f"({s['passable']['rate']:.1%}), impassable failed "
            f"{s['impassable']['agree']}/{s['impassable']['cells']} "
            f"({s['impassable']['rate']:.1%})"
        )
    print(f"by reason: {by_reason}")
    if len(args.offsets) > 1:
        for label, r in repeat.items():
            print(
                f"repeatability, {label}: the same verdict at every offset on "
                f"{r['same_at_every_offset']}/{r['cells']} cells; best agreement any label of "
                f"these cells could reach {r['label_ceiling']:.1%}"
            )
    print(f"verdicts: {verdicts}")
    print(f"{len(probes)} probes in {wall:.0f} s on {args.workers} workers; wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
