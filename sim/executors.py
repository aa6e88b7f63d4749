"""Where rollouts run: the ``--executor`` spec, and the executor it names.

A spec is one of

- ``local`` (the default): a process pool on this machine (:func:`sim.workers.worker_pool`),
  of ``--workers`` processes;
- ``dask://HOST:PORT``: a running Dask scheduler (``dask scheduler`` with ``dask worker`` s);
- ``dask-local:N``: a Dask ``LocalCluster`` of N single-threaded worker processes on this
  machine, started with the run and stopped with it;
- ``ray://HOST:PORT``: a running Ray cluster, through Ray Client (its port, 10001 by default);
- ``ray-local:N``: a private Ray instance on this machine with N CPUs, started and stopped
  with the run.

Dask and Ray are the ``cluster`` extra (``pip install 'roughnav[cluster]'``), imported only
when a spec names them. Their executors, :class:`DaskExecutor` and :class:`RayExecutor`, are
``concurrent.futures.Executor`` s with two more methods that :func:`sim.batch.drive_jobs`
uses: ``share(key, obj)`` puts a large argument (a world) on the cluster once and returns a
handle that tasks take in its place (Dask's ``scatter``, Ray's ``put``: a world goes to the
workers once, not once per rollout), and ``lost(exc)`` tells whether a task failed because its
worker died (Dask's ``KilledWorker``, Ray's ``WorkerCrashedError``), which the batch retries.
Neither cluster retries a task by itself (``max_retries=0`` on Ray; on the Dask clusters this
module starts, ``distributed.scheduler.allowed-failures`` is 0), so that the batch counts
every retry.

>>> parse_executor("dask-local:2")
ExecutorSpec(kind='dask', address=None, workers=2)
>>> str(parse_executor("ray://10.0.0.5:10001"))
'ray://10.0.0.5:10001'
"""

from __future__ import annotations

import contextlib
import logging
import re
from collections import OrderedDict
from collections.abc import Iterator
from concurrent.futures import CancelledError, Executor, Future
from dataclasses import dataclass
from typing import Any

from learch.errors import InputError

__all__ = [
    "KINDS",
    "SHARED_WORLDS",
    "DaskExecutor",
    "ExecutorSpec",
    "RayExecutor",
    "open_executor",
    "parse_executor",
]

log = logging.getLogger(__name__)

KINDS = ("local", "dask", "ray")
"""The executors a spec can name."""

MAX_CLUSTER_WORKERS = 1024
"""Most workers of a local cluster (``dask-local:N``, ``ray-local:N``)."""

SHARED_WORLDS = 16
"""Worlds a cluster executor keeps on its workers between batches (the most recent ones)."""

EXTRA_HINT = "pip install 'roughnav[cluster]'"

DASK_QUIET = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "500ms",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.admin.system-monitor.gil.enabled": False,
    "distributed.worker.memory.monitor-interval": "1s",
    # Workers forked from this process, as the local pool's are: a spawned worker spent about
    # 8 % more CPU on a batch (a spawned local pool too, against a forked one).
    "distributed.worker.multiprocessing-method": "fork",
}
"""Dask settings of the local clusters that take the workers' own periodic work off the cores
the rollouts run on: no statistical profiler (it samples every thread's stack each 10 ms), the
event loop's health check each 500 ms (not 20 ms), the system and memory monitors each 2 s and
1 s (not 500 ms and 100 ms), and worker processes forked, not spawned. Each of the first four
is worth about 2-3 % of a 200 m rollout's CPU in a worker, 7-8 % together, the fork about 8 %
of a batch's (``docs/scale.md``, which gives the settings for a real cluster's workers too);
none changes a result."""

RAY_WORKER_NICENESS = 0
"""How much nicer than the raylet the workers of ``ray-local:N`` run (Ray's default is 15).
A running Ray cluster takes it from ``RAY_worker_niceness`` in the environment of
``ray start`` (see ``docs/scale.md``)."""

_SPEC = re.compile(r"^(dask|ray)(?:://(?P<host>[^:/\s]+):(?P<port>\d+)|-local:(?P<n>\d+))$")

SPEC_HELP = "local, dask://HOST:PORT, dask-local:N, ray://HOST:PORT or ray-local:N"
"""What ``--executor`` takes, in words."""


@dataclass(frozen=True)
class ExecutorSpec:
    """A parsed ``--executor`` value (see the module docstring)."""

    kind: str = "local"
    """One of :data:`KINDS`."""
    address: str | None = None
    """``HOST:PORT`` of a running cluster; None for ``local`` and the local clusters."""
    workers: int | None = None
    """Worker processes of a local cluster (``dask-local:N``, ``ray-local:N``); None otherwise."""

    @property
    def is_cluster(self) -> bool:
        """Whether the rollouts go to Dask or Ray (not this machine's process pool)."""
        return self.kind != "local"

    def __str__(self) -> str:
        if self.kind == "local":
            return "local"
        if self.address is not None:
            return f"{self.kind}://{self.address}"
        return f"{self.kind}-local:{self.workers}"


