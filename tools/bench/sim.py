"""Simulation benchmark: physics speed of a bare and a full world, each physics setting against
the reference in the same run, and batches of long rollouts with the reference and fast settings.

Usage::

    python tools/bench/sim.py [--seed 0] [--rollouts 100] [--workers 2] [--repeats 3]
                              [--paths 4] [--out tools/bench/results/sim.json]

1. **Steps per second, one core.** The 200 m ``mixed`` world of ``--seed``, and the same
   elevation without rocks, plants and grass (the bare scene: height field plus robot), are
   driven along one planned path of about 60 m, ``--repeats`` times each; the best time
   counts. Times are the process's CPU time (``time.process_time``): the time the one core
   spent, which other jobs on a shared machine do not inflate. The path is the first planned
   one that the robot completes in the full world, so that all scenes see the same route.
   Three scenes are timed with the reference settings (:meth:`DriveConfig.reference`):
   ``bare``; ``full``, the scene a rollout uses (every rock as a convex mesh, the vegetation
   as its drag field); and ``full_visual``, which adds the non-colliding plant visuals that
   only the viewer needs. For each, both the physics rate (CPU time inside ``mj_step``) and
   the rate of the whole rollout loop (controller, vegetation force and verdict checks
   included) are reported.
2. **Physics settings, side by side.** On the full world, every candidate of
   :data:`CANDIDATES` (one change from the reference each, then the combined fast settings)
   drives the same path and ``--paths`` more of about 200 m, the settings taking turns
   rollout by rollout so that a change of load hits all alike; each one's simulated seconds
   per CPU second and its ratio to the reference are reported, with its verdicts.
3. **Batches of long rollouts.** ``--rollouts`` paths of about 200 m, planned on the world's
   true cost between random far-apart cells, are driven with :func:`sim.batch.drive_batch`
   over a process pool of ``--workers``, once with the reference and once with the fast
   settings; the wall time, the workers' CPU time, the verdicts and how many verdicts agree
   are reported (on a shared machine, CPU time / workers is the wall time the batch would take
   on free cores).

Targets (docs/benchmarks.md): full >= 0.7x bare steps/s; fast >= 3x the reference's rollout
throughput on the full world; 100 rollouts of about 200 m in < 180 s on 2 cores.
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

from learch.numerics import pin_at_startup

pin_at_startup()  # the CLI's numeric kernels, set before numpy loads (learch.numerics)

import mujoco
import numpy as np

from learch.fileio import write_json
from learch.planning.paths import cells_to_polyline
from learch.planning.planner import plan_many
from learch.terrain.truecost import true_cost
from learch.world.generate import generate_world
from learch.world.world import World
from sim.batch import drive_batch
from sim.configs import PhysicsConfig
from sim.rollout import DriveConfig, drive
from sim.scene import build_scene

CELL = 4.0

_REF = PhysicsConfig.reference()
CANDIDATES: dict[str, DriveConfig] = {
    "reference": DriveConfig.reference(),
    "sensors_off": DriveConfig.reference(physics=PhysicsConfig(**{**vars(_REF), "sensors": False})),
    "sphere_wheels": DriveConfig.reference(
        physics=PhysicsConfig(**{**vars(_REF), "wheel_contact": "sphere"})
    ),
    "control_20hz": DriveConfig.reference(control_period=0.05),
    "solver_20_1e-6": DriveConfig.reference(
        physics=PhysicsConfig(**{**vars(_REF), "iterations": 20, "tolerance": 1e-6})
    ),
    "timestep_10ms": DriveConfig.reference(
        physics=PhysicsConfig(**{**vars(_REF), "timestep": 0.01})
    ),
    "fast": DriveConfig.fast(),
}
"""The settings compared: the reference, one change each, and the combined fast settings."""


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


def _timed_rollout(
    world: World, model: mujoco.MjModel, path: np.ndarray, config: DriveConfig | None = None
) -> tuple:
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
        rollout = drive(world, path, config or DriveConfig.reference(), scene=model)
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
    ref = DriveConfig.reference()
    full = build_scene(world, visuals=False, physics=ref.physics)
    path = next(
        (p for p in candidates if drive(world, p, ref, scene=full).verdict == "reached"), None
    )
    if path is None:
        raise SystemExit("no planned 50-60 m path is completed in the full world; try another seed")
    bare = bare_world(world)
    scenes = {
        "bare": (bare, build_scene(bare, visuals=False, physics=ref.physics)),
        "full": (world, full),
        "full_visual": (world, build_scene(world, visuals=True, physics=ref.physics)),
    }
    results = {name: _scene_rate(w, m, path, repeats) for name, (w, m) in scenes.items()}
    for name in ("full", "full_visual"):
        for key in ("physics_steps_per_s", "rollout_steps_per_s"):
            results[name][key.replace("steps_per_s", "ratio_to_bare")] = (
                results[name][key] / results["bare"][key]
            )
    results["path_length_m"] = float(np.hypot(*np.diff(path, axis=0).T).sum())
    return results, path


def bench_candidates(world: World, path: np.ndarray, n_long: int, seed: int) -> dict:
    """Every candidate of :data:`CANDIDATES` on ``path`` and ``n_long`` paths of ~200 m, taking
    turns path by path; rates are simulated seconds per CPU second of the rollout loop."""
    paths = [path, *planned_paths(world, n_long, (180.0, 220.0), seed + 3)]
    models = {
        name: build_scene(world, visuals=False, physics=c.physics) for name, c in CANDIDATES.items()
    }
    cpu = dict.fromkeys(CANDIDATES, 0.0)
    sim_time = dict.fromkeys(CANDIDATES, 0.0)
    verdicts: dict[str, list[str]] = {name: [] for name in CANDIDATES}
    for p in paths:
        for name, config in CANDIDATES.items():
            rollout, total, _ = _timed_rollout(world, models[name], p, config)
            cpu[name] += total
            sim_time[name] += rollout.time_s
            verdicts[name].append(rollout.verdict)
    rate = {name: sim_time[name] / cpu[name] for name in CANDIDATES}
    return {
        name: {
            "physics": vars(config.physics),
            "control_period_s": config.control_period,
            "paths": len(paths),
            "cpu_s": cpu[name],
            "sim_time_s": sim_time[name],
            "real_time_factor": rate[name],
            "ratio_to_reference": rate[name] / rate["reference"],
            "rollouts_per_cpu_s_ratio": cpu["reference"] / cpu[name],
            "verdicts": verdicts[name],
            "verdicts_as_reference": sum(
                a == b for a, b in zip(verdicts[name], verdicts["reference"], strict=True)
            ),
        }
        for name, config in CANDIDATES.items()
    }


def bench_batch(
    world: World, n: int, workers: int, seed: int, config: DriveConfig, paths: list | None = None
) -> dict:
    paths = planned_paths(world, n, (180.0, 220.0), seed + 2) if paths is None else paths
    lengths = [float(np.hypot(*np.diff(p, axis=0).T).sum()) for p in paths]
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers) as pool:
        rollouts = drive_batch(world, paths, config, executor=pool, seed=seed)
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
        "verdict_list": [r.verdict for r in rollouts],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rollouts", type=int, default=100)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--paths", type=int, default=4, help="paths of ~200 m per candidate setting, besides ~60 m"
    )
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "sim.json")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)
    world = generate_world(args.seed, size_m=200.0, kind="mixed")
    speed, path = bench_speed(world, args.seed, args.repeats)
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
    candidates = bench_candidates(world, path, args.paths, args.seed)
    for name, r in candidates.items():
        print(
            f"{name:15s} {r['real_time_factor']:5.0f}x real time, "
            f"{r['ratio_to_reference']:.2f}x the reference "
            f"({r['verdicts_as_reference']}/{r['paths']} verdicts as the reference)"
        )
    batch = None
    if args.rollouts:
        paths = planned_paths(world, args.rollouts, (180.0, 220.0), args.seed + 2)
        batch = {
            name: bench_batch(world, args.rollouts, args.workers, args.seed, config, paths)
            for name, config in (
                ("reference", DriveConfig.reference()),
                ("fast", DriveConfig.fast()),
            )
        }
        for name, b in batch.items():
            print(
                f"{name}: {b['rollouts']} rollouts (median {b['path_length_m']['median']:.0f} m) "
                f"on {b['workers']} workers: {b['wall_s']:.1f} s wall, "
                f"{b['worker_cpu_s']:.1f} s worker CPU, "
                f"{b['aggregate_real_time_factor']:.0f}x real time, verdicts {b['verdicts']}"
            )
        ref, fast = batch["reference"], batch["fast"]
        batch["fast_over_reference"] = {
            "wall": ref["wall_s"] / fast["wall_s"],
            "worker_cpu": ref["worker_cpu_s"] / fast["worker_cpu_s"],
            "verdicts_agree": sum(
                a == b for a, b in zip(ref["verdict_list"], fast["verdict_list"], strict=True)
            ),
        }
        r = batch["fast_over_reference"]
        print(
            f"fast / reference throughput: {r['wall']:.2f}x (wall), {r['worker_cpu']:.2f}x "
            f"(worker CPU); {r['verdicts_agree']} / {args.rollouts} verdicts agree"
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
        "candidates": candidates,
        "batch": batch,
        "targets": {
            "full_over_bare": 0.7,
            "fast_over_reference_throughput": 3.0,
            "batch_100_wall_s_2_cores": 180.0,
        },
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_json(args.out, json.loads(json.dumps(result)))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
