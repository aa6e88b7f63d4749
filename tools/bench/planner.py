"""Benchmark of the grid planner against ``skimage.graph.MCP_Geometric``, side by side.

Measures, on random cost grids ``1 + U[0, 1)`` (seeded), one query from corner to corner:

- median wall time of ``learch.planning.planner.plan`` (A*, the default, and Dijkstra) and of
  ``MCP_Geometric(cost).find_costs(start, end)`` plus its ``traceback`` (the same edge
  convention, so the optimal costs must agree), at 64², 256², 1024² and 2048²;
- the paper's scale: 50 × 50 per-query time of ``plan`` and of ``plan_many``;
- ``plan_many`` on 100 random queries at 50² and 512² with 1 and 2 worker threads;
- the peak resident memory that one query adds at 2048² (Linux ``VmHWM`` after resetting it), for
  the planner and for MCP_Geometric, beside the planner's workspace of 25 bytes per cell;
- the numba compile time of a first process against a second one that loads the cache.

Run: ``python tools/bench/planner.py [--quick] [--out tools/bench/results/planner.json]``.
It prints the ratios and writes JSON. Timings are medians of several runs in one process; the
planners of one grid size run in turn, so that load from other processes hits them alike.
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

import numpy as np
import skimage
from skimage.graph import MCP_Geometric

from learch.fileio import write_json
from learch.planning.planner import plan, plan_many

HERE = Path(__file__).resolve().parent
REPEATS = {64: 21, 256: 11, 1024: 7, 2048: 3}


def _median_time(fn, repeats: int) -> tuple[float, object]:
    result = fn()  # warm-up (and compile on a first run)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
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


def bench_grids(sizes, rng) -> list[dict]:
    rows = []
    for n in sizes:
        cost = 1.0 + rng.random((n, n))
        start, goal = (0, 0), (n - 1, n - 1)
        reps = REPEATS.get(n, 5)
        t, r = _interleaved(
            {
                "astar": lambda c=cost, s=start, g=goal: plan(c, s, g),
                "dijkstra": lambda c=cost, s=start, g=goal: plan(c, s, g, heuristic=False),
                "mcp": lambda c=cost, s=start, g=goal: _mcp(c, s, g),
            },
            reps,
        )
        t_astar, t_dijk, t_mcp = t["astar"], t["dijkstra"], t["mcp"]
        c_astar, c_dijk, c_mcp = r["astar"][1], r["dijkstra"][1], r["mcp"][1]
        agree = max(abs(c_astar - c_mcp), abs(c_dijk - c_mcp)) / c_mcp
        rows.append(
            {
                "size": n,
                "repeats": reps,
                "astar_ms": 1e3 * t_astar,
                "dijkstra_ms": 1e3 * t_dijk,
                "mcp_geometric_ms": 1e3 * t_mcp,
                "speedup_astar": t_mcp / t_astar,
                "speedup_dijkstra": t_mcp / t_dijk,
                "max_rel_cost_difference": agree,
            }
        )
        print(
            f"{n:5d}²  A* {1e3 * t_astar:9.2f} ms  Dijkstra {1e3 * t_dijk:9.2f} ms  "
            f"MCP_Geometric {1e3 * t_mcp:9.2f} ms  ->  {t_mcp / t_astar:4.1f}x / "
            f"{t_mcp / t_dijk:4.1f}x   (cost rel. diff {agree:.1e})"
        )
    return rows


def bench_paper_scale(rng, n_queries: int) -> dict:
    cost = 1.0 + rng.random((50, 50))
    corner, _ = _median_time(lambda: plan(cost, (0, 0), (49, 49)), 201)
    starts = rng.integers(0, 50, size=(n_queries, 2))
    goals = rng.integers(0, 50, size=(n_queries, 2))

    def loop():
        for s, g in zip(starts, goals, strict=True):
            plan(cost, s, g)

    t_loop, _ = _median_time(loop, 5)
    t_many, _ = _median_time(lambda: plan_many(cost, starts, goals, workers=1), 5)
    out = {
        "corner_to_corner_ms": 1e3 * corner,
        "random_pairs_plan_ms_per_query": 1e3 * t_loop / n_queries,
        "random_pairs_plan_many_ms_per_query": 1e3 * t_many / n_queries,
    }
    print(
        f"50 x 50: corner to corner {1e3 * corner:.3f} ms; random pairs "
        f"{out['random_pairs_plan_ms_per_query']:.3f} ms/query with plan, "
        f"{out['random_pairs_plan_many_ms_per_query']:.3f} ms/query with plan_many"
    )
    return out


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
        "workspace_mib": 25 * cost.size / 2**20,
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes only (a smoke run)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=HERE / "results" / "planner.json")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    sizes = [64, 256] if args.quick else [64, 256, 1024, 2048]
    result = {
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "skimage": skimage.__version__,
            "load_average_at_start": os.getloadavg(),
        },
        "cost_grid": "1 + U[0, 1), seeded",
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
