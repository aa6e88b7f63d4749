"""MuJoCo drives for LEARCH's physics feedback (docs/formulation.md §6).

:func:`physics_drive` makes the ``drive`` function that :func:`learch.learning.train.train`
calls every ``feedback_every`` iterations: it drives each chosen stretch of a planned path with
the demo's own rollout (:func:`sim.batch.drive_jobs`, the local planner on, any executor), each
on a crop of its training world around the stretch (:meth:`learch.world.world.World.crop`), so
that a short drive does not pay for the scene of a whole map. The crop reaches
:data:`CROP_PAD_M` beyond the stretch on every side, which holds the robot, its local
planner's corridor and the map margin; the ground and every rock and plant that reaches into it
are those of the map.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from concurrent.futures import Executor

import numpy as np

from learch.errors import InputError
from learch.learning.feedback import Drive, DriveOutcome, Stretch
from learch.planning.paths import cells_to_polyline
from learch.world.world import World
from sim.batch import OnRetry, drive_jobs
from sim.configs import DriveConfig

log = logging.getLogger(__name__)

CROP_PAD_M = 12.0
"""How far the scene of a feedback drive reaches beyond its stretch, metres."""


def stretch_job(
    world: World, stretch: Stretch, cell_size: float, pad: float = CROP_PAD_M
) -> tuple[World, np.ndarray]:
    """The world crop and the polyline (m) that drive ``stretch`` of ``world``."""
    xy = cells_to_polyline(stretch.cells, cell_size, world.origin)
    lo, hi = xy.min(axis=0) - pad, xy.max(axis=0) + pad
    return world.crop(lo[0], lo[1], hi[0], hi[1]), xy


def physics_drive(
    worlds: Sequence[World],
    cell_size: float,
    executor: Executor | None = None,
    config: DriveConfig | None = None,
    on_retry: OnRetry | None = None,
) -> Drive:
    """The drive function of physics feedback on the training ``worlds``.

    Parameters
    ----------
    worlds : sequence of World
        The training worlds; a stretch names its world by ``world_id``.
    cell_size : float
        The planning cell edge, metres.
    executor : concurrent.futures.Executor, optional
        Where the drives run (as :func:`sim.batch.drive_jobs`); None makes a process pool per
        feedback round.
    config : DriveConfig, optional
        The rollouts' settings (the demo's defaults).
    on_retry : callable, optional
        Called each time a drive whose worker died is run again (:data:`sim.batch.OnRetry`).

    Returns
    -------
    callable
        ``drive(stretches) -> [DriveOutcome]``, one per stretch, in order; a failed drive's
        ``end_xy`` is the robot's last position.
    """
    by_id = {w.world_id: w for w in worlds}

    def drive(stretches: Sequence[Stretch]) -> list[DriveOutcome]:
        jobs = []
        for s in stretches:
            if s.world_id not in by_id:
                raise InputError(f"stretch on world {s.world_id!r}, not among {sorted(by_id)}")
            jobs.append(stretch_job(by_id[s.world_id], s, cell_size))
        rollouts = drive_jobs(jobs, config, executor, on_retry=on_retry)
        out = []
        for r in rollouts:
            pos = r.trace.get("pos")
            end = None if pos is None or len(pos) == 0 else (float(pos[-1, 0]), float(pos[-1, 1]))
            out.append(DriveOutcome(r.verdict, end))
        return out

    return drive


__all__ = ["CROP_PAD_M", "physics_drive", "stretch_job"]
