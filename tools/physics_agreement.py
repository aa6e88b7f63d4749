"""Do the fast physics settings give the reference's verdicts? On the demo's held-out pairs.

Usage::

    python tools/physics_agreement.py [--seed 0] [--pairs 25] [--workers 2] [--quick]
                                      [--no-calibration]
                                      [--out tools/bench/results/physics_agreement.json]

The full demo's experiment (``DemoConfig(seed=...)``: worlds, demonstrations, the LEARCH
models, the shortest-path baseline) is run without physics, and the paths the demo drives for
``--pairs`` of its held-out pairs (spread evenly over the 100, so both held-out worlds are in)
are driven twice per planner: with :meth:`sim.configs.DriveConfig.reference` and with
:meth:`sim.configs.DriveConfig.fast` (the demo's drive otherwise: local planner on, default
verdicts). It reports how often the two verdicts agree, overall and per planner, with Wilson
95 % intervals, the table of verdict pairs, and each setting's worker CPU time and wall time
(the throughput ratio on the demo's own paths). The target is an agreement of at least 97 %.

Unless ``--no-calibration``, the robot's calibration (:func:`sim.calibrate.calibrate`, the
default :class:`sim.calibrate.CalibrationConfig`, as ``roughnav calibrate``) is also run with
both settings (the local planner off, as the calibration drives) and each limit is compared:
the target is that none moves by more than 1 degree or 1 cm. ``--quick`` takes the pairs of
``roughnav demo --quick`` instead (a smoke run).
"""

from __future__ import annotations

import argparse
import collections
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

from learch.numerics import pin_at_startup

pin_at_startup()  # the CLI's numeric kernels, set before numpy loads (learch.numerics)

import numpy as np

from learch.evaluation.metrics import wilson_interval
from learch.experiment import run_experiment
from learch.fileio import write_json
from learch.planning.planner import cells_to_polyline
from sim.batch import drive_batch
from sim.configs import DriveConfig
from sim.pipeline import EXPERT, DemoConfig
from sim.workers import worker_pool

TARGET = 0.97
LIMIT_TOLERANCE = {"deg": 1.0, "m": 0.01, "n": None}
"""Largest move allowed of a calibrated limit, by the unit its name ends in (none for newtons)."""


def demo_paths(seed: int, pairs: int, quick: bool = False) -> tuple[dict, list, dict]:
    """The demo's paths of ``pairs`` held-out pairs: ``(paths, demos, worlds_by_id)``, with
    ``paths[planner]`` a list of ``(demo_index, (K, 2) polyline)``."""
    config = DemoConfig.quick(seed=seed) if quick else DemoConfig(seed=seed)
    with tempfile.TemporaryDirectory() as folder:
        result = run_experiment(config, Path(folder) / "models")
    demos = result.test_demos
    worlds = {w.world_id: w for w in result.test_worlds}
    n = min(config.rollouts, len(demos))
    chosen = sorted({int(i) for i in np.linspace(0, n - 1, min(pairs, n)).round()})
    paths = {EXPERT: [(i, demos[i].xy) for i in chosen]}
    for name in (*result.models, *config.driven_baselines):
        planned = result.evaluations[name].planned
        paths[name] = [
            (i, cells_to_polyline(planned[i], config.cell_size, worlds[demos[i].world_id].origin))
            for i in chosen
            if planned[i] is not None
        ]
    return paths, demos, worlds


def drive_all(paths: dict, demos: list, worlds: dict, config: DriveConfig, workers: int) -> dict:
    """Every path of ``paths`` driven with ``config``: ``{planner: [verdict, ...]}``, timed."""
    jobs = [(name, i, xy) for name, items in paths.items() for i, xy in items]
    by_world: dict[str, list] = collections.defaultdict(list)
    for job in jobs:
        by_world[demos[job[1]].world_id].append(job)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    out: dict[tuple, object] = {}
    with worker_pool(max_workers=workers) as pool:
        for world_id, group in by_world.items():
            rollouts = drive_batch(worlds[world_id], [xy for *_, xy in group], config, pool)
            for (name, i, _), rollout in zip(group, rollouts, strict=True):
                out[(name, i)] = rollout
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    return {"rollouts": out, "wall_s": wall, "worker_cpu_s": cpu}


