"""Benchmark of the feature spaces, with ``clifford`` building the same entities side by side.

Measures, in one process:

- ``compute_features`` throughput (cells/s) for each space, on the paper's 50 x 50 grid (one
  200 m ``mixed`` world at 4 m cells) and on that grid tiled to 400 x 400 (160 000 cells);
- the peer: ``clifford.g3c`` building the geometric entities (plane n + d e_inf and the two
  spheres up(c) - 1/2 r^2 e_inf) cell by cell, as a per-cell library is used; its coefficients
  must equal ours;
- the stages before the features on a 200 m world at 0.5 m: ``generate_world``,
  ``cell_stats``, ``annotate`` and ``render_aerial``.

Run from the repository root: ``python -m tools.bench.features [--quick] [--out PATH]`` (as a
module, so that ``tools/bench/cga.py`` does not shadow the ``cga`` package; the default output
is ``tools/bench/results/features.json``). It prints the ratios and writes JSON. Timings are
medians of several runs.
"""

from __future__ import annotations

import argparse
import dataclasses
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from learch.fileio import write_json
from learch.names import FEATURE_SPACES
from learch.terrain.annotate import annotate
from learch.terrain.cells import cell_stats
from learch.terrain.features import compute_features
from learch.world.aerial import render_aerial
from learch.world.generate import generate_world

HERE = Path(__file__).resolve().parent


def _median_time(fn, repeats: int) -> tuple[float, object]:
    result = fn()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result


def _tile(annotations, reps: int):
    """The annotations repeated ``reps`` x ``reps`` times (a larger grid of the same cells)."""
    changes = {}
    for f in dataclasses.fields(annotations):
        value = getattr(annotations, f.name)
        if isinstance(value, np.ndarray):
            tiling = (reps, reps) + (1,) * (value.ndim - 2)
            changes[f.name] = np.tile(value, tiling)
    return dataclasses.replace(annotations, **changes)


def bench_spaces(annotations, repeats: int) -> list[dict]:
    rows = []
    for label, ann in (("50x50", annotations), ("400x400", _tile(annotations, 8))):
        cells = ann.shape[0] * ann.shape[1]
        for space in FEATURE_SPACES:
            t, _ = _median_time(lambda a=ann, s=space: compute_features(a, s), repeats)
            rows.append({"grid": label, "space": space, "seconds": t, "cells_per_s": cells / t})
            print(f"{label:8s} {space:10s} {t * 1e3:9.3f} ms  {cells / t:12.3g} cells/s")
    return rows


def bench_clifford(annotations, ours: np.ndarray) -> dict:
    from clifford.g3c import blades, einf, up

    e1, e2, e3 = blades["e1"], blades["e2"], blades["e3"]

    def vec(x):
        return x[0] * e1 + x[1] * e2 + x[2] * e3

    def coefficients(mv):
        v = mv.value[1:6]
        return [v[0], v[1], v[2], (v[3] + v[4]) / 2, v[4] - v[3]]

    a = annotations
    rows, cols = a.shape

    def cell(r, c):
        plane = vec(a.plane_normal[r, c]) + a.plane_d[r, c] * einf
        veg = up(vec(a.veg_center[r, c])) - 0.5 * a.veg_radius[r, c] ** 2 * einf
        rub = up(vec(a.rubble_center[r, c])) - 0.5 * a.rubble_radius[r, c] ** 2 * einf
        return coefficients(plane)[:4] + coefficients(veg) + coefficients(rub)

    cell(0, 0)  # warm-up: clifford compiles its kernels on first use
    t0 = time.perf_counter()
    out = np.zeros((rows, cols, 14))
    for r in range(rows):
        for c in range(cols):
            out[r, c] = cell(r, c)
    elapsed = time.perf_counter() - t0
    max_diff = float(np.abs(out - ours).max())
    print(
        f"clifford per cell: {elapsed * 1e3:.1f} ms, {rows * cols} cells, max |diff| {max_diff:.2e}"
    )
    return {"seconds": elapsed, "cells_per_s": rows * cols / elapsed, "max_abs_diff": max_diff}


def bench_pipeline(seed: int, repeats: int) -> dict:
    out = {}
    t, world = _median_time(lambda: generate_world(seed, kind="mixed"), repeats)
    out["generate_world_200m"] = t
    out["cell_stats_200m_4m"] = _median_time(lambda: cell_stats(world), repeats)[0]
    out["annotate_200m_4m"] = _median_time(lambda: annotate(world), repeats)[0]
    out["render_aerial_200m"] = _median_time(lambda: render_aerial(world), repeats)[0]
    for k, v in out.items():
        print(f"{k:24s} {v * 1e3:8.1f} ms")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    parser.add_argument("--out", default=str(HERE / "results" / "features.json"))
    args = parser.parse_args()
    repeats = 3 if args.quick else 9

    world = generate_world(0, kind="mixed")
    annotations = annotate(world)
    spaces = bench_spaces(annotations, repeats)
    ours_time, ours = _median_time(lambda: compute_features(annotations, "geometric"), repeats)
    peer = bench_clifford(annotations, ours)
    ratio = peer["seconds"] / ours_time
    print(f"geometric features: {ratio:.0f}x faster than clifford cell by cell (50x50)")
    pipeline = bench_pipeline(0, max(3, repeats // 3))
    result = {
        "machine": {"python": platform.python_version(), "processor": platform.machine()},
        "command": "python -m tools.bench.features" + (" --quick" if args.quick else ""),
        "spaces": spaces,
        "clifford_per_cell": peer,
        "geometric_speedup_vs_clifford": ratio,
        "pipeline_seconds": pipeline,
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    write_json(args.out, result)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
