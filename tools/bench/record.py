"""Recording benchmark: what writing a rollout to a rerun recording costs, against driving it.

Usage::

    python tools/bench/record.py [--repeats 3] [--out tools/bench/results/record.json]

On the 40 m ``flat`` world of seed 1 (a 40 m path) and the 200 m ``mixed`` world of seed 0 (a
path of about 190 m planned on its true cost), one rollout is driven (:func:`sim.rollout.drive`)
and then recorded with its world (:func:`sim.record.record_run`, terrain, rocks, plants and the
rollout's trace and verdict). Beside it, in the same process, the peer: the same trace written
with ``numpy.savez`` (the plain file a user would otherwise keep). A first recording of each
world warms the imports and is not timed; then the best of ``--repeats`` counts for each.
Printed: the recording's time against the drive's and against the peer's.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

# tools/bench/sim.py would shadow the sim package: drop this script's folder from sys.path.
if sys.path and Path(sys.path[0] or ".").resolve() == Path(__file__).resolve().parent:
    sys.path.pop(0)

import numpy as np

from learch.fileio import write_json
from learch.planning.paths import cells_to_polyline
from learch.planning.planner import plan
from learch.terrain.truecost import true_cost
from learch.world.generate import generate_world
from sim.record.recording import record_run
from sim.rollout import drive

CELL = 4.0


def _cases():
    flat = generate_world(seed=1, size_m=40, kind="flat")
    yield "flat 40 m", flat, np.array([[5.0, 5.0], [20.0, 12.0], [34.0, 30.0]])
    mixed = generate_world(seed=0, size_m=200, kind="mixed")
    cost = true_cost(mixed, CELL)
    cells, _ = plan(cost, (2, 2), (cost.shape[0] - 3, cost.shape[1] - 3), CELL)
    yield "mixed 200 m", mixed, cells_to_polyline(cells, CELL, mixed.origin)


def _best(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        fn()
        times.append(time.perf_counter() - started)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results/record.json")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, world, xy in _cases():
            rollout = drive(world, xy, seed=0)
            record_run(Path(tmp) / "warm.rrd", world, rollouts={"run": [rollout]})
            drive_s = _best(lambda w=world, p=xy: drive(w, p, seed=0), args.repeats)
            record_s = _best(
                lambda w=world, r=rollout: record_run(
                    Path(tmp) / "run.rrd", w, rollouts={"run": [r]}
                ),
                args.repeats,
            )
            peer_s = _best(lambda r=rollout: np.savez(io.BytesIO(), **r.trace), args.repeats)
            row = {
                "world": name,
                "verdict": rollout.verdict,
                "samples": len(rollout.trace["t"]),
                "drive_s": drive_s,
                "record_s": record_s,
                "savez_s": peer_s,
                "record_over_drive": record_s / drive_s,
                "record_over_savez": record_s / peer_s,
            }
            rows.append(row)
            print(
                f"{name}: drive {drive_s:.3f} s ({rollout.verdict}), record {record_s:.3f} s = "
                f"{row['record_over_drive']:.2f}x the drive, {row['record_over_savez']:.0f}x "
                f"numpy.savez of the trace ({peer_s * 1e3:.2f} ms)",
                flush=True,
            )
    machine = f"{platform.machine()}, {os.cpu_count()} cores"
    write_json(args.out, {"machine": machine, "repeats": args.repeats, "rows": rows})
    print(json.dumps({"wrote": str(args.out)}))


if __name__ == "__main__":
    main()
