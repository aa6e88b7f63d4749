"""``--executor`` specs, and rollouts on real local Dask and Ray clusters of two workers each.

The cluster tests need the ``cluster`` extra (``pip install 'roughnav[cluster]'``) and skip,
saying so, without it. Each cluster is started once for the module. A worker is killed by the
task it runs (``SIGKILL`` to its own process), which is what a worker dying mid-batch looks like
to the batch.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from concurrent.futures import Executor

import numpy as np
import pytest

from learch.errors import InputError
from learch.world.world import World
from sim.batch import drive_batch
from sim.executors import ExecutorSpec, open_executor, parse_executor

N = 60  # 30 m at 0.5 m
FLAT = World(np.zeros((N, N)), world_id="flat")
PATHS = [np.array([[3.0, y], [12.0, y + 1.0]]) for y in (5.0, 10.0, 15.0, 20.0, 25.0)]
DOOMED = 10.0
"""The start ``y`` of the path whose task kills its worker every time."""

CLUSTER = "needs the cluster extra: pip install 'roughnav[cluster]'"
HAVE_DASK = importlib.util.find_spec("distributed") is not None
HAVE_RAY = importlib.util.find_spec("ray") is not None


@pytest.mark.parametrize(
    ("text", "spec"),
    [
        ("local", ExecutorSpec()),
        ("dask-local:2", ExecutorSpec("dask", workers=2)),
        ("ray-local:16", ExecutorSpec("ray", workers=16)),
        ("dask://scheduler:8786", ExecutorSpec("dask", address="scheduler:8786")),
        ("ray://10.0.0.5:10001", ExecutorSpec("ray", address="10.0.0.5:10001")),
    ],
)
def test_specs_parse_and_print_back(text, spec):
    assert parse_executor(text) == spec
    assert str(spec) == text
    assert spec.is_cluster == (text != "local")


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("", "must be local, dask://HOST:PORT"),
        ("dask", "must be local"),
        ("spark://h:1", "must be local"),
        ("dask-local:0", "N in [1, 1024], got 0"),
        ("ray-local:2000", "N in [1, 1024], got 2000"),
        ("dask-local:two", "must be local"),
        ("dask://host", "must be local"),
        ("ray://host:0", "port must be in [1, 65535], got 0"),
        ("ray://host:70000", "port must be in [1, 65535], got 70000"),
        ("local:2", "must be local"),
    ],
)
def test_bad_specs_are_one_line_errors(text, words):
    with pytest.raises(InputError, match=r"^--executor ") as info:
        parse_executor(text)
    assert words in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("spec", "module"), [("dask-local:2", "distributed"), ("ray-local:2", "ray")]
)
def test_a_missing_extra_names_it(monkeypatch, spec, module):
    monkeypatch.setitem(sys.modules, module, None)  # import fails as if not installed
    needs = r"needs the cluster extra: pip install 'roughnav\[cluster\]'"
    with pytest.raises(InputError, match=needs), open_executor(spec):
        pass


def test_workers_go_with_the_local_pool_only():
    with (
        pytest.raises(InputError, match="--workers sizes the local process pool"),
        open_executor("dask-local:2", workers=2),
    ):
        pass


# --- on real clusters ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def reference():
    """The rollouts on the default local process pool."""
    return drive_batch(FLAT, PATHS)


@pytest.fixture(scope="module")
def dask_executor():
    if not HAVE_DASK:
        pytest.skip(f"Dask is not installed: {CLUSTER}")
    with open_executor("dask-local:2") as executor:
        yield executor


@pytest.fixture(scope="module")
def ray_executor():
    if not HAVE_RAY:
        pytest.skip(f"Ray is not installed: {CLUSTER}")
    with open_executor("ray-local:2") as executor:
        yield executor


@pytest.fixture(params=["dask", "ray"])
def cluster(request):
    return request.getfixturevalue(f"{request.param}_executor")


class Sabotaged(Executor):
    """``inner``, with each task's function passed through ``wrap`` first (test-only faults)."""

    def __init__(self, inner, wrap) -> None:
        self.inner, self.wrap = inner, wrap
        self.share, self.lost = inner.share, inner.lost

    def submit(self, fn, /, *args, **kwargs):
        return self.inner.submit(self.wrap(fn), *args, **kwargs)


def _kills_its_worker_once(marker: str):
    """A task wrapper whose first call, anywhere on the cluster, kills its worker process."""

    def wrap(fn):
        def task(*args):
            import os as _os
            import signal as _signal

            try:
                _os.close(_os.open(marker, _os.O_CREAT | _os.O_EXCL))
            except FileExistsError:
                return fn(*args)
            _os.kill(_os.getpid(), _signal.SIGKILL)

        return task

    return wrap


def _kills_its_worker_on(y: float):
    """A task wrapper that kills its worker process whenever its path starts at ``y``."""

    def wrap(fn):
        def task(*args):
            import os as _os
            import signal as _signal

            if args[2][0, 1] == y:
                _os.kill(_os.getpid(), _signal.SIGKILL)
            return fn(*args)

        return task

    return wrap


