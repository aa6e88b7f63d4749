"""Executor benchmark: the same 200 m rollouts on the local pool, on Dask and on Ray.

Usage::

    python tools/bench/executors.py [--rollouts 6] [--workers 1 2] [--repeats 2]
                                    [--out tools/bench/results/executors.json]

``--rollouts`` paths of 180-220 m, planned on the true cost of the 200 m ``mixed`` world of
seed 0 between random far-apart cells, are driven with :func:`sim.batch.drive_batch` on each
executor with the same number of workers N (each of ``--workers``): this machine's process
pool (``local``, :func:`sim.workers.worker_pool`), ``dask-local:N`` and ``ray-local:N``
(:func:`sim.executors.open_executor`). Every executor is started, warmed by one batch of N of
the paths (imports and the world's scene in each worker, as any long run pays once), timed on
the whole batch, and stopped, in turn; ``--repeats`` rounds go through all three, and the best
wall time of each counts. The overhead of an executor is its wall time over the local pool's,
minus one: the share of a 200 m rollout that going through it adds (target: under 10 %).

Where the overhead goes is measured apart, on each cluster with N workers: the time to start
it, to put the world on it (``share``: Dask's scatter, Ray's put), the round trip of an empty
task (the mean of 50), the round trip of a task that sends one 200 m rollout's result back (the
mean of 20, after the warm-up; on a cluster the rollout is shared first, so only the result
travels), and the size
of that pickled result. These two round trips, times N, are the worker time a rollout pays for
the executor, which the wall times of a shared machine are too noisy to resolve. So is the CPU
time a worker process spends on one rollout (all its threads: the executor's own, such as Dask's
profiler and heartbeats, included), measured on the first 3 paths after the batch: the
``cpu/rollout`` column, and its excess over the local pool's. Every rollout of every executor
must equal the local pool's (checked).

The machine is shared: the wall times are what the load left; compare the ratios of one run.
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import platform
import sys
import time
from pathlib import Path

# tools/bench/sim.py would shadow the sim package: drop this script's folder from sys.path.
if sys.path and Path(sys.path[0] or ".").resolve() == Path(__file__).resolve().parent:
    sys.path.pop(0)

from learch.numerics import pin_at_startup

pin_at_startup()  # the CLI's numeric kernels, set before numpy loads (learch.numerics)

import numpy as np

from learch.fileio import write_json
from learch.planning.paths import cells_to_polyline
from learch.planning.planner import plan_many
from learch.terrain.truecost import true_cost
from learch.world.generate import generate_world
from sim.batch import drive_batch, world_key
from sim.executors import open_executor
from sim.workers import worker_pool

CELL = 4.0
EXECUTORS = ("local", "dask", "ray")


def long_paths(world, n: int, seed: int) -> list[np.ndarray]:
    """``n`` paths of 180-220 m planned on ``world``'s true cost between random cells."""
    cost = true_cost(world, CELL)
    rng = np.random.default_rng(seed)
    cells = np.argwhere(np.isfinite(cost) & (cost < 2.0))
    inner = (cells.min(axis=1) >= 2) & (cells.max(axis=1) < min(cost.shape) - 2)
    cells = cells[inner]
    out: list[np.ndarray] = []
    while len(out) < n:
        a, b = (cells[rng.integers(len(cells), size=8 * n)] for _ in range(2))
        far = np.hypot(*(a - b).T) * CELL >= 140.0
        for found in plan_many(cost, a[far], b[far], CELL, on_no_path="none"):
            if found is None:
                continue
            xy = cells_to_polyline(found[0], CELL, world.origin)
            if 180.0 <= np.hypot(*np.diff(xy, axis=0).T).sum() <= 220.0:
                out.append(xy)
    return out[:n]


def _noop() -> None:
    return None


def _echo(value):
    return value


def _cpu_of_rollout(world, key, path, seed):
    """Drive ``path`` as a batch task does; return the worker process's CPU seconds for it."""
    from sim.batch import _drive_task
    from sim.configs import DriveConfig

    t0 = time.process_time()
    _drive_task(world, key, path, DriveConfig(), seed)
    return time.process_time() - t0


def _spec(kind: str, workers: int) -> str:
    return "local" if kind == "local" else f"{kind}-local:{workers}"


def _open(kind: str, workers: int):
    if kind == "local":
        return worker_pool(max_workers=workers)
    return open_executor(_spec(kind, workers))