def compare_calibrations(workers: int) -> dict:
    """The calibration's limits with the reference and the fast settings, and their moves."""
    from sim.calibrate import CalibrationConfig, calibrate

    out: dict = {}
    limits = {}
    for name, config in (
        ("reference", DriveConfig.reference(local=None)),
        ("fast", DriveConfig.fast(local=None)),
    ):
        started = time.perf_counter()
        with worker_pool(max_workers=workers) as pool:
            calibration = calibrate(CalibrationConfig(drive=config), executor=pool)
        limits[name] = calibration.limits
        out[name] = {
            "wall_s": round(time.perf_counter() - started, 1),
            "drives": calibration.provenance["drives"],
            "limits": {
                k: {"passed": v.passed, "failed": v.failed, "verdict": v.failure}
                for k, v in calibration.limits.items()
            },
            "flat_speed_mps": calibration.flat_speed,
        }
    moves = {}
    for key, ref in limits["reference"].items():
        move = limits["fast"][key].passed - ref.passed
        allowed = LIMIT_TOLERANCE[key.rsplit("_", 1)[1]]
        moves[key] = {
            "reference": ref.passed,
            "fast": limits["fast"][key].passed,
            "move": round(move, 6),
            "allowed": allowed,
            "within": None if allowed is None else abs(move) <= allowed + 1e-9,
        }
    out["moves"] = moves
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--pairs", type=int, default=25, help="held-out pairs per planner")
    parser.add_argument("--workers", type=int, default=min(os.cpu_count() or 1, 2))
    parser.add_argument(
        "--out",
        type=Path,
        default=Path(__file__).parent / "bench" / "results" / "physics_agreement.json",
    )
    parser.add_argument(
        "--no-calibration", action="store_true", help="skip the calibration under both settings"
    )
    parser.add_argument("--quick", action="store_true", help="the quick demo's pairs")
    args = parser.parse_args(argv)
    paths, demos, worlds = demo_paths(args.seed, args.pairs, args.quick)
    configs = {"reference": DriveConfig.reference(), "fast": DriveConfig.fast()}
    runs = {name: drive_all(paths, demos, worlds, c, args.workers) for name, c in configs.items()}
    ref, fast = runs["reference"]["rollouts"], runs["fast"]["rollouts"]
    per_planner, pairs_table, disagreements = {}, collections.Counter(), []
    for planner, items in paths.items():
        same = 0
        for i, _ in items:
            a, b = ref[(planner, i)], fast[(planner, i)]
            pairs_table[f"{a.verdict} -> {b.verdict}"] += 1
            if a.verdict == b.verdict:
                same += 1
            else:
                disagreements.append(
                    {"planner": planner, "demo": i, "reference": a.to_json(), "fast": b.to_json()}
                )
        per_planner[planner] = {
            "rollouts": len(items),
            "agree": same,
            "agreement": same / len(items) if items else None,
            "wilson95": wilson_interval(same, len(items)) if items else None,
        }
    total = sum(p["rollouts"] for p in per_planner.values())
    agree = sum(p["agree"] for p in per_planner.values())
    sim_time = {k: sum(r.time_s for r in v["rollouts"].values()) for k, v in runs.items()}
    timing = {
        name: {
            "wall_s": round(run["wall_s"], 2),
            "worker_cpu_s": round(run["worker_cpu_s"], 2),
            "sim_time_s": round(sim_time[name], 1),
        }
        for name, run in runs.items()
    }
    result = {
        "command": "python tools/physics_agreement.py "
        + " ".join(argv if argv is not None else sys.argv[1:]),
        "seed": args.seed,
        "demo": "quick" if args.quick else "full",
        "pairs_per_planner": args.pairs,
        "configs": {
            k: {"physics": vars(v.physics), "control_period_s": v.control_period}
            for k, v in configs.items()
        },
        "rollouts": total,
        "agree": agree,
        "agreement": agree / total,
        "wilson95": wilson_interval(agree, total),
        "target": TARGET,
        "per_planner": per_planner,
        "verdict_pairs": dict(sorted(pairs_table.items())),
        "disagreements": disagreements,
        "timing": timing,
        "cpu_ratio_reference_over_fast": timing["reference"]["worker_cpu_s"]
        / timing["fast"]["worker_cpu_s"],
        "load_average_1min": os.getloadavg()[0],
    }
    if not args.no_calibration:
        result["calibration"] = compare_calibrations(args.workers)
    lo, hi = result["wilson95"]
    print(
        f"{agree} / {total} verdicts agree = {100 * agree / total:.1f} % "
        f"[{100 * lo:.1f}, {100 * hi:.1f}] (target {100 * TARGET:.0f} %)"
    )
    for planner, p in per_planner.items():
        print(f"  {planner:12s} {p['agree']} / {p['rollouts']}")
    print("  verdict pairs:", result["verdict_pairs"])
    for name, t in timing.items():
        print(
            f"{name:9s} {t['wall_s']:7.1f} s wall, {t['worker_cpu_s']:7.1f} s worker CPU, "
            f"{t['sim_time_s']:8.0f} s simulated"
        )
    print(f"worker CPU reference / fast: {result['cpu_ratio_reference_over_fast']:.2f}")
    for key, m in result.get("calibration", {}).get("moves", {}).items():
        print(
            f"  {key:13s} reference {m['reference']:g}, fast {m['fast']:g}, move {m['move']:+g}"
            + ("" if m["allowed"] is None else f" (allowed {m['allowed']:g})")
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_json(args.out, result)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
