"""Benchmark: a 200 m world survey-scanned and coded from its points, and the ground-plane fit
side by side with a plain numpy peer.

Steps timed (the world is generated first, untimed): building the scene and scanning it
(:func:`sim.lidar.survey`, default density), and :func:`learch.terrain.sensed.annotate_cloud`.
Then the per-cell ground-plane fit alone, on the same ground returns: ``cga.fit_plane`` through
:func:`learch.terrain.sensed.fit_groups` (batched by set size, orthogonal PCA fit) against a
plain numpy least-squares fit of ``z = a x + b y + c`` per cell from ``np.bincount`` moments (one
pass, ragged sets, vertical residuals). The JSON records both times and the median angle between
their normals.

Run: ``python tools/bench/sensing.py [--size 200] [--out tools/bench/results/sensing_bench.json]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

# tools/bench holds a cga.py: drop this folder from the path, or it would shadow the package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "2")

from learch.numerics import pin_at_startup

pin_at_startup()  # the CLI's numeric kernels, set before numpy loads (learch.numerics)

import numpy as np

import cga
from learch.fileio import write_json
from learch.terrain.sensed import (
    LABEL_GROUND,
    SensedConfig,
    annotate_cloud,
    fit_groups,
)
from learch.world.generate import generate_world
from sim.lidar import survey


def numpy_planes(local: np.ndarray, cell: np.ndarray, n: int) -> np.ndarray:
    """Unit normals ``(n, 3)`` of the least-squares planes ``z = a x + b y + c`` of each cell."""
    x, y, z = local.T
    m = {
        name: np.bincount(cell, weights=w, minlength=n)
        for name, w in {
            "1": np.ones_like(x),
            "x": x,
            "y": y,
            "z": z,
            "xx": x * x,
            "xy": x * y,
            "yy": y * y,
            "xz": x * z,
            "yz": y * z,
        }.items()
    }
    a = np.stack(
        [
            np.stack([m["xx"], m["xy"], m["x"]], -1),
            np.stack([m["xy"], m["yy"], m["y"]], -1),
            np.stack([m["x"], m["y"], m["1"]], -1),
        ],
        -2,
    )
    b = np.stack([m["xz"], m["yz"], m["z"]], -1)
    ok = m["1"] >= 3
    coef = np.zeros((n, 3))
    coef[ok] = np.linalg.solve(a[ok], b[ok][..., None])[..., 0]
    normal = np.column_stack([-coef[:, 0], -coef[:, 1], np.ones(n)])
    return normal / np.linalg.norm(normal, axis=1, keepdims=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=float, default=200.0, help="map edge, m (200)")
    parser.add_argument("--seed", type=int, default=9001, help="world seed (9001, held out)")
    parser.add_argument("--out", default="tools/bench/results/sensing_bench.json")
    args = parser.parse_args(argv)
    world = generate_world(args.seed, args.size, "mixed")

    start = time.perf_counter()
    cloud = survey(world)
    scan_s = time.perf_counter() - start
    start = time.perf_counter()
    _, report = annotate_cloud(cloud, world)
    fit_s = time.perf_counter() - start

    h = 4.0
    xmin, ymin, xmax, ymax = world.bounds
    cols, rows = round((xmax - xmin) / h), round((ymax - ymin) / h)
    xyz = report.cloud.xyz[report.label == LABEL_GROUND]
    c = np.clip(((xyz[:, 0] - xmin) // h).astype(int), 0, cols - 1)
    r = np.clip(((xyz[:, 1] - ymin) // h).astype(int), 0, rows - 1)
    cell = r * cols + c
    local = xyz - np.column_stack([xmin + (c + 0.5) * h, ymin + (r + 0.5) * h, np.zeros(len(xyz))])
    local[:, 2] -= (
        np.bincount(cell, xyz[:, 2], rows * cols)
        / np.maximum(np.bincount(cell, minlength=rows * cols), 1)
    )[cell]
    minimum = SensedConfig().min_ground_points
    timings = {}
    for name, fit in (
        ("cga.fit_plane", lambda: fit_groups(local, cell, rows * cols, cga.fit_plane, minimum)),
        ("numpy lstsq", lambda: numpy_planes(local, cell, rows * cols)),
    ):
        best = np.inf
        for _ in range(3):
            start = time.perf_counter()
            out = fit()
            best = min(best, time.perf_counter() - start)
        timings[name] = best
        if name == "cga.fit_plane":
            ours = cga.plane_params(out)[0]
            ours *= np.where(ours[:, 2] < 0, -1.0, 1.0)[:, None]
        else:
            peer = out
    fitted = np.bincount(cell, minlength=rows * cols) >= minimum
    cos = np.clip(np.abs(np.sum(ours * peer, axis=1)), 0, 1)[fitted]
    result = {
        "tool": "tools/bench/sensing.py",
        "machine": f"{platform.machine()}, {os.cpu_count()} cores",
        "world": world.world_id,
        "size_m": args.size,
        "points": len(cloud),
        "scan_s": scan_s,
        "fit_s": fit_s,
        "total_s": scan_s + fit_s,
        "plane_fit_s": timings,
        "plane_fit_cells": int(fitted.sum()),
        "plane_peer_median_angle_deg": float(np.degrees(np.median(np.arccos(cos)))),
    }
    for key, value in result.items():
        print(f"{key}: {value}")
    write_json(args.out, result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
