"""Benchmark of ``learch.world.realize`` on a large bare world, with a per-cell loop beside it.

Measures, in one process:

- ``realize`` of seeded codes (rubble patches on about a quarter of the cells, vegetation
  everywhere, plants on half the vegetated cells) on a bare world of ``--samples`` x
  ``--samples`` samples at 0.5 m (default 4000: 2 km square, 500 x 500 cells of 4 m); the target
  is under 30 s;
- the check: ``annotate`` of the realised world, whose rubble must equal the codes and whose
  vegetation must lie within 0.05 of them (the benchmark fails otherwise);
- the peer: the same placement written as a naive loop over the cells (draw a cell's rocks,
  rasterise them on its own k x k samples, top up, then its plant and grass), the way a
  per-cell script would do it, timed on ``--peer-cells`` cells and extrapolated per cell.

Run from the repository root: ``python -m tools.bench.realize [--quick] [--out PATH]`` (default
output ``tools/bench/results/realize.json``). It prints the times and the ratio and writes JSON.
BLAS threads are pinned to 1; numpy here runs on one core.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import platform
import time
from pathlib import Path

import numpy as np

from learch.fileio import write_json
from learch.terrain.annotate import RUBBLE_MIN_COVER, RUBBLE_MIN_HEIGHT, annotate
from learch.terrain.annotation_io import CellCodes
from learch.world.realize import RealizeConfig, realize
from learch.world.world import World

HERE = Path(__file__).resolve().parent
CELL = 4.0
RES = 0.5


def bare_world(samples: int, seed: int = 0) -> World:
    """A bare world of ``samples`` x ``samples`` at 0.5 m: smooth hills, no rocks or plants."""
    rng = np.random.default_rng(seed)
    x = (np.arange(samples) + 0.5) * RES
    phase = rng.uniform(0, 2 * np.pi, 4)
    z = 6.0 * np.sin(x[None, :] / 37.0 + phase[0]) * np.cos(x[:, None] / 53.0 + phase[1])
    z += 2.0 * np.sin(x[None, :] / 11.0 + phase[2]) + 1.5 * np.cos(x[:, None] / 7.0 + phase[3])
    return World(elevation=z, resolution=RES, world_id=f"bench-{samples}")


def bench_codes(shape: tuple[int, int], seed: int = 1) -> CellCodes:
    """Seeded codes: rubble in 8 x 8-cell patches, graded vegetation, plants on half of it."""
    rng = np.random.default_rng(seed)
    rows, cols = shape
    patch = rng.random(((rows + 7) // 8, (cols + 7) // 8)) < 0.25
    rubble = np.kron(patch, np.ones((8, 8)))[:rows, :cols]
    vegetation = np.round(rng.random(shape), 2)
    plants = np.where(rng.random(shape) < 0.5, rng.uniform(0.5, 6.0, shape), np.nan)
    return CellCodes(vegetation, rubble, plant_height=plants)


def _disc(offsets: np.ndarray, centre: np.ndarray, radius: float) -> np.ndarray:
    """The cell's samples a disc claims: within ``radius``, and the one nearest its centre."""
    d = np.hypot(offsets[..., 0] - centre[0], offsets[..., 1] - centre[1])
    claimed = d < radius
    claimed.flat[np.argmin(d)] = True
    return claimed