def _raises_on(y: float):
    def wrap(fn):
        def task(*args):
            if args[2][0, 1] == y:
                raise RuntimeError("simulated rollout failure")
            return fn(*args)

        return task

    return wrap


def _same(a, b) -> None:
    assert a.to_json() == b.to_json()
    for key in a.trace:
        np.testing.assert_array_equal(a.trace[key], b.trace[key])


def test_a_cluster_gives_the_local_pool_s_rollouts(cluster, reference):
    puts = cluster.share.puts
    first = drive_batch(FLAT, PATHS, executor=cluster)
    again = drive_batch(FLAT, PATHS, executor=cluster)
    for a, b, c in zip(reference, first, again, strict=True):
        _same(a, b)
        _same(a, c)
    assert cluster.share.puts - puts <= 1, "the world goes to the cluster once, not per rollout"


def test_local_cluster_workers_run_at_the_driver_s_priority_and_quietly(cluster):
    from sim.executors import DASK_QUIET, DaskExecutor

    def settings():
        import os as _os

        import dask as _dask

        return _os.nice(0), {key: _dask.config.get(key, None) for key in DASK_QUIET}

    nice, config = cluster.submit(settings).result()
    assert nice == os.nice(0), "Ray's default would start its workers 15 nicer"
    if isinstance(cluster, DaskExecutor):
        assert config == DASK_QUIET


def test_killing_a_worker_mid_batch_loses_no_rollout(cluster, reference, tmp_path):
    retried: list = []
    sabotaged = Sabotaged(cluster, _kills_its_worker_once(str(tmp_path / "killed")))
    results = drive_batch(
        FLAT, PATHS, executor=sabotaged, on_retry=lambda i, why: retried.append((i, why))
    )
    assert (tmp_path / "killed").exists(), "a worker was killed"
    for a, b in zip(reference, results, strict=True):
        _same(a, b)
    assert 1 <= len(retried) <= len(PATHS)


def test_a_rollout_that_always_kills_its_worker_ends_as_error(cluster, reference):
    retried: list = []
    doomed = [p[0, 1] for p in PATHS].index(DOOMED)
    results = drive_batch(
        FLAT,
        [PATHS[doomed]],
        executor=Sabotaged(cluster, _kills_its_worker_on(DOOMED)),
        retries=1,
        on_retry=lambda i, why: retried.append(i),
    )
    assert results[0].verdict == "error"
    assert results[0].message.startswith("worker failed: ")
    assert results[0].message.endswith("(its worker died 2 times)")
    assert retried == [0]
    for a, b in zip(reference, drive_batch(FLAT, PATHS, executor=cluster), strict=True):
        _same(a, b)  # the cluster has recovered


def test_a_raising_rollout_reads_as_on_the_local_pool(cluster, reference):
    results = drive_batch(FLAT, PATHS, executor=Sabotaged(cluster, _raises_on(DOOMED)))
    doomed = [p[0, 1] for p in PATHS].index(DOOMED)
    assert results[doomed].verdict == "error"
    assert results[doomed].message == "worker failed: RuntimeError: simulated rollout failure"
    for i, (a, b) in enumerate(zip(reference, results, strict=True)):
        if i != doomed:
            _same(a, b)


def test_the_dead_local_worker_is_counted_too(monkeypatch):
    # A process pool breaks when a worker dies; every broken rollout reruns alone and is counted.
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    import sim.rollout

    real = sim.rollout.drive

    def dies_on_doomed(world, path, config=None, seed=0, scene=None):
        if path[0, 1] == DOOMED:
            os._exit(3)
        return real(world, path, config, seed, scene=scene)

    monkeypatch.setattr(sim.rollout, "drive", dies_on_doomed)
    retried: list = []
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("fork")) as pool:
        results = drive_batch(
            FLAT, PATHS[:3], executor=pool, retries=1, on_retry=lambda i, _: retried.append(i)
        )
    assert [r.verdict for r in results] == ["reached", "error", "reached"]
    assert "BrokenProcessPool" in results[1].message and "died 2 times" in results[1].message
    assert retried.count(1) == 1


def test_physics_feedback_drives_on_a_cluster_as_on_the_local_pool(cluster):
    from learch.learning.feedback import Stretch
    from learch.world.generate import generate_world
    from sim.feedback import physics_drive

    world = generate_world(3, size_m=80.0, kind="mixed")
    stretches = [
        Stretch(world.world_id, 0, np.array([[4, 3], [4, 4], [4, 5]])),
        Stretch(world.world_id, 1, np.array([[9, 9], [10, 10]])),
    ]
    retried: list = []
    drive = physics_drive([world], 4.0, cluster, on_retry=lambda i, why: retried.append(i))
    assert drive(stretches) == physics_drive([world], 4.0)(stretches)
    assert retried == []