def run_one(kind: str, workers: int, world, paths: list, reference: list | None) -> dict:
    """Start ``kind`` with ``workers`` workers, warm it, time the batch, measure the parts."""
    t0 = time.perf_counter()
    with _open(kind, workers) as executor:
        started = time.perf_counter() - t0
        parts: dict = {"start_s": started}
        if kind != "local":
            t0 = time.perf_counter()
            executor.share(world_key(world), world)
            parts["share_world_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        for future in [executor.submit(_noop) for _ in range(50)]:
            future.result()
        parts["empty_task_ms"] = (time.perf_counter() - t0) / 50 * 1000 * workers
        t0 = time.perf_counter()
        drive_batch(world, paths[:workers], executor=executor)
        parts["warm_up_s"] = time.perf_counter() - t0
        if reference is not None:  # a task that sends a 200 m rollout's result back
            # After the warm-up, as in a batch: a worker's first task that takes or returns a
            # rollout imports sim (about 1-2 s), which is no cost of the result's trip.
            share = getattr(executor, "share", None)
            sample = reference[0] if share is None else share("sample", reference[0])
            t0 = time.perf_counter()
            for future in [executor.submit(_echo, sample) for _ in range(20)]:
                future.result()
            parts["result_task_ms"] = (time.perf_counter() - t0) / 20 * 1000 * workers
        t0 = time.perf_counter()
        rollouts = drive_batch(world, paths, executor=executor)
        wall = time.perf_counter() - t0
        # The CPU a worker process spends on a rollout, all its threads: robust to the load.
        share = getattr(executor, "share", None)
        handle = world if share is None else share(world_key(world), world)
        key = world_key(world)
        futures = [executor.submit(_cpu_of_rollout, handle, key, p, 0) for p in paths[:3]]
        parts["worker_cpu_per_rollout_s"] = float(np.mean([f.result() for f in futures]))
    if reference is not None:
        for a, b in zip(reference, rollouts, strict=True):
            if a.to_json() != b.to_json() or not np.array_equal(a.trace["pos"], b.trace["pos"]):
                raise SystemExit(f"{_spec(kind, workers)}: a rollout differs from the local pool's")
    parts["result_kb"] = float(np.mean([len(pickle.dumps(r)) for r in rollouts]) / 1024)
    return {"wall_s": wall, "rollouts": rollouts, **parts}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rollouts", type=int, default=6)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--out", type=Path, default=Path(__file__).parent / "results" / "executors.json"
    )
    args = parser.parse_args(argv)
    world = generate_world(args.seed, size_m=200.0, kind="mixed")
    paths = long_paths(world, args.rollouts, args.seed + 2)
    lengths = [float(np.hypot(*np.diff(p, axis=0).T).sum()) for p in paths]
    print(f"{len(paths)} paths of {min(lengths):.0f}-{max(lengths):.0f} m", flush=True)
    table: dict = {}
    reference = None
    for n in args.workers:
        runs: dict[str, list[dict]] = {k: [] for k in EXECUTORS}
        for _ in range(args.repeats):
            for kind in EXECUTORS:
                run = run_one(kind, n, world, paths, reference)
                reference = reference or run["rollouts"]
                runs[kind].append({k: v for k, v in run.items() if k != "rollouts"})
                print(f"N={n} {_spec(kind, n):12s} {run['wall_s']:6.1f} s", flush=True)
        best = {k: min(r["wall_s"] for r in v) for k, v in runs.items()}
        cpu = {k: min(r["worker_cpu_per_rollout_s"] for r in v) for k, v in runs.items()}
        table[str(n)] = {
            kind: {
                "worker_cpu_per_rollout_s": cpu[kind],
                "cpu_overhead_vs_local": cpu[kind] / cpu["local"] - 1.0,
                "best_wall_s": best[kind],
                "rollouts_per_s": len(paths) / best[kind],
                "overhead_vs_local": best[kind] / best["local"] - 1.0,
                "runs": runs[kind],
            }
            for kind in EXECUTORS
        }
    print(f"\n{'N':>2} {'executor':12s} {'cpu/rollout':>11} {'cpu over':>9} "
          f"{'rollouts/s':>10} {'overhead':>9} "
          f"{'start s':>8} {'share s':>8} {'task ms':>8} {'result ms':>9}")  # fmt: skip
    for n, rows in table.items():
        for kind, row in rows.items():
            last = row["runs"][-1]
            share, echo = last.get("share_world_s"), last.get("result_task_ms")
            print(
                f"{n:>2} {_spec(kind, int(n)):12s} {row['worker_cpu_per_rollout_s']:11.2f} "
                f"{row['cpu_overhead_vs_local']:+9.1%} {row['rollouts_per_s']:10.3f} "
                f"{row['overhead_vs_local']:+9.1%} {last['start_s']:8.2f} "
                f"{'-' if share is None else f'{share:.3f}':>8} {last['empty_task_ms']:8.2f} "
                f"{'-' if echo is None else f'{echo:.2f}':>9}"
            )
    result = {
        "command": "python tools/bench/executors.py "
        + " ".join(argv if argv is not None else sys.argv[1:]),
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "load_average_1min": os.getloadavg()[0],
            "shared": True,
        },
        "paths_m": {"min": min(lengths), "max": max(lengths), "median": float(np.median(lengths))},
        "by_workers": table,
        "target": {"overhead_vs_local": 0.10},
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_json(args.out, json.loads(json.dumps(result)))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