def parse_executor(text: str, name: str = "--executor") -> ExecutorSpec:
    """The :class:`ExecutorSpec` of ``text``, or an :class:`InputError` naming ``name``.

    >>> parse_executor("local")
    ExecutorSpec(kind='local', address=None, workers=None)
    >>> parse_executor("dask-local:0")
    Traceback (most recent call last):
    ...
    learch.errors.InputError: --executor dask-local:N needs N in [1, 1024], got 0
    """
    if not isinstance(text, str):
        raise InputError(f"{name} must be a string ({SPEC_HELP}), got {text!r}")
    text = text.strip()
    if text == "local":
        return ExecutorSpec()
    match = _SPEC.match(text)
    if match is None:
        raise InputError(f"{name} must be {SPEC_HELP}, got {text!r}")
    kind = match.group(1)
    if match.group("n") is not None:
        n = int(match.group("n"))
        if not 1 <= n <= MAX_CLUSTER_WORKERS:
            raise InputError(
                f"{name} {kind}-local:N needs N in [1, {MAX_CLUSTER_WORKERS}], got {n}"
            )
        return ExecutorSpec(kind, workers=n)
    port = int(match.group("port"))
    if not 1 <= port <= 65535:
        raise InputError(f"{name} {text}: the port must be in [1, 65535], got {port}")
    return ExecutorSpec(kind, address=f"{match.group('host')}:{port}")


def _require(module: str, spec: ExecutorSpec) -> Any:
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise InputError(
            f"--executor {spec} needs the cluster extra: {EXTRA_HINT} ({exc})"
        ) from None


class _Shared:
    """The most recent :data:`SHARED_WORLDS` handles put on a cluster, by key."""

    def __init__(self, put) -> None:
        self._put = put
        self._handles: OrderedDict[str, Any] = OrderedDict()
        self.puts = 0
        """How many objects were put on the cluster (each world once while it is kept)."""

    def __call__(self, key: str, obj: Any) -> Any:
        if key in self._handles:
            self._handles.move_to_end(key)
            return self._handles[key]
        handle = self._handles[key] = self._put(obj)
        self.puts += 1
        while len(self._handles) > SHARED_WORLDS:
            self._handles.popitem(last=False)  # tasks that still need it hold it on the cluster
        return handle

    def clear(self) -> None:
        """Forget every handle: the next task of each world shares it again."""
        self._handles.clear()


