"""Simulation benchmark: physics speed of a bare and a full world, and a batch of long rollouts.

Usage::

    python tools/bench/sim.py [--seed 0] [--rollouts 100] [--workers 2] [--repeats 3]
                              [--out tools/bench/results/sim.json]

1. **Steps per second, one core.** The 200 m ``mixed`` world of ``--seed``, and the same
   elevation without rocks, plants and grass (the bare scene: height field plus robot), are
   driven along one planned path of about 60 m, ``--repeats`` times each; the best time
   counts. Times are the process's CPU time (``time.process_time``): the time the one core
   spent, which other jobs on a shared machine do not inflate. The path is the first planned
   one that the robot completes in the full world, so that all scenes see the same route.
   Three scenes are timed:
   ``bare``; ``full``, the scene a rollout uses (every rock as a convex mesh, the vegetation
   as its drag field); and ``full_visual``, which adds the non-colliding plant visuals that
   only the viewer needs. For each, both the physics rate (CPU time inside ``mj_step``) and
   the rate of the whole rollout loop (controller, vegetation force and verdict checks
   included) are reported.
2. **A batch of long rollouts.** ``--rollouts`` paths of about 200 m, planned on the world's true
   cost between random far-apart cells, are driven with :func:`sim.batch.drive_batch` over a
   process pool of ``--workers``; the wall time, the workers' CPU time and the verdicts are
   reported (on a shared machine, CPU time / workers is the wall time the batch would take on
   free cores).

Targets (docs/benchmarks.md): full >= 0.7x bare steps/s; full >= 100x real time on one core;
100 rollouts of about 200 m in < 180 s on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import resource
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

# This file is named like the ``sim`` package; run as a script, its own folder would come first on
# sys.path and shadow the package. Drop that entry (``python -P`` does the same).
if sys.path and Path(sys.path[0] or ".").resolve() == Path(__file__).resolve().parent:
    sys.path.pop(0)

import mujoco
import numpy as np

from learch.fileio import write_json
from learch.planning.paths import cells_to_polyline
from learch.planning.planner import plan_many
from learch.terrain.truecost import true_cost
from learch.world.generate import generate_world
from learch.world.world import World
from sim.batch import drive_batch
from sim.rollout import DriveConfig, drive
from sim.scene import build_scene

CELL = 4.0


def bare_world(world: World) -> World:
    """The same elevation with no rocks, plants or grass."""
    empty2, empty = np.zeros((0, 2)), np.zeros(0)
    return world.replace(
        rock_xy=empty2,
        rock_radius=empty,
        rock_height=empty,
        rock_seed=np.zeros(0, np.int64),
        plant_xy=empty2,
        plant_radius=empty,
        plant_height=empty,
        plant_density=empty,
        grass=None,
        world_id=world.world_id + "-bare",
    )


def planned_paths(world: World, n: int, length: tuple[float, float], seed: int) -> list[np.ndarray]:
    """``n`` paths planned on the true cost between random cells, each ``length`` metres long."""
    cost = true_cost(world, CELL)
    rng = np.random.default_rng(seed)
    free = np.argwhere(np.isfinite(cost) & (cost < 2.0))
    free = free[
        (free.min(axis=1) >= 2)
        & (free[:, 0] < cost.shape[0] - 2)
        & (free[:, 1] < cost.shape[1] - 2)
    ]
    out: list[np.ndarray] = []
    while len(out) < n:
        a = free[rng.integers(len(free), size=4 * n)]
        b = free[rng.integers(len(free), size=4 * n)]
        d = np.hypot(*(a - b).T) * CELL
        keep = (d >= 0.75 * length[0]) & (d <= length[1])
        for r in plan_many(cost, a[keep], b[keep], CELL, on_no_path="none"):
            if r is not None:
                xy = cells_to_polyline(r[0], CELL, world.origin)
                if length[0] <= np.hypot(*np.diff(xy, axis=0).T).sum() <= length[1]:
                    out.append(xy)
    return out[:n]


def _timed_rollout(world: World, model: mujoco.MjModel, path: np.ndarray) -> tuple:
    """Drive ``path``; return the rollout, its CPU time and the CPU time spent in ``mj_step``."""
    real = mujoco.mj_step
    physics = [0.0]

    def timed_step(m, d, nstep=1):
        t0 = time.process_time()
        real(m, d, nstep)
        physics[0] += time.process_time() - t0

    mujoco.mj_step = timed_step
    try:
        t0 = time.process_time()
        rollout = drive(world, path, scene=model)
        total = time.process_time() - t0
    finally:
        mujoco.mj_step = real
    return rollout, total, physics[0]


def _scene_rate(world: World, model: mujoco.MjModel, path: np.ndarray, repeats: int) -> dict:
    """Best-of-``repeats`` CPU timing of a rollout, and of the physics steps within it."""
    runs = [_timed_rollout(world, model, path) for _ in range(repeats)]
    rollout = runs[0][0]
    total = min(r[1] for r in runs)
    physics = min(r[2] for r in runs)
    steps = (rollout.time_s + DriveConfig().settle_time) / model.opt.timestep
    return {
        "verdict": rollout.verdict,
        "sim_time_s": rollout.time_s,
        "geoms": int(model.ngeom),
        "rollout_steps_per_s": steps / total,
        "rollout_real_time_factor": steps * model.opt.timestep / total,
        "physics_steps_per_s": steps / physics,
        "physics_real_time_factor": steps * model.opt.timestep / physics,
    }


def bench_speed(world: World, seed: int, repeats: int) -> dict:
    # A path the robot completes in the full world, so that every scene drives the same route.
    candidates = planned_paths(world, 20, (50.0, 60.0), seed + 1)
    full = build_scene(world, visuals=False)
    path = next((p for p in candidates if drive(world, p, scene=full).verdict == "reached"), None)
    if path is None:
        raise SystemExit("no planned 50-60 m path is completed in the full world; try another seed")
    bare = bare_world(world)
    scenes = {
        "bare": (bare, build_scene(bare, visuals=False)),
        "full": (world, full),
        "full_visual": (world, build_scene(world, visuals=True)),
    }
    results = {name: _scene_rate(w, m, path, repeats) for name, (w, m) in scenes.items()}
    for name in ("full", "full_visual"):
        for key in ("physics_steps_per_s", "rollout_steps_per_s"):
            results[name][key.replace("steps_per_s", "ratio_to_bare")] = (
                results[name][key] / results["bare"][key]
            )
    results["path_length_m"] = float(np.hypot(*np.diff(path, axis=0).T).sum())
    return results


def bench_batch(world: World, n: int, workers: int, seed: int) -> dict:
    paths = planned_paths(world, n, (180.0, 220.0), seed + 2)
    lengths = [float(np.hypot(*np.diff(p, axis=0).T).sum()) for p in paths]
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers) as pool:
        rollouts = drive_batch(world, paths, DriveConfig(), executor=pool, seed=seed)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime + after.ru_stime) - (children.ru_utime + children.ru_stime)
    verdicts: dict[str, int] = {}
    for r in rollouts:
        verdicts[r.verdict] = verdicts.get(r.verdict, 0) + 1
    sim_time = sum(r.time_s for r in rollouts)
    return {
        "rollouts": n,
        "workers": workers,
        "path_length_m": {
            "median": float(np.median(lengths)),
            "min": min(lengths),
            "max": max(lengths),
        },
        "wall_s": wall,
        "worker_cpu_s": cpu,
        "wall_s_if_cores_were_free": cpu / workers,
        "sim_time_s": sim_time,
        "distance_driven_m": float(sum(r.distance_m for r in rollouts)),
        "aggregate_real_time_factor": sim_time / wall,
        "verdicts": verdicts,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rollouts", type=int, default=100)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "sim.json")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)
    world = generate_world(args.seed, size_m=200.0, kind="mixed")
    speed = bench_speed(world, args.seed, args.repeats)
    for name in ("bare", "full", "full_visual"):
        r = speed[name]
        print(
            f"{name:12s} {r['geoms']:5d} geoms  physics {r['physics_steps_per_s']:8.0f} steps/s "
            f"({r['physics_real_time_factor']:5.0f}x real time)  "
            f"rollout {r['rollout_steps_per_s']:8.0f} steps/s "
            f"({r['rollout_real_time_factor']:5.0f}x)  {r['verdict']}"
        )
    for name in ("full", "full_visual"):
        print(
            f"{name} / bare: physics {speed[name]['physics_ratio_to_bare']:.2f}, "
            f"rollout {speed[name]['rollout_ratio_to_bare']:.2f}"
        )
    batch = bench_batch(world, args.rollouts, args.workers, args.seed) if args.rollouts else None
    if batch:
        print(
            f"{batch['rollouts']} rollouts (median {batch['path_length_m']['median']:.0f} m) on "
            f"{batch['workers']} workers: {batch['wall_s']:.1f} s wall, "
            f"{batch['worker_cpu_s']:.1f} s worker CPU, "
            f"{batch['aggregate_real_time_factor']:.0f}x real time, verdicts {batch['verdicts']}"
        )
    result = {
        "command": "python tools/bench/sim.py "
        + " ".join(argv if argv is not None else sys.argv[1:]),
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "mujoco": mujoco.__version__,
            "load_average_1min": os.getloadavg()[0],
        },
        "world": {
            "seed": args.seed,
            "size_m": 200.0,
            "kind": "mixed",
            "rocks": len(world.rock_xy),
            "plants": len(world.plant_xy),
        },
        "speed_one_core": speed,
        "batch": batch,
        "targets": {
            "full_over_bare": 0.7,
            "full_real_time_factor": 100.0,
            "batch_100_wall_s_2_cores": 180.0,
        },
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_json(args.out, json.loads(json.dumps(result)))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
