"""Why a rollout failed, in the terms of the robot's calibration: one class per failure.

:func:`explain_failure` looks at the ground within :data:`NEAR_M` of where a failed rollout ended
(its last trace sample) and names the hazard the calibration says stops the robot there:

- ``start``: it failed within :data:`START_S` of the start: it was set down where it cannot
  stand (on a rock, across a ravine wall), before driving at all;
- ``vegetation``: the resistance there reaches :data:`NEAR_LIMIT` of what it pushes through;
- ``slope``: the ground there is steeper than that share of the least slope limit;
- ``rock``: a rock there is taller than that share of the tallest rock it drives over;
- ``control``: none of those: the ground is within the limits, so the path follower (or a
  hazard between the samples) is to blame.

The hazards are tried in that order, the most specific first: vegetation and rocks rarely sit
on ground steep enough to explain a failure alone.

>>> FAILURE_CLASSES
('start', 'vegetation', 'slope', 'rock', 'control')
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from learch.terrain.cells import surface_layers
from learch.terrain.truecost import CalibratedTruth
from learch.terrain.vegetation import vegetation_resistance
from learch.world.world import World
from sim.outcomes import FAILURE_CLASSES, FAILURE_COLOURS

__all__ = [
    "FAILURE_CLASSES",
    "FAILURE_COLOURS",
    "explain_failure",
    "explain_failures",
    "write_failure_maps",
]

NEAR_M = 1.5
"""Radius around the end of a failed rollout that is searched for its cause, metres."""
NEAR_LIMIT = 0.9
"""Share of a calibrated limit from which a hazard explains a failure."""
START_S = 1.0
"""A rollout that fails this soon after its start failed at its start, seconds."""


class _Ground:
    """The hazard fields of one world, computed once for all its failures."""

    def __init__(self, world: World) -> None:
        gy, gx = np.gradient(world.elevation, world.resolution)
        self.world = world
        self.slope_deg = np.degrees(np.arctan(np.hypot(gx, gy)))
        self.rock_m = surface_layers(world).rock_height
        self.vegetation_n = vegetation_resistance(world)

    def near(self, x: float, y: float) -> dict[str, float]:
        w = self.world
        res, (x0, y0) = w.resolution, w.origin
        rows, cols = w.shape
        n = math.ceil(NEAR_M / res)
        r, c = int((y - y0) // res), int((x - x0) // res)
        rs = slice(max(r - n, 0), min(r + n + 1, rows))
        cs = slice(max(c - n, 0), min(c + n + 1, cols))
        if rs.start >= rs.stop or cs.start >= cs.stop:
            return {"slope_deg": 0.0, "rock_m": 0.0, "vegetation_n": 0.0}
        return {
            "slope_deg": float(self.slope_deg[rs, cs].max()),
            "rock_m": float(self.rock_m[rs, cs].max()),
            "vegetation_n": float(self.vegetation_n[rs, cs].max()),
        }


def explain_failure(
    world: World, rollout: Any, truth: CalibratedTruth | None = None, ground: Any = None
) -> dict[str, Any]:
    """The class of a failed rollout and the evidence for it.

    Parameters
    ----------
    world : World
    rollout : sim.rollout.Rollout
        Its verdict is not ``reached``; its trace gives where it ended.
    truth : CalibratedTruth, optional
        Whose calibration's limits apply; the bundled one when None.
    ground : optional
        The world's hazard fields, reused across calls of one world (made here when None).

    Returns
    -------
    dict
        ``class`` (one of :data:`FAILURE_CLASSES`), ``verdict``, ``x``, ``y`` (m, where it
        ended), ``near`` (the steepest slope, deg, tallest rock, m, and strongest vegetation, N,
        within :data:`NEAR_M`) and ``detail``, one line.
    """
    truth = CalibratedTruth() if truth is None else truth
    limits = truth.limits()
    ground = _Ground(world) if ground is None else ground
    pos = rollout.trace.get("pos", np.zeros((0, 3)))
    if len(pos):
        x, y = float(pos[-1][0]), float(pos[-1][1])
    else:
        x, y = (float(v) for v in world.origin)
    near = ground.near(x, y)
    checks = (
        ("vegetation", "vegetation_n", "N"),
        ("slope", "slope_deg", "deg"),
        ("rock", "rock_m", "m"),
    )
    if rollout.time_s <= START_S:
        kind = "start"
        detail = f"{rollout.verdict} {rollout.time_s:.1f} s after the start"
    else:
        kind = "control"
        detail = (
            f"within 1.5 m, slope {near['slope_deg']:.3g} deg, rock {near['rock_m']:.3g} m, "
            f"vegetation {near['vegetation_n']:.3g} N: all under {NEAR_LIMIT:.0%} of the limits"
        )
        for name, key, unit in checks:
            if near[key] >= NEAR_LIMIT * limits[key]:
                kind = name
                detail = f"{key.split('_')[0]} {near[key]:.3g} {unit} (limit {limits[key]:.3g})"
                break
    return {
        "class": kind,
        "verdict": rollout.verdict,
        "x": x,
        "y": y,
        "near": near,
        "detail": f"{rollout.verdict} at ({x:.1f}, {y:.1f}) m: {detail}",
    }


def explain_failures(
    worlds: Sequence[World],
    demos: Sequence[Any],
    driven: Mapping[str, Sequence[tuple[int, Any]]],
    truth: CalibratedTruth | None = None,
) -> dict[str, list[dict]]:
    """:func:`explain_failure` for every failed rollout of every planner.

    ``driven`` maps a planner to its ``(demo_index, Rollout)`` pairs; each result carries its
    ``demo`` index and ``world`` id too.
    """
    by_id = {w.world_id: w for w in worlds}
    grounds: dict[str, _Ground] = {}
    out: dict[str, list[dict]] = {}
    for name, pairs in driven.items():
        rows = []
        for i, rollout in pairs:
            if rollout.verdict == "reached":
                continue
            wid = demos[i].world_id
            if wid not in grounds:
                grounds[wid] = _Ground(by_id[wid])
            info = explain_failure(by_id[wid], rollout, truth, grounds[wid])
            rows.append({"demo": i, "world": wid, **info})
        out[name] = rows
    return out


def write_failure_maps(
    out: Path,
    worlds: Sequence[World],
    truths: Mapping[str, np.ndarray],
    demos: Sequence[Any],
    driven: Mapping[str, Sequence[tuple[int, Any]]],
    failures: Sequence[dict],
    cell_size: float,
    who: str = "expert",
) -> list[str]:
    """One PNG per world, ``failures_<world>.png``: ``who``'s failed rollouts over the true cost,
    coloured by class; returns the file names written."""
    from learch.evaluation.figures import grid_extent, labelled_path_map

    rollouts = dict(driven.get(who, ()))
    written = []
    for world in worlds:
        mine = [f for f in failures if f["world"] == world.world_id]
        traces = [rollouts[f["demo"]].trace["pos"][:, :2] for f in mine]
        keep = [k for k, t in enumerate(traces) if len(t)]
        if not keep:
            continue
        truth = truths[world.world_id]
        name = f"failures_{world.world_id}.png"
        labelled_path_map(
            out / name,
            truth,
            grid_extent(truth.shape, cell_size, world.origin),
            [traces[k] for k in keep],
            [mine[k]["class"] for k in keep],
            FAILURE_COLOURS,
            title=f"world {world.world_id}: the {who}'s failed rollouts by class",
            background_label="true cost",
        )
        written.append(name)
    return written