class DaskExecutor(Executor):
    """Tasks on a Dask cluster, through ``client`` (a ``dask.distributed.Client``).

    Each task is submitted with ``pure=False`` and no Dask retries; a shared world is scattered
    to every worker (``broadcast=True``; on the local clusters of :func:`open_executor` the
    active memory manager, which would drop the extra replicas, is off), and scattered again
    after a worker died (a restarted worker holds none, and scattered data that lived only on a
    dead worker is gone, which cancels the tasks that needed it: they are retried too).
    """

    def __init__(self, client: Any) -> None:
        from distributed import KilledWorker

        self.client = client
        self._killed = KilledWorker
        self.share = _Shared(lambda obj: client.scatter(obj, broadcast=True, hash=False))

    def submit(self, fn, /, *args, **kwargs) -> Future:
        """Run ``fn(*args, **kwargs)`` on a worker (handles of :meth:`share` resolved).

        The returned future is settled however the task ends, even when its result is lost
        with a worker before it could be gathered (``FutureCancelledError``, a
        ``CancelledError``)."""
        task = self.client.submit(fn, *args, pure=False, **kwargs)
        out: Future = Future()
        out.set_running_or_notify_cancel()
        out.dask_future = task  # the task lives as long as its future is held

        def settle(done) -> None:
            try:
                out.set_result(done.result())
            except BaseException as exc:
                out.set_exception(exc)

        task.add_done_callback(settle)
        return out

    def lost(self, exc: BaseException) -> bool:
        """Whether ``exc`` says the task's worker died: ``KilledWorker``, or a task cancelled by
        the scheduler because the world it needed was lost with a worker (nothing else here
        cancels a task). If so the shared worlds are scattered again, on their next task."""
        if not isinstance(exc, (self._killed, CancelledError)):
            return False
        self.share.clear()
        return True

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Nothing to stop here: :func:`open_executor` closes the client (and its cluster)."""


def _call(fn, *args, **kwargs):
    """A Ray task that runs ``fn(*args, **kwargs)``."""
    return fn(*args, **kwargs)


class RayExecutor(Executor):
    """Tasks on the Ray cluster this process is connected to (``ray.init`` first).

    Each task asks for one CPU and gets no Ray retries (``max_retries=0``); a shared world is
    put in the object store once (``ray.put``). A task's exception reaches the caller as itself,
    not as Ray's ``RayTaskError`` wrapper, so an ``error`` verdict reads as on any executor.
    """

    def __init__(self) -> None:
        import ray

        self._ray = ray
        self._remote = ray.remote(num_cpus=1, max_retries=0)(_call)
        self._lost = (ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError)
        self.share = _Shared(ray.put)

    def submit(self, fn, /, *args, **kwargs) -> Future:
        """Run ``fn(*args, **kwargs)`` as a Ray task (handles of :meth:`share` resolved)."""
        out: Future = Future()
        out.set_running_or_notify_cancel()
        ref = self._remote.remote(fn, *args, **kwargs)
        out.ray_ref = ref  # the task's result lives as long as its future is held

        def settle(done: Future) -> None:
            exc = done.exception()
            if exc is None:
                out.set_result(done.result())
                return
            cause = getattr(exc, "cause", None)
            out.set_exception(
                cause if isinstance(exc, self._ray.exceptions.RayTaskError) and cause else exc
            )

        ref.future().add_done_callback(settle)
        return out

    def lost(self, exc: BaseException) -> bool:
        """Whether ``exc`` says the task's worker (or node) died."""
        return isinstance(exc, self._lost)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Nothing to stop here: :func:`open_executor` disconnects from Ray."""


@contextlib.contextmanager
def open_executor(spec: ExecutorSpec | str, workers: int | None = None) -> Iterator[Executor]:
    """The executor of ``spec`` for the block, started and stopped around it.

    Parameters
    ----------
    spec : ExecutorSpec or str
        What :func:`parse_executor` takes.
    workers : int, optional
        Processes of the ``local`` pool (default: every core); a cluster spec names its own.

    Raises
    ------
    InputError
        If the spec is bad, its extra is not installed, ``workers`` is given with a cluster
        spec, or the cluster cannot be reached.
    """
    spec = parse_executor(spec) if isinstance(spec, str) else spec
    if spec.kind == "local":
        from sim.workers import worker_pool

        with worker_pool(max_workers=workers) as pool:
            yield pool
        return
    if workers is not None:
        raise InputError(
            f"--workers sizes the local process pool; --executor {spec} brings its own workers"
        )
    opener = _dask if spec.kind == "dask" else _ray
    with opener(spec) as executor:
        yield executor


@contextlib.contextmanager
def _dask(spec: ExecutorSpec) -> Iterator[DaskExecutor]:
    dask = _require("dask", spec)
    distributed = _require("distributed", spec)
    with contextlib.ExitStack() as stack:
        if spec.address is None:
            settings = {
                "distributed.scheduler.allowed-failures": 0,  # the batch retries, and counts
                "distributed.scheduler.active-memory-manager.start": False,  # keep the replicas
                # One task at a time on a worker, so that a dying worker takes no queued one.
                "distributed.scheduler.worker-saturation": 1.0,
                **DASK_QUIET,
            }
            with dask.config.set(settings):
                cluster = stack.enter_context(
                    distributed.LocalCluster(
                        n_workers=spec.workers,
                        threads_per_worker=1,
                        processes=True,
                        dashboard_address=None,
                        silence_logs=logging.ERROR,
                    )
                )
            address = cluster.scheduler_address
        else:
            address = f"tcp://{spec.address}"
        try:
            client = stack.enter_context(distributed.Client(address, timeout=30))
        except OSError as exc:
            raise InputError(f"--executor {spec}: cannot reach the scheduler ({exc})") from None
        if spec.workers is not None:  # every worker up, so that a world reaches them all
            client.wait_for_workers(spec.workers, timeout=120)
        log.info("dask: %d worker(s) at %s", len(client.scheduler_info()["workers"]), address)
        yield DaskExecutor(client)


@contextlib.contextmanager
def _ray(spec: ExecutorSpec) -> Iterator[RayExecutor]:
    ray = _require("ray", spec)
    if ray.is_initialized():
        raise InputError(f"--executor {spec}: this process is already connected to Ray")
    if spec.address is None:
        # Ray starts its workers 15 nicer than the raylet (``worker_niceness``), so that the
        # driver and any other process on the machine run first; the local pool's workers run
        # at this process's priority, and so do these.
        options = {
            "address": "local",
            "num_cpus": spec.workers,
            "_system_config": {"worker_niceness": RAY_WORKER_NICENESS},
        }
    else:
        options = {"address": f"ray://{spec.address}"}
    try:
        ray.init(
            **options,
            include_dashboard=False,
            log_to_driver=False,
            configure_logging=False,
        )
    except (ConnectionError, OSError, RuntimeError) as exc:
        raise InputError(f"--executor {spec}: cannot start or reach Ray ({exc})") from None
    try:
        yield RayExecutor()
    finally:
        ray.shutdown()
