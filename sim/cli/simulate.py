"""``roughnav simulate``: drive paths headless in MuJoCo and write their traversal verdicts.

``roughnav simulate --world W.npz --path P.geojson [--record] --out RUN/`` drives every LineString
of ``P.geojson`` (map metres) on the world, in parallel, each refined around the small obstacles
of its corridor first (:mod:`sim.local`; ``--no-local`` drives them as given), and writes into
the run folder:

- ``scene/scene.xml`` with ``scene/terrain.bin`` and ``scene/meshes/``: the scene, which
  ``python -m mujoco.viewer --mjcf=RUN/scene/scene.xml`` opens;
- ``rollouts/NNN.json``: one record per path, ``{"verdict", "time_s", "distance_m", "energy_j",
  "message", "path_index"}``;
- ``rollouts/NNN_trace.npz``: that path's trace (the arrays of :attr:`sim.rollout.Rollout.trace`);
- ``simulate.json``: the inputs, the configuration and the count of each verdict;
- with ``--record``, ``run.rrd``: a rerun recording of the world, the paths and the rollouts.

The folder is staged and appears only once complete; an existing one is replaced only with
``--force``.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import math
from pathlib import Path

from learch.errors import InputError
from sim.cli._checks import add_executor_option
from sim.cli._options import add_config_options, config_from_args
from sim.configs import WHEEL_CONTACTS, DriveConfig

logger = logging.getLogger(__name__)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``simulate`` command."""
    parser = subparsers.add_parser(
        "simulate",
        help="drive paths in MuJoCo and write traversal verdicts",
        description=(
            "Drive every LineString of a GeoJSON file on a world with the Husky-like robot, "
            "headless, and write the scene (MJCF), one JSON record and one trace per path, and "
            "optionally a rerun recording, into a new run folder."
        ),
    )
    parser.add_argument("--world", required=True, type=Path, help="world file (.npz)")
    parser.add_argument(
        "--path",
        required=True,
        type=Path,
        help="GeoJSON LineStrings in map metres, or one track (.csv of x,y rows)",
    )
    parser.add_argument("--out", required=True, type=Path, help="run folder to create")
    parser.add_argument("--record", action="store_true", help="also write a rerun run.rrd")
    parser.add_argument("--force", action="store_true", help="replace an existing run folder")
    parser.add_argument("--seed", type=int, default=0, help="scene seed (loose rocks) (0)")
    parser.add_argument(
        "--workers", type=int, default=None, help="worker processes (default: all cores)"
    )
    parser.add_argument(
        "--physics",
        choices=("fast", "reference"),
        default="fast",
        help="named settings the options below apply to: fast (the defaults shown), or "
        "reference (cylinder wheels, sensors on, control at 50 Hz: what the robot was "
        "calibrated with) (fast)",
    )
    add_executor_option(parser, "the rollouts")
    add_config_options(
        parser,
        DriveConfig,
        title="settings (DriveConfig fields; angles in degrees)",
        prefixes={"control": "", "local": "local"},
        skip=("local.vegetation",),
        choices={"physics.wheel_contact": WHEEL_CONTACTS},
    )
    parser.set_defaults(func=run)


def read_paths(path: Path, world) -> list:
    """The LineStrings of ``path`` (or its one track, for a ``.csv``) as ``(K, 2)`` float64
    arrays (metres), in file order."""
    from sim.cli._checks import read_tracks

    x0, y0, x1, y1 = world.bounds
    longest = math.hypot(x1 - x0, y1 - y0)  # no two points of the map lie farther apart
    demos = read_tracks(path, [world], max_gap_m=longest, option="--path")
    return [demo.xy for demo in demos]


def run(args: argparse.Namespace) -> int:
    """``roughnav simulate``."""
    from learch.checks import check_seed
    from learch.fileio import save_npz, write_json
    from learch.world.world import load_world
    from sim.batch import drive_batch
    from sim.cli._checks import check_workers
    from sim.cli._outputs import check_run_folder, staged_run_folder
    from sim.executors import open_executor, parse_executor
    from sim.scene import export_scene

    seed = check_seed(args.seed, "--seed")
    workers = check_workers(args.workers)
    spec = parse_executor(args.executor)
    if spec.is_cluster and workers is not None:
        raise InputError(f"--workers sizes the local process pool; --executor {spec} has its own")
    base = DriveConfig.reference() if args.physics == "reference" else DriveConfig.fast()
    config = config_from_args(args, DriveConfig, base)
    inputs = [args.world, args.path]
    check_run_folder(args.out, inputs, args.force)
    world = load_world(args.world)
    paths = read_paths(args.path, world)
    with staged_run_folder(args.out, args.force, inputs) as stage:
        logger.info("driving %d path(s) on %s", len(paths), world.world_id)
        retried: list[str] = []
        if workers is None and not spec.is_cluster:
            rollouts = drive_batch(world, paths, config, seed=seed, on_retry=_append(retried))
        else:
            with open_executor(spec, workers) as executor:
                rollouts = drive_batch(
                    world, paths, config, executor, seed=seed, on_retry=_append(retried)
                )
        (stage / "scene").mkdir()
        export_scene(
            world,
            stage / "scene",
            loose_rocks=config.loose_rocks,
            seed=seed,
            physics=config.physics,
        )
        (stage / "rollouts").mkdir()
        counts: dict[str, int] = {}
        for i, rollout in enumerate(rollouts):
            record = dict(rollout.to_json(), path_index=i)
            write_json(stage / "rollouts" / f"{i:03d}.json", record)
            save_npz(stage / "rollouts" / f"{i:03d}_trace.npz", rollout.trace, {"path_index": i})
            counts[rollout.verdict] = counts.get(rollout.verdict, 0) + 1
        summary = {
            "world": str(args.world),
            "world_id": world.world_id,
            "crs": world.crs,
            "paths": str(args.path),
            "seed": seed,
            "config": _jsonable(dataclasses.asdict(config)),
            "verdicts": counts,
            "executor": str(spec),
            "rollouts_retried": len(retried),
            "rollouts": [f"rollouts/{i:03d}.json" for i in range(len(rollouts))],
        }
        if args.record:
            _record(stage / "run.rrd", world, paths, rollouts)
            summary["recording"] = "run.rrd"
        write_json(stage / "simulate.json", summary)
    for i, rollout in enumerate(rollouts):
        print(
            f"path {i}: {rollout.verdict} after {rollout.time_s:.1f} s, "
            f"{rollout.distance_m:.1f} m, {rollout.energy_j:.0f} J"
        )
    print(f"wrote {args.out}")
    return 0


def _append(reasons: list):
    """An ``on_retry`` that keeps each retry's reason in ``reasons``."""
    return lambda _, reason: reasons.append(reason)


def _record(path: Path, world, paths, rollouts) -> None:
    try:
        from sim.record.recording import record_run
    except ImportError as exc:
        raise InputError(
            f"--record needs sim.record.recording, which cannot be imported ({exc})"
        ) from None
    from learch.world.aerial import aerial_image

    # A world's own aerial image when it stores one; else the heights, coloured, stand in.
    aerial = None if world.aerial is None else aerial_image(world)
    record_run(path, world, aerial=aerial, paths={"path": paths}, rollouts={"path": rollouts})


def _jsonable(value):
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value
