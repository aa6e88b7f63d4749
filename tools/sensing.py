"""How well annotations sensed from a simulated LiDAR survey match the ground truth's.

On held-out generated ``mixed`` worlds (seeds from 9001 on, never used for training), each world
is survey-scanned (:func:`sim.lidar.survey`) at every ``--density`` x ``--noise`` pair, coded by
:func:`learch.terrain.sensed.annotate_cloud`, and compared with
:func:`learch.terrain.annotate.annotate` of the same world (both with the ``cell`` slope coding,
so the planes compared are the fitted ones):

- ``normal_error_deg``: median angle between the sensed and true ground-plane normals over the
  cells with enough points;
- ``center_error_m``, ``radius_error``: median distance between the sensed and true rubble
  sphere centres, and median relative radius error, on the cells both code as rubble that hold
  the centre of a rock of base radius >= 0.3 m; ``rubble_found`` is the share of such cells
  sensed as rubble at all;
- ``class_accuracy``: share of the above-ground returns of rocks and plants (by their hit
  class, which the fit never reads) labelled rubble and vegetation rightly;
  ``class_balanced_accuracy``: the mean of the two classes' shares (rocks are far fewer);
  ``cell_rubble_accuracy``: share of cells whose rubble flag agrees with the truth's;
- ``vegetation_error``: median absolute error of the cells' vegetation density;
- ``enough_points``: share of cells that are not sparse;
- ``scan_s``, ``fit_s``: seconds to scan and to fit.

Run: ``python tools/sensing.py [--seeds 2] [--size 100] [--densities 5 10 20 40]
[--noises 0.02 0.05] [--out tools/bench/results/sensing.json] [--figure PNG]``; it prints one
row per setting and writes JSON (``--plot JSON --figure PNG`` redraws the figure from one).

``--mast K`` measures the mast LiDAR instead (:func:`sim.lidar.along`, the default
:class:`sim.configs.LidarConfig` at each ``--noises``): on each held-out world, ``K`` paths
planned on the calibrated true cost between seeded cells at least half the map apart are
scanned from the robot's mast, and the same metrics are taken over the cells with enough points
(``enough_points`` is then the share of the map's cells the mast saw well enough), with
``returns_per_m2`` the mean returns per square metre of those cells.
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import time
from pathlib import Path

from learch.numerics import pin_at_startup

pin_at_startup()  # the CLI's numeric kernels, set before numpy loads (learch.numerics)

import numpy as np

from learch.fileio import write_json
from learch.grid import inside, xy_to_cells
from learch.terrain.annotate import annotate
from learch.terrain.pointcloud import HIT_PLANT, HIT_ROCK
from learch.terrain.sensed import LABEL_GROUND, LABEL_RUBBLE, LABEL_VEGETATION, annotate_cloud
from learch.world.generate import generate_world
from sim.configs import LidarConfig
from sim.lidar import along, survey

HELD_OUT_SEED = 9001
BIG_ROCK = 0.3
"""Base radius (m) from which a rock's cell counts in the sphere errors."""


def _commit() -> str:
    try:
        done = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True
        )
        return done.stdout.strip() or "unknown"
    except OSError:
        return "unknown"


def mast_paths(world, n: int, seed: int, cell_size: float = 4.0) -> list[np.ndarray]:
    """``n`` paths (world metres) planned on the calibrated true cost between seeded passable
    cells at least half the map's edge apart."""
    from learch.errors import NoPathError
    from learch.planning.planner import cells_to_polyline, plan
    from learch.terrain.truecost import true_cost

    cost = true_cost(world, cell_size)
    rng = np.random.default_rng(seed)
    free = np.argwhere(np.isfinite(cost))
    paths: list[np.ndarray] = []
    while len(paths) < n:
        a, b = free[rng.integers(len(free), size=2)]
        if np.hypot(*(a - b)) * cell_size < 0.5 * cost.shape[0] * cell_size:
            continue
        try:
            cells, _ = plan(cost, a, b, cell_size)
        except NoPathError:  # none between them: draw again
            continue
        paths.append(cells_to_polyline(cells, cell_size, world.origin))
    return paths


