"""``roughnav navigate``: drive to a goal on what the robot senses, replanning as it goes.

``roughnav navigate --world W.npz --model M/ --start X,Y --goal X,Y --out RUN/`` runs
:func:`sim.navigate.navigate` (mast LiDAR every ``--scan-period`` s up to ``--range`` m, the
scans fused into a map of sensed entities, unknown cells priced at ``--unknown-cost`` times
the model's cost of a flat, empty cell, a replanning every ``--replan-period`` s), then, for
comparison, drives the path planned once on the model's cost of the whole map. It writes into
the run folder:

- ``navigate.json``: the inputs, the settings, both verdicts with their times and distances,
  the replans, the share of the map seen, the distance driven against the full-map plan's
  and the wall time of sensing, fusion and planning;
- ``trace.npz`` and ``full_map_trace.npz``: the two rollouts' traces;
- ``history.npz``: at each replanning the time, the pose, the known mask and the priced map
  (``t``, ``pose``, ``known``, ``cost``) and the route (``route_xy``, split by
  ``route_start``);
- with ``--record``, ``run.rrd``: the world, both drives, the known map growing and the
  route changing over time.

A start or goal outside the map, a range <= 0 or a replanning or scan period shorter than the
control period is refused (exit code 2) before anything is written.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from learch.errors import InputError


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``navigate`` command."""
    from sim.configs import FREE_SPACE, NavConfig

    d = NavConfig()
    p = subparsers.add_parser(
        "navigate",
        help="drive to a goal sensing with LiDAR and replanning on the learned cost",
        description=(
            "Navigate from --start to --goal on a world the robot does not know: scan with the "
            "mast LiDAR, fuse the scans into sensed entities, price them with the learned cost "
            "(unknown cells by a prior), replan from the current pose and drive; then drive the "
            "plan made once on the whole map, for comparison."
        ),
    )
    p.add_argument("--world", required=True, type=Path, help="world file (.npz)")
    p.add_argument("--model", required=True, type=Path, help="cost model folder")
    p.add_argument("--start", required=True, help="start X,Y in map metres")
    p.add_argument("--goal", required=True, help="goal X,Y in map metres")
    p.add_argument("--out", required=True, type=Path, help="run folder to create")
    p.add_argument(
        "--scan-period",
        type=float,
        default=d.scan_period,
        help=f"seconds between LiDAR scans ({d.scan_period:g})",
    )
    p.add_argument(
        "--replan-period",
        type=float,
        default=d.replan_period,
        help=f"seconds between replannings ({d.replan_period:g})",
    )
    p.add_argument(
        "--range", type=float, default=d.sensor_range, help=f"LiDAR range, m ({d.sensor_range:g})"
    )
    p.add_argument(
        "--unknown-cost",
        type=float,
        default=d.unknown_cost,
        help=(
            "cost of an unknown cell, times the model's cost of a flat, empty cell "
            f"({d.unknown_cost:g})"
        ),
    )
    p.add_argument(
        "--free-space",
        choices=FREE_SPACE,
        default=d.free_space,
        help=(
            "what a ray that met nothing over a pixel says of the ground there: carve, that it "
            f"lies below the ray (a rim's hidden drop reads as a drop); ignore ({d.free_space})"
        ),
    )
    p.add_argument(
        "--lethal-slope",
        type=_degrees_or_none,
        metavar="DEG|none",
        default=d.lethal_slope,
        help=(
            "sensed slope, degrees, above which a cell is impassable whatever the learned cost "
            f"says; none for no such limit ({_shown(d.lethal_slope)})"
        ),
    )
    p.add_argument("--seed", type=int, default=0, help="LiDAR and scene seed (0)")
    p.add_argument("--no-compare", action="store_true", help="skip the full-map rollout")
    p.add_argument("--record", action="store_true", help="also write a rerun run.rrd")
    p.add_argument("--force", action="store_true", help="replace an existing run folder")
    p.set_defaults(func=run)


def _config(args: argparse.Namespace):
    from sim.configs import NavConfig

    for name, option in (
        ("scan_period", "--scan-period"),
        ("replan_period", "--replan-period"),
        ("range", "--range"),
        ("unknown_cost", "--unknown-cost"),
    ):
        value = getattr(args, name)
        if not (math.isfinite(value) and value > 0):
            raise InputError(f"{option} must be a finite number > 0, got {value:g}")
    if args.lethal_slope is not None and not 0 < args.lethal_slope < 90:
        raise InputError(
            f"--lethal-slope must be degrees in (0, 90) or none, got {args.lethal_slope:g}"
        )
    return NavConfig(
        scan_period=args.scan_period,
        replan_period=args.replan_period,
        sensor_range=args.range,
        unknown_cost=args.unknown_cost,
        free_space=args.free_space,
        lethal_slope=args.lethal_slope,
    )


