"""Process pools whose workers die with their parent, and stop at once when a run is interrupted.

A :class:`concurrent.futures.ProcessPoolExecutor` worker outlives a parent killed by ``SIGKILL``
(or one that ends before shutting its pool down): it is reparented and waits for work forever.
The pools of :func:`worker_pool` start each worker with :func:`_die_with_parent`, which asks
Linux to send the worker ``SIGKILL`` when its parent ends (``prctl(PR_SET_PDEATHSIG)``); elsewhere
a watchdog thread in the worker ends it once its parent is gone. Linux sends the signal when the
*thread* that started the worker ends, so submit to these pools from a thread that lives as long
as the pool (the main thread, in every command).

:func:`stop_pool` is what an interrupted run does with its pool: drop the pending work and kill
the running workers, instead of waiting for every queued rollout to finish.
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import queue
import signal
import sys
import threading
import time
from collections.abc import Iterator
from concurrent.futures import Future, ProcessPoolExecutor

__all__ = ["Finished", "process_pool", "stop_pool", "worker_pool"]

_PR_SET_PDEATHSIG = 1
_WATCH_S = 0.5


def _watch(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(_WATCH_S)
    os._exit(1)


def _die_with_parent(parent: int | None) -> None:
    """Pool initializer: end this worker when its parent process ends."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the CLI's handler, inherited by fork
    if parent is None:  # started by a fork server: its parent is that server
        parent = os.getppid()
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            if libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0:
                if os.getppid() != parent:  # the parent ended before the request took effect
                    os._exit(1)
                return
        except (OSError, AttributeError):
            pass
    threading.Thread(target=_watch, args=(parent,), name="parent-watch", daemon=True).start()


def process_pool(
    max_workers: int | None = None, mp_context: multiprocessing.context.BaseContext | None = None
) -> ProcessPoolExecutor:
    """A ``ProcessPoolExecutor`` whose workers die with this process."""
    context = mp_context or multiprocessing.get_context()
    parent = os.getpid() if context.get_start_method() in ("fork", "spawn") else None
    return ProcessPoolExecutor(
        max_workers=max_workers,
        mp_context=context,
        initializer=_die_with_parent,
        initargs=(parent,),
    )


def stop_pool(pool: ProcessPoolExecutor) -> None:
    """Shut ``pool`` down now: cancel what has not started and kill the running workers."""
    terminate = getattr(pool, "terminate_workers", None)  # Python 3.14
    if terminate is not None:
        terminate()
        return
    # Before 3.14 a pool's worker processes are reachable only through its private _processes.
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        with contextlib.suppress(Exception):
            process.kill()
    for process in processes:
        with contextlib.suppress(Exception):
            process.join(timeout=5)
    # The pool's manager thread then fails the futures of the killed workers; wait for it, so
    # that every future is settled when this returns.
    manager = getattr(pool, "_executor_manager_thread", None)
    if manager is not None:
        manager.join(timeout=5)


class Finished:
    """Futures handed back as they finish: each one's done-callback puts it in a queue.

    This is ``concurrent.futures.wait(..., FIRST_COMPLETED)`` made safe for a thread that may be
    interrupted. ``wait`` takes the lock of every future it watches, one after another, and an
    interrupt (a signal handler raises wherever it lands) between two of them leaves the first
    ones held, so the executor's threads block for ever when they settle those futures, and the
    process cannot exit. ``SimpleQueue.get`` waits in C: an interrupt leaves nothing held.

    >>> from concurrent.futures import ThreadPoolExecutor
    >>> finished = Finished()
    >>> with ThreadPoolExecutor(2) as pool:
    ...     futures = {finished.watch(pool.submit(pow, 2, k)): k for k in range(3)}
    ...     sorted(finished.next().result() for _ in futures)
    [1, 2, 4]
    """

    def __init__(self) -> None:
        self._done: queue.SimpleQueue[Future] = queue.SimpleQueue()

    def watch(self, future: Future) -> Future:
        """Hand ``future`` back from :meth:`next` once it is done; returns it."""
        future.add_done_callback(self._done.put)
        return future

    def next(self) -> Future:
        """The next watched future to finish (in the order they finished), waiting for one."""
        return self._done.get()


@contextlib.contextmanager
def worker_pool(
    max_workers: int | None = None, mp_context: multiprocessing.context.BaseContext | None = None
) -> Iterator[ProcessPoolExecutor]:
    """A :func:`process_pool` for the block: shut down normally on success, stopped at once
    (:func:`stop_pool`) when the block raises or is interrupted."""
    pool = process_pool(max_workers, mp_context)
    try:
        yield pool
    except BaseException:
        stop_pool(pool)
        raise
    pool.shutdown(wait=True)
