"""``sim.workers``: pool workers die with their parent, and an interrupted pool stops at once."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

from sim.workers import stop_pool, worker_pool

PARENT = """
import time
from sim.workers import worker_pool

with worker_pool(max_workers=2) as pool:
    futures = [pool.submit(time.sleep, 600) for _ in range(2)]
    time.sleep(0.5)
    print(" ".join(str(p) for p in pool._processes), flush=True)
    time.sleep(600)
"""


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as handle:
            state = handle.read().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state not in ("Z", "X")


def _gone_within(pids, seconds: float) -> set[int]:
    deadline = time.monotonic() + seconds
    while True:
        left = {p for p in pids if _alive(p)}
        if not left or time.monotonic() > deadline:
            return left
        time.sleep(0.05)


def test_workers_die_when_their_parent_is_killed():
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    parent = subprocess.Popen(
        [sys.executable, "-c", PARENT], stdout=subprocess.PIPE, text=True, env=env
    )
    try:
        workers = {int(p) for p in parent.stdout.readline().split()}
        assert len(workers) == 2 and all(_alive(p) for p in workers)
        parent.send_signal(signal.SIGKILL)
        parent.wait(timeout=30)
        left = _gone_within(workers, 5.0)
        assert not left, f"workers outlived their parent: {sorted(left)}"
    finally:
        for pid in workers if "workers" in locals() else ():
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
        if parent.poll() is None:
            parent.kill()
            parent.wait()


def test_an_interrupted_pool_does_not_wait_for_its_running_work():
    started = time.monotonic()
    try:
        with worker_pool(max_workers=2) as pool:
            futures = [pool.submit(time.sleep, 600) for _ in range(4)]
            time.sleep(0.5)
            workers = set(pool._processes)
            raise KeyboardInterrupt
    except KeyboardInterrupt:
        pass
    assert time.monotonic() - started < 30
    assert not _gone_within(workers, 5.0)
    assert all(f.cancelled() or f.done() for f in futures)


def test_stop_pool_on_an_idle_pool_and_a_normal_exit():
    with worker_pool(max_workers=1) as pool:
        assert pool.submit(os.getpid).result() != os.getpid()
    with worker_pool(max_workers=1) as pool:
        pass
    stop_pool(pool)  # stopping a pool that is already shut down is harmless