def measure(
    world, density: float, noise: float, seed: int, cell_size: float = 4.0, mast: int = 0
) -> dict:
    """The metrics of the module docstring for one world and one scan setting (``mast``: the
    number of mast paths, 0 for the aerial survey)."""
    start = time.perf_counter()
    if mast:
        cloud = along(
            world, mast_paths(world, mast, seed), LidarConfig(range_noise=noise, seed=seed)
        )
    else:
        cloud = survey(world, LidarConfig(density=density, range_noise=noise, seed=seed))
    scan_s = time.perf_counter() - start
    start = time.perf_counter()
    sensed, report = annotate_cloud(cloud, world, cell_size, slope_scale="cell")
    fit_s = time.perf_counter() - start
    truth = annotate(world, cell_size, slope_scale="cell")

    ok = ~report.sparse
    cos = np.clip(np.sum(sensed.plane_normal * truth.plane_normal, axis=-1), -1.0, 1.0)
    normal_error = np.degrees(np.arccos(cos))[ok]

    cells = xy_to_cells(world.rock_xy[world.rock_radius >= BIG_ROCK], cell_size, world.origin)
    cells = cells[inside(cells, truth.shape)]
    big = np.zeros(truth.shape, bool)
    big[cells[:, 0], cells[:, 1]] = True
    big &= truth.rubble > 0
    both = big & (sensed.rubble > 0)
    centre = np.linalg.norm(sensed.rubble_center - truth.rubble_center, axis=-1)[both]
    radius = np.abs(sensed.rubble_radius - truth.rubble_radius)[both] / truth.rubble_radius[both]

    hit, label = report.cloud.hit, report.label
    rock = (hit == HIT_ROCK) & (label != LABEL_GROUND)
    plant = (hit == HIT_PLANT) & (label != LABEL_GROUND)
    right = np.sum(label[rock] == LABEL_RUBBLE) + np.sum(label[plant] == LABEL_VEGETATION)

    def median(a):
        return float(np.median(a)) if a.size else None

    return {
        "points": len(report.cloud),
        "normal_error_deg": median(normal_error),
        "center_error_m": median(centre),
        "radius_error": median(radius),
        "rubble_cells_with_big_rock": int(big.sum()),
        "rubble_found": float(both.sum() / big.sum()) if big.any() else None,
        "class_accuracy": float(right / max(rock.sum() + plant.sum(), 1)),
        "class_balanced_accuracy": float(
            (np.mean(label[rock] == LABEL_RUBBLE) + np.mean(label[plant] == LABEL_VEGETATION)) / 2
        )
        if rock.any() and plant.any()
        else None,
        "cell_rubble_accuracy": float(np.mean(sensed.rubble == truth.rubble)),
        "vegetation_error": median(np.abs(sensed.vegetation - truth.vegetation)[ok]),
        "enough_points": float(ok.mean()),
        "returns_per_m2": float(report.points[ok].mean() / cell_size**2) if ok.any() else None,
        "scan_s": scan_s,
        "fit_s": fit_s,
    }


PANELS = (
    ("normal_error_deg", "ground normal error (deg)", 2.0),
    ("center_error_m", "rubble centre error (m)", 0.25),
    ("radius_error", "rubble radius error (fraction)", 0.2),
    ("class_accuracy", "rubble/vegetation accuracy", 0.9),
)


def figure(rows: list[dict], path: str) -> None:
    """Each metric of :data:`PANELS` against the density, one line per noise; targets dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(PANELS), figsize=(4 * len(PANELS), 3.2))
    for ax, (key, title, target) in zip(axes, PANELS, strict=True):
        for noise in sorted({r["noise"] for r in rows}):
            mine = [r for r in rows if r["noise"] == noise and r[key] is not None]
            ax.plot(
                [r["density"] for r in mine],
                [r[key] for r in mine],
                "o-",
                label=f"noise {noise:g} m",
            )
        ax.axhline(target, color="grey", linestyle="--", linewidth=1)
        ax.set_xscale("log")
        densities = sorted({r["density"] for r in rows})
        ax.set_xticks(densities, [f"{d:g}" for d in densities])
        ax.minorticks_off()
        ax.set_xlabel("survey density (returns/m$^2$)")
        ax.set_title(title, fontsize=10)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=2, help="held-out worlds (2)")
    parser.add_argument("--size", type=float, default=100.0, help="map edge, m (100)")
    parser.add_argument("--densities", type=float, nargs="+", default=[5.0, 10.0, 20.0, 40.0])
    parser.add_argument("--noises", type=float, nargs="+", default=[0.02, 0.05])
    parser.add_argument("--out", default="tools/bench/results/sensing.json")
    parser.add_argument("--figure", default=None, help="also draw the metrics to this PNG")
    parser.add_argument(
        "--plot", default=None, metavar="JSON", help="only draw --figure from a written JSON"
    )
    parser.add_argument(
        "--mast", type=int, default=0, metavar="K", help="scan K paths a world from the mast"
    )
    args = parser.parse_args(argv)
    if args.plot is not None:
        from learch.fileio import read_json

        figure(read_json(args.plot)["rows"], args.figure or "sensing.png")
        return 0
    worlds = [generate_world(HELD_OUT_SEED + i, args.size, "mixed") for i in range(args.seeds)]
    rows = []
    keys = ("normal_error_deg", "center_error_m", "radius_error", "class_accuracy")
    keys += ("class_balanced_accuracy",)
    keys += ("cell_rubble_accuracy", "enough_points", "returns_per_m2")
    for density in [None] if args.mast else args.densities:
        for noise in args.noises:
            runs = [
                measure(w, density, noise, seed=i, mast=args.mast) for i, w in enumerate(worlds)
            ]
            row = {"density": density, "noise": noise, "worlds": [w.world_id for w in worlds]}
            if args.mast:
                row["scan"] = f"mast, {args.mast} paths a world"
            for key in runs[0]:
                values = [r[key] for r in runs if r[key] is not None]
                row[key] = float(np.mean(values)) if values else None
            rows.append(row)
            shown = "  ".join(f"{k} {row[k]:.3f}" if row[k] is not None else f"{k} -" for k in keys)
            what = f"mast ({args.mast} paths)" if args.mast else f"density {density:g}/m2"
            print(f"{what} noise {noise:g} m: {shown}", flush=True)
    write_json(
        Path(args.out),
        {
            "tool": "tools/sensing.py",
            "commit": _commit(),
            "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
            "size_m": args.size,
            "cell_size_m": 4.0,
            "rows": rows,
            "targets": {
                "normal_error_deg": 2.0,
                "center_error_m": 0.25,
                "radius_error": 0.2,
                "class_accuracy": 0.9,
            },
        },
    )
    print(f"wrote {args.out}")
    if args.figure and not args.mast:
        figure(rows, args.figure)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
