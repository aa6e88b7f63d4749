"""Drive many paths on one world at once, on any ``concurrent.futures.Executor``.

:func:`drive_batch` checks every path before anything runs, sends each rollout to the executor
(a process pool by default; the Dask and Ray executors of :mod:`sim.executors` work the same),
and keeps the batch alive when a worker fails: a rollout whose worker raised gets the ``error``
verdict, and a rollout whose worker died is run again, up to ``retries`` times, before it gets
``error`` with the reason. On a process pool, where a dead worker breaks the pool and every
rollout pending on it, each broken rollout runs again alone in a fresh process; on a cluster
executor (one with ``lost`` and ``share`` methods) it is submitted again to the same cluster,
and each world goes to the cluster once (``share``), not with every rollout. Each worker keeps
the scene of the last world it drove, keyed by :func:`world_key`, so a batch builds each scene
once per worker.
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
import os
from collections.abc import Callable, Sequence
from concurrent.futures import BrokenExecutor, Executor

import mujoco
import numpy as np

from learch.checks import check_count
from learch.errors import InputError
from learch.world.world import World
from sim import rollout
from sim.control import check_path
from sim.rollout import DriveConfig, Rollout, check_inside, error_rollout
from sim.scene import build_scene
from sim.workers import Finished, process_pool, stop_pool, worker_pool

__all__ = ["RETRIES", "drive_batch", "drive_jobs", "world_key"]

logger = logging.getLogger(__name__)

RETRIES = 2
"""Times a rollout whose worker died is run again before it gets the ``error`` verdict."""

MAX_RETRIES = 100
"""Most retries a batch accepts."""

OnRetry = Callable[[int, str], None]
"""``on_retry(index, reason)``: called each time rollout ``index`` is run again."""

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


def _reason(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def _failure(exc: BaseException, deaths: int = 0) -> Rollout:
    lost = f" (its worker died {deaths} times)" if deaths > 1 else ""
    return error_rollout(f"worker failed: {_reason(exc)}{lost}")


def drive_batch(
    world: World,
    paths: Sequence[np.ndarray],
    config: DriveConfig | None = None,
    executor: Executor | None = None,
    seed: int = 0,
    retries: int = RETRIES,
    on_retry: OnRetry | None = None,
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
    retries : int
        Times a rollout whose worker died is run again (:data:`RETRIES`).
    on_retry : callable, optional
        ``on_retry(index, reason)``, each time rollout ``index`` is run again (to count them).

    Returns
    -------
    list of Rollout
        A rollout whose worker raised gets the ``error`` verdict and the exception as its
        message. When a worker dies, a process pool breaks with every rollout pending on it:
        each broken rollout is run again alone in a fresh process; on a cluster executor the
        rollouts of the dead worker are submitted again. A rollout whose worker died
        ``retries + 1`` times gets ``error`` with the reason. The batch itself never fails on
        a worker.

    Raises
    ------
    InputError
        If a path is malformed or leaves the map (checked before anything runs).
    """
    config = DriveConfig() if config is None else config
    return drive_jobs([(world, p) for p in paths], config, executor, seed, retries, on_retry)


def drive_jobs(
    jobs: Sequence[tuple[World, np.ndarray]],
    config: DriveConfig | None = None,
    executor: Executor | None = None,
    seed: int = 0,
    retries: int = RETRIES,
    on_retry: OnRetry | None = None,
) -> list[Rollout]:
    """Drive each ``(world, path)`` of ``jobs``, in parallel: :func:`drive_batch` over paths that
    need not share a world (for example short drives, each on its own crop of a map).

    Everything else (checks, executors, ``error`` verdicts, dead workers, retries) is as in
    :func:`drive_batch`; a worker keeps the scene of the last world it drove, so jobs on one
    world are best kept together.
    """
    config = DriveConfig() if config is None else config
    if not isinstance(config, DriveConfig):
        raise InputError(f"config must be a DriveConfig, got {type(config).__name__}")
    retries = check_count(retries, "retries", limit=MAX_RETRIES, minimum=0)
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
    share, lost = getattr(executor, "share", None), getattr(executor, "lost", None)
    handles: dict[str, object] = {}  # the latest handle of each world, held for the batch

    def task(i: int) -> tuple:
        world, key, xy = checked[i]
        if share is not None:  # the cluster's handle of the world (shared once, kept there)
            world = handles[key] = share(key, world)
        return (world, key, xy, config, seed)

    def retried(i: int, exc: BaseException) -> None:
        logger.warning("rollout %d: its worker died (%s); running it again", i, _reason(exc))
        if on_retry is not None:
            on_retry(i, _reason(exc))

    results: list[Rollout | None] = [None] * len(checked)
    broken: list[tuple[int, BaseException]] = []
    finished, done = False, Finished()
    try:
        pending = {}
        for i in range(len(checked)):
            try:
                pending[done.watch(executor.submit(_drive_task, *task(i)))] = (i, 0)
            except BrokenExecutor as exc:
                broken.append((i, exc))
        while pending:
            future = done.next()
            i, deaths = pending.pop(future)
            try:
                results[i] = future.result()
            except BrokenExecutor as exc:
                broken.append((i, exc))
            except Exception as exc:
                if lost is None or not lost(exc):
                    results[i] = _failure(exc)
                elif deaths < retries:
                    retried(i, exc)
                    pending[done.watch(executor.submit(_drive_task, *task(i)))] = (i, deaths + 1)
                else:
                    results[i] = _failure(exc, deaths + 1)
        finished = True
    finally:
        if own and finished:
            executor.shutdown(wait=True, cancel_futures=True)
        elif own:  # interrupted: do not wait for the rollouts still running
            stop_pool(executor)
    for i, exc in sorted(broken, key=lambda pair: pair[0]):
        results[i] = _failure(exc, 1)
        for deaths in range(1, retries + 1):
            retried(i, exc)
            with worker_pool(max_workers=1, mp_context=context) as alone:
                try:
                    results[i] = alone.submit(_drive_task, *checked[i], config, seed).result()
                    break
                except BrokenExecutor as again:
                    results[i] = _failure(again, deaths + 1)
                except Exception as again:
                    results[i] = _failure(again)
                    break
    return results