def _degrees_or_none(text: str) -> float | None:
    if text.strip().lower() == "none":
        return None
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected degrees or none, got {text!r}") from None


def _shown(value: float | None) -> str:
    return "none" if value is None else f"{value:g}"


def _inside(world, xy, option: str) -> None:
    xmin, ymin, xmax, ymax = world.bounds
    if not (xmin <= xy[0] < xmax and ymin <= xy[1] < ymax):
        raise InputError(
            f"{option} {xy[0]:g},{xy[1]:g} lies outside the map: x must be in [{xmin:g}, "
            f"{xmax:g}) and y in [{ymin:g}, {ymax:g}) m"
        )


def run(args: argparse.Namespace) -> int:
    """``roughnav navigate``."""
    import numpy as np

    from learch.checks import check_seed
    from learch.fileio import save_npz, write_json
    from learch.learning.costmodel import CostModel
    from learch.world.world import load_world
    from sim.cli._checks import parse_xy
    from sim.cli._outputs import check_run_folder, staged_run_folder
    from sim.configs import DriveConfig
    from sim.navigate import full_map_plan, navigate

    start = parse_xy(args.start, "--start")
    goal = parse_xy(args.goal, "--goal")
    seed = check_seed(args.seed, "--seed")
    config = _config(args)
    drive_config = DriveConfig()
    config.check_rates(drive_config)
    inputs = [args.world, args.model]
    check_run_folder(args.out, inputs, args.force)
    world = load_world(args.world)
    _inside(world, start, "--start")
    _inside(world, goal, "--goal")
    model = CostModel.load(args.model)
    with staged_run_folder(args.out, args.force, inputs) as stage:
        result = navigate(world, model, start, goal, config, drive_config, seed=seed)
        nav = result.rollout
        summary = {
            "world": str(args.world),
            "world_id": world.world_id,
            "model": str(args.model),
            "start": list(start),
            "goal": list(goal),
            "seed": seed,
            "config": {
                "scan_period_s": config.scan_period,
                "replan_period_s": config.replan_period,
                "sensor_range_m": config.sensor_range,
                "unknown_cost": config.unknown_cost,
                "free_space": config.free_space,
                "lethal_slope_deg": config.lethal_slope,
            },
            "navigation": result.to_json(),
        }
        save_npz(stage / "trace.npz", nav.trace, {"what": "navigation"})
        routes = list(result.history["route"])
        history = {k: v for k, v in result.history.items() if k != "route"}
        history["route_xy"] = np.concatenate(routes) if routes else np.zeros((0, 2))
        history["route_start"] = np.cumsum([0] + [len(r) for r in routes])[:-1]
        save_npz(stage / "history.npz", history, {"what": "navigation history"})
        full = None
        if not args.no_compare:
            from sim.rollout import drive

            full = drive(world, full_map_plan(world, model, start, goal), drive_config, seed=seed)
            save_npz(stage / "full_map_trace.npz", full.trace, {"what": "full-map plan"})
            summary["full_map"] = full.to_json()
            summary["distance_ratio"] = (
                nav.distance_m / full.distance_m if full.distance_m > 0 else None
            )
        if args.record:
            _record(stage / "run.rrd", world, result, full, model.cell_size)
            summary["recording"] = "run.rrd"
        write_json(stage / "navigate.json", summary)
    print(
        f"navigation: {nav.verdict} after {nav.time_s:.1f} s, {nav.distance_m:.1f} m; "
        f"{result.replans} replans, {result.scans} scans, {result.seen:.0%} of the map seen"
    )
    if full is not None:
        ratio = summary["distance_ratio"]
        print(
            f"full-map plan: {full.verdict} after {full.time_s:.1f} s, {full.distance_m:.1f} m"
            + ("" if ratio is None else f" (navigation drove {ratio:.2f}x)")
        )
    print(f"wrote {args.out}")
    return 0


def _record(path: Path, world, result, full, cell_size: float) -> None:
    try:
        from sim.record.recording import record_run
    except ImportError as exc:
        raise InputError(
            f"--record needs sim.record.recording, which cannot be imported ({exc})"
        ) from None
    rollouts = {"navigate": [result.rollout]}
    if full is not None:
        rollouts["full-map"] = [full]
    record_run(path, world, cell_size=cell_size, rollouts=rollouts, navigation=result.history)
