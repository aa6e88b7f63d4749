"""Physics feedback for LEARCH: failed drives as negative examples (docs/formulation.md §6).

learch knows no physics. The drives are made by a function the caller passes to
:func:`learch.learning.train.train` (``sim.feedback.physics_drive`` drives them in MuJoCo); this
module chooses what is driven and turns the failures into training signal.

Every ``K = feedback_every`` iterations, on the plain plans of the training demonstrations under
the current cost:

1. **Stretches**: each plan's maximal runs of cells farther than one cell (Chebyshev distance)
   from every cell of its example, each run extended by one cell at both ends, onto the
   example's corridor. The rest of a plan follows the example, which the expert drove; what is
   in question is only where the plan leaves it. A stretch already driven is not driven again.
   A run longer than ``feedback_cells`` cells is cut into pieces of at most that many cells,
   each starting on the cell where the one before it ends, so that every drive stays short
   (at most about ``feedback_cells`` × 4 m × √2).
2. **Choice**: at most ``feedback_drives`` stretches, taken round-robin over the demonstrations
   in a seeded order, and in a seeded order within each demonstration.
3. **Negatives**: a drive that ends in a failure verdict (any but ``reached``; an ``error`` is a
   failure of the software, not of the terrain, and is ignored) at the point ``p`` gives the
   stretch's cells whose centres lie within ``r = feedback_radius`` of ``p``, up to the cell of
   the stretch nearest ``p``, the visitation ``U₋`` of the stretch there and ``U₊ = 0``.
4. **Persistence**: a failure is a fact about the terrain, so its negatives join the functional
   gradient of every later iteration, scaled by ``w = feedback_weight``: ``y += w · U₋`` there.
   Their regression targets are then positive (cost up) until training ends.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from learch.errors import FormatError
from learch.grid import cells_to_xy
from learch.planning.planner import visitation

FAILURE_IGNORED = ("reached", "error")
"""Verdicts that give no negative: the drive arrived, or the software failed."""


@dataclass(frozen=True)
class Stretch:
    """A short piece of a planned path to drive."""

    world_id: str
    """The training world it lies on."""
    demo: int
    """Index of its demonstration among the training demonstrations."""
    cells: np.ndarray
    """(K, 2) int64 cells, in driving order, K >= 2."""

    def key(self) -> str:
        """A text key of the stretch: its world and cells."""
        return f"{self.world_id}:" + ";".join(f"{r},{c}" for r, c in self.cells.tolist())


@dataclass(frozen=True)
class DriveOutcome:
    """How the drive of a :class:`Stretch` ended."""

    verdict: str
    """A :data:`sim.outcomes.VERDICTS` entry."""
    end_xy: tuple[float, float] | None
    """Where the robot stopped, metres; None when it has no trace (an ``error``)."""


Drive = Callable[[Sequence[Stretch]], Sequence[DriveOutcome]]
"""Drives the stretches (on their worlds, whose ids the caller knows) and returns one outcome
each, in order."""


def off_corridor_runs(plan: np.ndarray, example: np.ndarray) -> list[np.ndarray]:
    """The stretches of ``plan`` off the one-cell corridor of ``example`` (step 1 above).

    >>> example = np.array([[0, c] for c in range(6)])
    >>> plan = np.array([[0, 0], [1, 1], [2, 2], [2, 3], [1, 4], [0, 5]])
    >>> [s.tolist() for s in off_corridor_runs(plan, example)]
    [[[1, 1], [2, 2], [2, 3], [1, 4]]]
    >>> off_corridor_runs(example, example)
    []
    """
    plan = np.asarray(plan, dtype=np.int64)
    example = np.asarray(example, dtype=np.int64)
    gap = np.abs(plan[:, None, :] - example[None, :, :]).max(axis=-1).min(axis=1)
    off = gap > 1
    runs = []
    k = 0
    while k < len(plan):
        if not off[k]:
            k += 1
            continue
        end = k
        while end + 1 < len(plan) and off[end + 1]:
            end += 1
        runs.append(plan[max(k - 1, 0) : min(end + 2, len(plan))])
        k = end + 1
    return runs


def pieces(run: np.ndarray, max_cells: int) -> list[np.ndarray]:
    """``run`` cut into pieces of at most ``max_cells`` >= 2 cells, each starting where the one
    before it ends.

    >>> [p[:, 1].tolist() for p in pieces(np.array([[0, c] for c in range(7)]), 3)]
    [[0, 1, 2], [2, 3, 4], [4, 5, 6]]
    """
    step = max_cells - 1
    return [run[k : k + max_cells] for k in range(0, max(len(run) - 1, 1), step)]


def choose_stretches(
    candidates: Sequence[Sequence[Stretch]], limit: int, seed: Sequence[int], skip: set[str]
) -> list[Stretch]:
    """At most ``limit`` stretches, round-robin over ``candidates`` (one list per demonstration)
    in a seeded order, and in a seeded order within each; stretches whose key is in ``skip`` are
    left out."""
    rng = np.random.default_rng(list(seed))
    order = rng.permutation(len(candidates))
    queues = []
    for i in order:
        fresh = [s for s in candidates[i] if s.key() not in skip]
        queues.append([fresh[k] for k in rng.permutation(len(fresh))])
    chosen: list[Stretch] = []
    depth = 0
    while len(chosen) < limit and any(len(q) > depth for q in queues):
        for q in queues:
            if len(q) > depth and len(chosen) < limit:
                chosen.append(q[depth])
        depth += 1
    return chosen


def negatives_of(
    stretch: Stretch,
    outcome: DriveOutcome,
    shape: tuple[int, int],
    cell_size: float,
    origin: tuple[float, float],
    radius: float,
) -> dict[str, Any] | None:
    """The negative example of a failed drive (step 3 above) as a JSON-able record, or None.

    The record holds ``world``, ``demo``, ``verdict``, ``end_xy`` (m), ``cells`` (row, col
    pairs) and ``u`` (their visitation ``U₋``, m).
    """
    if outcome.verdict in FAILURE_IGNORED or outcome.end_xy is None:
        return None
    cells = stretch.cells
    centres = cells_to_xy(cells, cell_size, origin)
    dist = np.hypot(*(centres - np.asarray(outcome.end_xy)).T)
    nearest = int(np.argmin(dist))
    keep = np.flatnonzero((dist <= radius) & (np.arange(len(cells)) <= nearest))
    if keep.size == 0:
        keep = np.array([nearest])
    u = visitation(cells, shape, cell_size)
    picked = cells[keep]
    return {
        "world": stretch.world_id,
        "demo": stretch.demo,
        "verdict": outcome.verdict,
        "end_xy": [float(v) for v in outcome.end_xy],
        "cells": picked.tolist(),
        "u": [float(v) for v in u[picked[:, 0], picked[:, 1]]],
    }


def check_negatives(records: Any, where: str) -> list[dict[str, Any]]:
    """Negative-example records as :func:`negatives_of` makes them, checked (a checkpoint's)."""
    if not isinstance(records, list):
        raise FormatError(f"{where}: negatives must be a list, got {type(records).__name__}")
    for i, rec in enumerate(records):
        ok = (
            isinstance(rec, dict)
            and isinstance(rec.get("world"), str)
            and isinstance(rec.get("cells"), list)
            and isinstance(rec.get("u"), list)
            and len(rec["cells"]) == len(rec["u"])
            and all(
                isinstance(c, list) and len(c) == 2 and all(isinstance(v, int) for v in c)
                for c in rec["cells"]
            )
            and all(isinstance(v, int | float) and np.isfinite(v) and v >= 0 for v in rec["u"])
        )
        if not ok:
            raise FormatError(f"{where}: negative example {i} is malformed")
    return records


__all__ = [
    "FAILURE_IGNORED",
    "Drive",
    "DriveOutcome",
    "Stretch",
    "check_negatives",
    "choose_stretches",
    "negatives_of",
    "off_corridor_runs",
    "pieces",
]
