"""Benchmark of the grid planner against ``skimage.graph.MCP_Geometric`` and ``pyastar2d``.

Measures one query from corner to corner on three seeded cost fields:

- ``narrow``: ``1 + U[0, 1)``; ``wide``: ``U[1, 10)``, where the octile heuristic prunes
  little; ``learned``: a learned cost map, ``tools/bench/data/learned_cost_128.npy``
  (128 x 128 float32, a LEARCH hybrid model on a generated world, see below), upsampled
  bilinearly with ``cv2.resize``;
- median wall time of ``learch.planning.planner.plan`` (A*, the default, and Dijkstra), of
  ``MCP_Geometric(cost).find_costs(start, end)`` plus its ``traceback`` (the same edge
  convention, so the optimal costs must agree), and, where installed, of
  ``pyastar2d.astar_path(weights, start, goal, allow_diagonal=True)``, at 64² to 2048²;
- the paper's scale: 50 × 50 per-query time of ``plan`` and of ``plan_many`` on each field,
  and of ``plan_many(..., landmarks=4)`` (A* with landmarks, their set-up included);
- ``plan_many`` on 100 random queries at 50² and 512² with 1 and 2 worker threads;
- the peak resident memory that one query adds at 2048² (Linux ``VmHWM`` after resetting it), for
  the planner and for MCP_Geometric, beside the planner's workspace of 33 bytes per cell;
- the numba compile time of a first process against a second one that loads the cache.

``pyastar2d`` (optional, in the ``bench`` extra: ``pip install 'roughnav[bench]'``) solves another
problem: a step costs the weight of the cell it enters, diagonal steps cost the same as straight
ones, weights are float32 and must be >= 1. It gets ``cost / min(cost)`` (the same argmin
under its own convention as ``cost``), and the benchmark reports the cost of its path under
this planner's convention beside the optimum. Without it, its columns are skipped with a
printed reason.

The learned map: ``roughnav world generate --seed 7 --size 256 --kind mixed``, ``roughnav demos
generate --n 60 --seed 1 --cell-size 2``, ``roughnav train --cell-size 2 --features hybrid --rule
exponentiated --iterations 15``, then ``CostModel.world_cost`` of that world as float32.

Run: ``python tools/bench/planner.py [--quick] [--out tools/bench/results/planner.json]``.
It prints the ratios and writes JSON. Timings are medians of several runs in one process; the
planners of one grid run in turn, so that load from other processes hits them alike.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import skimage
from skimage.graph import MCP_Geometric

from learch.fileio import write_json
from learch.planning.planner import path_cost, plan, plan_many

try:
    import pyastar2d
except ImportError:  # an optional peer
    pyastar2d = None

HERE = Path(__file__).resolve().parent
LEARNED = HERE / "data" / "learned_cost_128.npy"
REPEATS = {50: 201, 64: 21, 256: 11, 1024: 7, 2048: 3}
FIELDS = {
    "narrow": "1 + U[0, 1)",
    "wide": "U[1, 10)",
    "learned": "learned_cost_128.npy, bilinear upsampling",
}
SIZES = {
    "narrow": [64, 256, 1024, 2048],
    "wide": [64, 256, 1024, 2048],
    "learned": [256, 1024, 2048],
}
QUICK_SIZES = {"narrow": [64, 256], "wide": [64, 256], "learned": [256]}


def cost_field(kind: str, n: int, rng: np.random.Generator) -> np.ndarray:
    """An ``(n, n)`` float64 cost field of one of :data:`FIELDS`."""
    if kind == "narrow":
        return 1.0 + rng.random((n, n))
    if kind == "wide":
        return 1.0 + 9.0 * rng.random((n, n))
    learned = np.load(LEARNED).astype(np.float64)
    area = n < learned.shape[0]  # shrink by averaging, grow bilinearly
    mode = cv2.INTER_AREA if area else cv2.INTER_LINEAR
    return cv2.resize(learned, (n, n), interpolation=mode)


def _median_time(fn, repeats: int, clock=time.perf_counter) -> tuple[float, object]:
    result = fn()  # warm-up (and compile on a first run)
    times = []
    for _ in range(repeats):
        t0 = clock()
        result = fn()
        times.append(clock() - t0)
    return statistics.median(times), result


def _interleaved(fns: dict, repeats: int) -> tuple[dict, dict]:
    """Median times of several callables run in turn, so load on the machine hits all alike."""
    results = {name: fn() for name, fn in fns.items()}  # warm-up
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            results[name] = fn()
            times[name].append(time.perf_counter() - t0)
    return {name: statistics.median(t) for name, t in times.items()}, results


def _mcp(cost, start, goal):
    mcp = MCP_Geometric(cost)
    cum, _ = mcp.find_costs([start], [goal])
    return mcp.traceback(goal), float(cum[goal])


def _pyastar(cost, start, goal):
    weights = (cost / cost.min()).astype(np.float32)
    return pyastar2d.astar_path(weights, start, goal, allow_diagonal=True)


def bench_grids(sizes: dict, rng) -> list[dict]:
    if pyastar2d is None:
        print("pyastar2d: skipped, not installed (the bench extra: pip install 'roughnav[bench]')")
    rows = []
    for kind, kind_sizes in sizes.items():
        for n in kind_sizes:
            rows.append(_bench_grid(kind, n, rng))
    return rows


def _bench_grid(kind: str, n: int, rng) -> dict:
    cost = cost_field(kind, n, rng)
    start, goal = (0, 0), (n - 1, n - 1)
    reps = REPEATS.get(n, 5)
    fns = {
        "astar": lambda: plan(cost, start, goal),
        "dijkstra": lambda: plan(cost, start, goal, heuristic=False),
        "mcp": lambda: _mcp(cost, start, goal),
    }
    if pyastar2d is not None:
        fns["pyastar2d"] = lambda: _pyastar(cost, start, goal)
    t, r = _interleaved(fns, reps)
    c_astar, c_dijk, c_mcp = r["astar"][1], r["dijkstra"][1], r["mcp"][1]
    agree = max(abs(c_astar - c_mcp), abs(c_dijk - c_mcp)) / c_mcp
    row = {
        "field": kind,
        "size": n,
        "repeats": reps,
        "astar_ms": 1e3 * t["astar"],
        "dijkstra_ms": 1e3 * t["dijkstra"],
        "mcp_geometric_ms": 1e3 * t["mcp"],
        "speedup_astar": t["mcp"] / t["astar"],
        "speedup_dijkstra": t["mcp"] / t["dijkstra"],
        "max_rel_cost_difference": agree,
        "cost_range": [float(cost.min()), float(cost.max())],
    }
    line = (
        f"{kind:8s} {n:5d}²  A* {1e3 * t['astar']:9.2f} ms  Dijkstra {1e3 * t['dijkstra']:9.2f} ms"
        f"  MCP_Geometric {1e3 * t['mcp']:9.2f} ms  ->  {row['speedup_astar']:4.1f}x / "
        f"{row['speedup_dijkstra']:4.1f}x  (cost rel. diff {agree:.1e})"
    )
    if pyastar2d is not None:
        # Its path, scored under this planner's convention, against the optimum.
        ratio = path_cost(cost, r["pyastar2d"]) / c_astar
        row.update(
            pyastar2d_ms=1e3 * t["pyastar2d"],
            astar_vs_pyastar2d=t["pyastar2d"] / t["astar"],
            pyastar2d_path_cost_over_optimum=ratio,
        )
        line += (
            f"  pyastar2d {1e3 * t['pyastar2d']:9.2f} ms ({row['astar_vs_pyastar2d']:4.2f}x, "
            f"path {ratio:.4f} x optimum)"
        )
    print(line)
    return row


def bench_paper_scale(rng, n_queries: int) -> list[dict]:
    rows = []
    for kind in FIELDS:
        cost = cost_field(kind, 50, rng)
        corner, _ = _median_time(lambda c=cost: plan(c, (0, 0), (49, 49)), REPEATS[50])
        starts = rng.integers(0, 50, size=(n_queries, 2))
        goals = rng.integers(0, 50, size=(n_queries, 2))

        def loop(c=cost, starts=starts, goals=goals):
            for s, g in zip(starts, goals, strict=True):
                plan(c, s, g)

        t_loop, _ = _median_time(loop, 11)
        t_many, _ = _median_time(
            lambda c=cost, s=starts, g=goals: plan_many(c, s, g, workers=1), 11
        )
        # LEARCH's many queries on one map: landmarks (ALT), their set-up included.
        t_alt, alt = _median_time(
            lambda c=cost, s=starts, g=goals: plan_many(c, s, g, workers=1, landmarks=4), 11
        )
        base = plan_many(cost, starts, goals, workers=1)
        alt_diff = max(abs(a[1] - b[1]) / b[1] for a, b in zip(alt, base, strict=True) if b[1])
        # CPU time of this process as well: on a shared machine, wall time includes waits.
        cpu_corner, _ = _median_time(
            lambda c=cost: plan(c, (0, 0), (49, 49)), REPEATS[50], time.process_time
        )
        cpu_loop, _ = _median_time(loop, 11, time.process_time)
        cpu_alt, _ = _median_time(
            lambda c=cost, s=starts, g=goals: plan_many(c, s, g, workers=1, landmarks=4),
            11,
            time.process_time,
        )
        out = {
            "field": kind,
            "corner_to_corner_ms": 1e3 * corner,
            "random_pairs_plan_ms_per_query": 1e3 * t_loop / n_queries,
            "random_pairs_plan_many_ms_per_query": 1e3 * t_many / n_queries,
            "cpu_corner_to_corner_ms": 1e3 * cpu_corner,
            "cpu_random_pairs_plan_ms_per_query": 1e3 * cpu_loop / n_queries,
            "random_pairs_plan_many_landmarks_4_ms_per_query": 1e3 * t_alt / n_queries,
            "cpu_random_pairs_plan_many_landmarks_4_ms_per_query": 1e3 * cpu_alt / n_queries,
            "landmarks_max_rel_cost_difference": alt_diff,
        }
        print(
            f"50 x 50 {kind}: corner to corner {1e3 * corner:.3f} ms; random pairs "
            f"{out['random_pairs_plan_ms_per_query']:.3f} ms/query with plan, "
            f"{out['random_pairs_plan_many_ms_per_query']:.3f} ms/query with plan_many; "
            f"CPU time {1e3 * cpu_corner:.3f} ms corner to corner, "
            f"{out['cpu_random_pairs_plan_ms_per_query']:.3f} ms/query random pairs; "
            f"plan_many with 4 landmarks {1e3 * t_alt / n_queries:.3f} ms/query "
            f"({1e3 * cpu_alt / n_queries:.3f} ms CPU; cost rel. diff {alt_diff:.1e})"
        )
        rows.append(out)
    return rows


def bench_workers(rng, sizes, n_queries: int) -> list[dict]:
    rows = []
    for n in sizes:
        cost = 1.0 + rng.random((n, n))
        starts = rng.integers(0, n, size=(n_queries, 2))
        goals = rng.integers(0, n, size=(n_queries, 2))
        reps = 7 if n <= 64 else 3
        t1, r1 = _median_time(lambda c=cost, s=starts, g=goals: plan_many(c, s, g, workers=1), reps)
        t2, r2 = _median_time(lambda c=cost, s=starts, g=goals: plan_many(c, s, g, workers=2), reps)
        same = all(a[1] == b[1] for a, b in zip(r1, r2, strict=True))
        rows.append(
            {
                "size": n,
                "queries": n_queries,
                "workers_1_ms": 1e3 * t1,
                "workers_2_ms": 1e3 * t2,
                "speedup": t1 / t2,
                "identical_results": same,
            }
        )
        print(
            f"plan_many {n_queries} queries at {n}²: 1 worker {1e3 * t1:.1f} ms, "
            f"2 workers {1e3 * t2:.1f} ms -> {t1 / t2:.2f}x (identical: {same})"
        )
    return rows


def _rss_kib(field: str) -> int:
    with open("/proc/self/status") as handle:
        for line in handle:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    raise RuntimeError(f"{field} not in /proc/self/status")


def _peak_added_mib(fn) -> float | None:
    """Peak resident memory (MiB) that ``fn`` adds above the current resident size."""
    try:
        with open("/proc/self/clear_refs", "w") as handle:
            handle.write("5")  # reset VmHWM to the current RSS
    except OSError:
        return None
    before = _rss_kib("VmRSS")
    fn()
    return (_rss_kib("VmHWM") - before) / 1024.0


def bench_memory(rng, n: int) -> dict:
    cost = 1.0 + rng.random((n, n))
    plan(cost, (0, 0), (1, 1))  # compiled and loaded before measuring
    out = {
        "size": n,
        "grid_mib": cost.nbytes / 2**20,
        "workspace_mib": 33 * (n + 2) ** 2 / 2**20,
        "planner_peak_added_mib": _peak_added_mib(lambda: plan(cost, (0, 0), (n - 1, n - 1))),
        "mcp_geometric_peak_added_mib": _peak_added_mib(lambda: _mcp(cost, (0, 0), (n - 1, n - 1))),
    }
    print(
        f"memory at {n}²: grid {out['grid_mib']:.0f} MiB; planner adds "
        f"{out['planner_peak_added_mib']:.0f} MiB peak (workspace {out['workspace_mib']:.0f} "
        f"MiB), MCP_Geometric adds {out['mcp_geometric_peak_added_mib']:.0f} MiB"
    )
    return out


_FIRST_CALL = (
    "import time; t = time.perf_counter(); import numpy as np; "
    "from learch.planning.planner import plan; "
    "plan(np.ones((8, 8)), (0, 0), (7, 7)); print(time.perf_counter() - t)"
)


def bench_compile() -> dict:
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        times = []
        for _ in range(2):
            done = subprocess.run(
                [sys.executable, "-c", _FIRST_CALL], env=env, capture_output=True, text=True
            )
            times.append(float(done.stdout.strip().splitlines()[-1]))
    out = {"first_process_s": times[0], "cached_process_s": times[1]}
    print(
        f"import + first plan: {times[0]:.2f} s with a cold numba cache, "
        f"{times[1]:.2f} s in a second process (cache hit)"
    )
    return out


def _version(dist: str) -> str:
    from importlib.metadata import version

    return version(dist)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes only (a smoke run)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=HERE / "results" / "planner.json")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    sizes = QUICK_SIZES if args.quick else SIZES
    result = {
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "skimage": skimage.__version__,
            "pyastar2d": None if pyastar2d is None else _version("pyastar2d"),
            "load_average_at_start": os.getloadavg(),
        },
        "cost_fields": FIELDS,
        "grids": bench_grids(sizes, rng),
        "paper_scale_50": bench_paper_scale(rng, 100),
        "plan_many": bench_workers(rng, [50, 128] if args.quick else [50, 512], 100),
        "memory": bench_memory(rng, 256 if args.quick else 2048),
        "compile": bench_compile(),
    }
    result["machine"]["load_average_at_end"] = os.getloadavg()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_json(args.out, result)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
