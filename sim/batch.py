"""Drive many paths on one world at once, on any ``concurrent.futures.Executor``.

:func:`drive_batch` checks every path before anything runs, sends each rollout to the executor
(a process pool by default; Dask's or Ray's executors work the same), and keeps the batch alive
when a worker fails: a rollout whose worker raised gets the ``error`` verdict, and rollouts
broken by a dead worker process are run again, each alone in a fresh process. Each worker keeps
the scene of the last world it drove, keyed by :func:`world_key`, so a batch builds each scene
once per worker.
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
import os
from collections.abc import Sequence
from concurrent.futures import BrokenExecutor, Executor

import mujoco
import numpy as np

from learch.errors import InputError
from learch.world.world import World
from sim import rollout
from sim.control import check_path
from sim.rollout import DriveConfig, Rollout, check_inside, error_rollout
from sim.scene import build_scene
from sim.workers import process_pool, stop_pool, worker_pool

__all__ = ["drive_batch", "drive_jobs", "world_key"]

logger = logging.getLogger(__name__)

_SCENES: dict[tuple, mujoco.MjModel] = {}
"""Per-process cache of the last scene built by a batch worker, keyed by world, scene seed and
physics settings."""


def world_key(world: World) -> str:
    """A digest of everything in ``world`` that shapes its scene (hex string)."""
    h = hashlib.blake2b(digest_size=16)
    h.update(repr((world.resolution, world.origin, world.world_id)).encode())
    for f in dataclasses.fields(world):
        value = getattr(world, f.name)
        if isinstance(value, np.ndarray):
            h.update(f.name.encode())
            h.update(np.ascontiguousarray(value).tobytes())
    return h.hexdigest()


def _drive_task(world: World, key: str, path: np.ndarray, config: DriveConfig, seed: int):
    """One rollout of a batch, in a worker: reuse the worker's scene of this world if any."""
    cache = (key, config.loose_rocks, seed, config.physics)
    scene = _SCENES.get(cache)
    if scene is None:
        _SCENES.clear()
        scene = _SCENES[cache] = build_scene(
            world, loose_rocks=config.loose_rocks, seed=seed, visuals=False, physics=config.physics
        )
    return rollout.drive(world, path, config, seed, scene=scene)


def _failure(exc: BaseException) -> Rollout:
    return error_rollout(f"worker failed: {type(exc).__name__}: {exc}")


def drive_batch(
    world: World,
    paths: Sequence[np.ndarray],
    config: DriveConfig | None = None,
    executor: Executor | None = None,
    seed: int = 0,
) -> list[Rollout]:
    """Drive every path of ``paths`` on ``world``, in parallel; one :class:`Rollout` each, in order.

    Parameters
    ----------
    world : learch.world.world.World
    paths : sequence of (K, 2) float64 arrays, metres
    config : DriveConfig, optional
        Shared by every rollout.
    executor : concurrent.futures.Executor, optional
        Where the rollouts run: any executor (a process pool, Dask's ``Client.get_executor()``,
        a thread pool, ...). None runs a process pool over all cores
        (:func:`sim.workers.process_pool`: its workers die with this process), shut down on
        return, and stopped at once if the batch is interrupted.
    seed : int
        Scene seed, the same for every rollout, so that ``drive_batch(w, ps)[i]`` equals
        ``drive(w, ps[i])``.

    Returns
    -------
    list of Rollout
        A rollout whose worker raised gets the ``error`` verdict and the exception as its
        message. When a worker process dies, which breaks a process pool and every rollout
        pending on it, each broken rollout is run again alone in a fresh process; one that
        kills that process too gets ``error``. The batch itself never fails on a worker.

    Raises
    ------
    InputError
        If a path is malformed or leaves the map (checked before anything runs).
    """
    config = DriveConfig() if config is None else config
    return drive_jobs([(world, p) for p in paths], config, executor, seed)


def drive_jobs(
    jobs: Sequence[tuple[World, np.ndarray]],
    config: DriveConfig | None = None,
    executor: Executor | None = None,
    seed: int = 0,
) -> list[Rollout]:
    """Drive each ``(world, path)`` of ``jobs``, in parallel: :func:`drive_batch` over paths that
    need not share a world (for example short drives, each on its own crop of a map).

    Everything else (checks, executors, ``error`` verdicts, dead workers) is as in
    :func:`drive_batch`; a worker keeps the scene of the last world it drove, so jobs on one
    world are best kept together.
    """
    config = DriveConfig() if config is None else config
    if not isinstance(config, DriveConfig):
        raise InputError(f"config must be a DriveConfig, got {type(config).__name__}")
    checked = []
    for i, (world, p) in enumerate(jobs):
        xy = check_path(p, f"paths[{i}]")
        try:
            check_inside(world, xy, config.map_margin)
        except InputError as exc:
            raise InputError(f"paths[{i}]: {exc}") from None
        checked.append((world, world_key(world), xy))
    if not checked:
        return []
    own = executor is None
    if own:
        executor = process_pool(max_workers=min(len(checked), os.cpu_count() or 1))
    context = getattr(executor, "_mp_context", None)
    results: list[Rollout | None] = [None] * len(checked)
    broken: list[int] = []
    finished = False
    try:
        futures = []
        for world, key, xy in checked:
            try:
                futures.append(executor.submit(_drive_task, world, key, xy, config, seed))
            except BrokenExecutor:
                futures.append(None)
        for i, future in enumerate(futures):
            try:
                if future is None:
                    raise BrokenExecutor("executor broken before submission")
                results[i] = future.result()
            except BrokenExecutor:
                broken.append(i)
            except Exception as exc:
                results[i] = _failure(exc)
        finished = True
    finally:
        if own and finished:
            executor.shutdown(wait=True, cancel_futures=True)
        elif own:  # interrupted: do not wait for the rollouts still running
            stop_pool(executor)
    for i in broken:
        logger.warning("rollout %d: its worker process died; running it again alone", i)
        with worker_pool(max_workers=1, mp_context=context) as alone:
            try:
                results[i] = alone.submit(_drive_task, *checked[i], config, seed).result()
            except Exception as exc:
                results[i] = _failure(exc)
    return results