def naive_realize(codes: CellCodes, k: int, cells: int, seed: int = 0) -> float:
    """The per-cell loop on the first ``cells`` cells; returns its seconds per cell."""
    cfg = RealizeConfig()
    rng = np.random.default_rng(seed)
    offsets = np.stack(np.meshgrid((np.arange(k) + 0.5) * RES, (np.arange(k) + 0.5) * RES), -1)
    cols = codes.shape[1]
    t0 = time.perf_counter()
    for i in range(cells):
        r, c = divmod(i, cols)
        rocks = []
        if codes.rubble[r, c]:
            radius = cfg.rock_size / 2
            height = cfg.rock_aspect * cfg.rock_size
            n = max(1, int(np.ceil(cfg.rock_cover * CELL**2 / max(np.pi * radius**2, RES**2))))
            covered = np.zeros((k, k), bool)
            for _ in range(cfg.max_rounds + 1):
                for _ in range(n):
                    xy = radius + rng.random(2) * (CELL - 2 * radius)
                    covered |= _disc(offsets, xy, radius)
                    rocks.append(xy)
                if covered.mean() >= RUBBLE_MIN_COVER or height >= RUBBLE_MIN_HEIGHT:
                    break
        v, h = codes.vegetation[r, c], codes.plant_height[r, c]
        clear = 1.0
        if v > 0 and not np.isnan(h):
            canopy = min(np.clip(0.45 * h**0.6, 0.3, 2.5), 0.45 * CELL)
            xy = canopy + rng.random(2) * (CELL - 2 * canopy)
            f = _disc(offsets, xy, canopy).mean()
            clear = 1.0 - f * min(cfg.plant_share * v / f, 1.0)
        grass = np.full((k, k), min(max(1.0 - (1.0 - v) / clear, 0.0), 1.0))
        del grass, rocks
    return (time.perf_counter() - t0) / cells


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=4000, help="world edge in samples (4000)")
    parser.add_argument("--peer-cells", type=int, default=20000, help="cells the loop runs (20000)")
    parser.add_argument("--repeats", type=int, default=2, help="timed realize runs (2)")
    parser.add_argument("--quick", action="store_true", help="1000 samples, 2000 peer cells")
    parser.add_argument("--out", type=Path, default=HERE / "results" / "realize.json")
    args = parser.parse_args(argv)
    samples, peer_cells = (1000, 2000) if args.quick else (args.samples, args.peer_cells)
    k = round(CELL / RES)

    t0 = time.perf_counter()
    bare = bare_world(samples)
    shape = (samples // k, samples // k)
    codes = bench_codes(shape)
    setup_s = time.perf_counter() - t0

    times = []
    for _ in range(max(1, args.repeats)):
        t0 = time.perf_counter()
        world = realize(bare, codes, CELL, seed=3)
        times.append(time.perf_counter() - t0)
    realize_s = min(times)

    t0 = time.perf_counter()
    again = annotate(world, CELL)
    annotate_s = time.perf_counter() - t0
    rubble_exact = bool(np.array_equal(again.rubble, codes.rubble))
    veg_error = float(np.abs(again.vegetation - codes.vegetation).max())
    if not rubble_exact or veg_error > 0.05:
        raise SystemExit(
            f"the realised world does not code back: rubble exact {rubble_exact}, "
            f"vegetation error {veg_error:.3g}"
        )

    peer_cells = min(peer_cells, shape[0] * shape[1])
    per_cell = naive_realize(codes, k, peer_cells)
    cells = shape[0] * shape[1]
    loop_s = per_cell * cells
    result = {
        "samples": [samples, samples],
        "cells": list(shape),
        "cell_size_m": CELL,
        "resolution_m": RES,
        "rubble_cells": int(codes.rubble.sum()),
        "plants": len(world.plant_xy),
        "rocks": len(world.rock_xy),
        "setup_s": setup_s,
        "realize_s": realize_s,
        "realize_runs_s": times,
        "realize_target_s": 30.0,
        "annotate_check_s": annotate_s,
        "rubble_exact": rubble_exact,
        "vegetation_max_error": veg_error,
        "peer": "per-cell loop (numpy on each cell's k x k samples)",
        "peer_cells_timed": peer_cells,
        "peer_s_per_cell": per_cell,
        "peer_extrapolated_s": loop_s,
        "loop_over_realize": loop_s / realize_s,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
    }
    print(
        f"realize {samples} x {samples} samples ({shape[0]} x {shape[1]} cells, "
        f"{len(world.rock_xy)} rocks, {len(world.plant_xy)} plants): {realize_s:.2f} s "
        f"(target 30 s); annotate check {annotate_s:.2f} s, rubble exact, vegetation within "
        f"{veg_error:.1e}"
    )
    print(
        f"per-cell loop: {per_cell * 1e6:.1f} us/cell on {peer_cells} cells, {loop_s:.1f} s "
        f"extrapolated: {loop_s / realize_s:.1f}x the vectorised realize"
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_json(args.out, result)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
