"""Navigation with sensing against following the full-map plan, on a demo's held-out pairs.

For each model of a finished ``roughnav demo`` run (its ``metrics.json`` fixes the worlds and
the demonstrations, regenerated from the seed; its ``models/`` holds the cost models), and for
the first ``--pairs`` held-out pairs: the path planned once on the model's cost of the whole
map is driven (a plain rollout), then the robot navigates between the same cells with sensing
(:func:`sim.navigate.navigate`), side by side in this process. Printed and written to
``tools/bench/results/navigate.json``:

- success rates of both, and the driven distance and time of navigation against the full-map
  rollout's, on the pairs both reached;
- the overhead: the wall seconds of sensing, fusion and replanning, against the rest of the
  navigation (the physics, the rollout's own work), and the wall time per simulated second of
  navigation against the plain rollout's;
- ``--variants`` runs the same pairs with other settings (``unknown_cost=2``,
  ``replan_period=4``, ``lethal_slope=none``, ``tile=1,max_window=8``, ...) to measure their
  effect.

    PYTHONPATH=$PWD python tools/bench/navigate.py --run runs/demo --models geometric \\
        --pairs 10 --variants unknown_cost=2 replan_period=4
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

# Run as a script, this folder comes first on sys.path, and its cga.py would shadow the package.
if sys.path and Path(sys.path[0] or ".").resolve() == Path(__file__).resolve().parent:
    sys.path.pop(0)

from learch.numerics import pin_at_startup

pin_at_startup()  # the CLI's numeric kernels, set before numpy loads (learch.numerics)

import numpy as np

RESULTS = Path(__file__).parent / "results" / "navigate.json"


def _demo_data(run: Path):
    from learch.experiment.data import make_demos, make_worlds
    from sim.pipeline import DemoConfig

    raw = json.loads((run / "metrics.json").read_text())["config"]
    config = DemoConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in raw.items()})
    worlds = make_worlds(config, "test")
    return config, worlds, make_demos(config, "test", worlds)


def _centre(xy, h, origin):
    from learch.grid import xy_to_cells

    r, c = xy_to_cells(np.asarray(xy), h, origin)
    return np.array([origin[0] + (c + 0.5) * h, origin[1] + (r + 0.5) * h])


def _variant(text: str):
    """``field=value[,field=value...]``: NavConfig's defaults with these fields changed."""
    from sim.navigate import NavConfig

    changes: dict[str, int | float | str | None] = {}
    for part in text.split(","):
        key, _, value = part.partition("=")
        try:
            changes[key] = int(value)
        except ValueError:
            try:
                changes[key] = float(value)
            except ValueError:
                changes[key] = None if value == "none" else value
    return text, replace(NavConfig(), **changes)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, required=True, help="a roughnav demo run folder")
    parser.add_argument("--models", nargs="+", required=True, help="model names in models/")
    parser.add_argument("--pairs", type=int, default=10, help="held-out pairs per model (10)")
    parser.add_argument("--first", type=int, default=0, help="index of the first pair (0)")
    parser.add_argument("--variants", nargs="*", default=[], help="NavConfig field=value")
    parser.add_argument("--variant-pairs", type=int, default=3, help="pairs per variant (3)")
    parser.add_argument("--no-default", action="store_true", help="run the variants only")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()

    import torch

    from learch.learning.costmodel import CostModel
    from sim.navigate import NavConfig, full_map_plan, navigate
    from sim.rollout import drive

    torch.set_num_threads(1)
    _, worlds, demos = _demo_data(args.run)
    by_id = {w.world_id: w for w in worlds}
    settings = [] if args.no_default else [("default", NavConfig())]
    settings += [_variant(v) for v in args.variants]
    out: dict = {
        "run": str(args.run),
        "pairs": args.pairs,
        "first": args.first,
        "machine": f"{platform.machine()}, {__import__('os').cpu_count()} cores, shared",
        "commit": subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True
        ).stdout.strip(),
        "models": {},
    }
    for name in args.models:
        model = CostModel.load(args.run / "models" / name)
        h = model.cell_size
        per_setting: dict = {}
        plain: dict[int, dict] = {}
        for label, nav_config in settings:
            n = args.pairs if label == "default" else min(args.variant_pairs, args.pairs)
            rows = []
            for i in range(args.first, args.first + n):
                world = by_id[demos[i].world_id]
                start = _centre(demos[i].xy[0], h, world.origin)
                goal = _centre(demos[i].xy[-1], h, world.origin)
                if i not in plain:
                    t0 = time.perf_counter()
                    full = drive(world, full_map_plan(world, model, start, goal))
                    plain[i] = {**full.to_json(), "wall_s": time.perf_counter() - t0}
                result = navigate(world, model, start, goal, nav_config)
                nav = {**result.to_json(), "wall_s": result.timings["total"]}
                rows.append({"pair": i, "navigate": nav, "full_map": plain[i]})
                over = sum(result.timings[k] for k in ("scan", "fuse", "plan"))
                print(
                    f"{name} [{label}] pair {i}: navigate {nav['verdict']} {nav['time_s']:.0f} s "
                    f"{nav['distance_m']:.0f} m ({result.replans} replans, {result.seen:.0%} seen, "
                    f"overhead {over:.1f} of {nav['wall_s']:.1f} s) | full map "
                    f"{plain[i]['verdict']} {plain[i]['time_s']:.0f} s "
                    f"{plain[i]['distance_m']:.0f} m ({plain[i]['wall_s']:.1f} s)",
                    flush=True,
                )
            per_setting[label] = {"rows": rows, "summary": _summary(rows)}
            print(name, label, json.dumps(per_setting[label]["summary"]), flush=True)
        out["models"][name] = per_setting
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {args.out}")


def _summary(rows: list[dict]) -> dict:
    nav = [r["navigate"] for r in rows]
    full = [r["full_map"] for r in rows]
    both = [r for r in rows if r["navigate"]["verdict"] == r["full_map"]["verdict"] == "reached"]
    overhead = sum(n["timings"]["scan"] + n["timings"]["fuse"] + n["timings"]["plan"] for n in nav)
    nav_wall = sum(n["wall_s"] for n in nav)
    per_sim_nav = nav_wall / max(sum(n["time_s"] for n in nav), 1e-9)
    per_sim_full = sum(f["wall_s"] for f in full) / max(sum(f["time_s"] for f in full), 1e-9)

    def ratio(key: str) -> float | None:
        if not both:
            return None
        return float(sum(r["navigate"][key] for r in both) / sum(r["full_map"][key] for r in both))

    return {
        "n": len(rows),
        "navigate_success": float(np.mean([n["verdict"] == "reached" for n in nav])),
        "full_map_success": float(np.mean([f["verdict"] == "reached" for f in full])),
        "both_reached": len(both),
        "distance_ratio": ratio("distance_m"),
        "time_ratio": ratio("time_s"),
        "replans_mean": float(np.mean([n["replans"] for n in nav])),
        "seen_mean": float(np.mean([n["seen"] for n in nav])),
        "overhead_s": overhead,
        "overhead_share_of_physics": overhead / max(nav_wall - overhead, 1e-9),
        "scan_s": sum(n["timings"]["scan"] for n in nav),
        "fuse_s": sum(n["timings"]["fuse"] for n in nav),
        "plan_s": sum(n["timings"]["plan"] for n in nav),
        "wall_per_sim_s_ratio": per_sim_nav / per_sim_full if math.isfinite(per_sim_full) else None,
    }


if __name__ == "__main__":
    main()
