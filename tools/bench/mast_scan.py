"""Mast LiDAR benchmark: one navigation scan, the ground marched on the grid against MuJoCo's
height-field ray test.

Usage::

    python tools/bench/mast_scan.py [--stations 20] [--repeats 2]
                                    [--out tools/bench/results/mast_scan.json]

On the 200 m ``mixed`` world of seed 0, ``--stations`` mast positions along a diagonal are
scanned with navigation's sensor (``NavConfig().lidar`` at ``sensor_range``, 2880 rays):

- ``march``: :class:`sim.lidar.MastScanner` as navigation uses it, the ground met by the
  compiled march over the elevation grid, rocks and plants cast in MuJoCo;
- ``mujoco`` (the peer): the same rays cast by ``mujoco.mj_multiRay`` against the whole scene,
  height field included (``sim.lidar._Scanner`` without the march).

Per scan: the whole scan's time, and that of the ground alone (the march, or MuJoCo's cast
against the terrain only). Best of ``--repeats`` rounds; the two surfaces differ by a few
centimetres (``tests/sim/test_navigate.py`` bounds it), so the share of rays that hit in each is
printed too (MuJoCo's within the range: its cutoff culls geoms, not hits, so it reports
the terrain farther off).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

# tools/bench/sim.py would shadow the sim package: drop this script's folder from sys.path.
if sys.path and Path(sys.path[0] or ".").resolve() == Path(__file__).resolve().parent:
    sys.path.pop(0)

import numpy as np

from learch.fileio import write_json
from learch.world.generate import generate_world
from sim import constants as C
from sim.lidar import MastScanner, _march, _Scanner
from sim.navigate import NavConfig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stations", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument(
        "--out", type=Path, default=Path(__file__).parent / "results" / "mast_scan.json"
    )
    args = parser.parse_args()
    nav = NavConfig()
    lidar = replace(nav.lidar, max_range=nav.sensor_range)
    world = generate_world(0, size_m=200.0, kind="mixed")
    stations = np.linspace([20.0, 30.0], [180.0, 155.0], args.stations)
    origins = [np.array([*xy, float(world.height_at(xy)) + lidar.mast_height]) for xy in stations]
    marched = MastScanner(world, lidar)
    dirs = marched.dirs
    peer = _Scanner(world, lidar)
    terrain_only = np.zeros(6, np.uint8)
    terrain_only[peer.model.geom_group[peer.model.geom(C.TERRAIN_GEOM).id]] = 1

    def scan_march() -> None:
        for xy in stations:
            marched.scan(xy)

    def scan_mujoco() -> None:
        for o in origins:
            peer.cast(o, dirs)

    def ground_march() -> None:
        for o in origins:
            _march(world, o, dirs, lidar.max_range)

    def ground_mujoco() -> None:
        for o in origins:
            peer._mj_rays(o, dirs, terrain_only)

    def best(fn) -> float:
        fn()  # compiled kernels and caches warmed
        times = []
        for _ in range(args.repeats):
            started = time.perf_counter()
            fn()
            times.append(time.perf_counter() - started)
        return min(times) / len(stations) * 1e3

    rows = {
        "march": {"scan_ms": best(scan_march), "ground_ms": best(ground_march)},
        "mujoco": {"scan_ms": best(scan_mujoco), "ground_ms": best(ground_mujoco)},
    }

    def mujoco_hits(o) -> float:
        dist = peer._mj_rays(o, dirs, terrain_only)[1]
        return float(((dist >= 0) & (dist <= lidar.max_range)).mean())  # cutoff culls geoms only

    hits = {
        "march": float(
            np.mean([(_march(world, o, dirs, lidar.max_range) >= 0).mean() for o in origins])
        ),
        "mujoco": float(np.mean([mujoco_hits(o) for o in origins])),
    }
    for name, row in rows.items():
        row["ground_hit_share"] = hits[name]
        print(
            f"{name:>6}: scan {row['scan_ms']:.2f} ms, ground alone {row['ground_ms']:.2f} ms, "
            f"{hits[name]:.1%} of rays meet the ground"
        )
    ratio = rows["mujoco"]["scan_ms"] / rows["march"]["scan_ms"]
    ground = rows["mujoco"]["ground_ms"] / rows["march"]["ground_ms"]
    print(f"march against MuJoCo: scan {ratio:.1f}x faster, ground {ground:.1f}x faster")
    write_json(
        args.out,
        {
            "machine": f"{platform.machine()}, {os.cpu_count()} cores",
            "rays": len(dirs),
            "stations": args.stations,
            "repeats": args.repeats,
            "rows": rows,
            "speedup": {"scan": ratio, "ground": ground},
        },
    )


if __name__ == "__main__":
    main()
