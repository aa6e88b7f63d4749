"""``roughnav scan``: a simulated LiDAR scan of a world, written as a LAS 1.4 point cloud.

- ``scan --world W.npz --survey --out CLOUD.las [--density 20] [--seed 0]``: an aerial survey of
  the whole map (:func:`sim.lidar.survey`);
- ``scan --world W.npz --along P.geojson --out CLOUD.las [--seed 0]``: a mast on the robot,
  scanning at stations along the paths of a GeoJSON file (:func:`sim.lidar.along`).

``--noise`` (range noise, m) and ``--dropout`` apply to both. The cloud carries the world's CRS
and each return's hit class (the LAS mapping is in :mod:`learch.terrain.pointcloud`).
"""

from __future__ import annotations

import argparse
import math
import sys

from sim.cli._outputs import add_output_options, check_output_file


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``scan`` command to the top-level CLI."""
    from sim.configs import LidarConfig

    d = LidarConfig()
    scan = subparsers.add_parser("scan", help="simulated LiDAR scan of a world, as a LAS file")
    scan.add_argument("--world", required=True, help="world file (.npz)")
    mode = scan.add_mutually_exclusive_group(required=True)
    mode.add_argument("--survey", action="store_true", help="aerial survey of the whole map")
    mode.add_argument("--along", default=None, metavar="P.geojson", help="scan along these paths")
    scan.add_argument(
        "--density", type=float, default=d.density, help=f"survey returns per m^2 ({d.density:g})"
    )
    scan.add_argument(
        "--altitude", type=float, default=d.altitude, help=f"survey height, m ({d.altitude:g})"
    )
    scan.add_argument(
        "--noise", type=float, default=d.range_noise, help=f"range noise, m ({d.range_noise:g})"
    )
    scan.add_argument(
        "--dropout", type=float, default=d.dropout, help=f"share of lost returns ({d.dropout:g})"
    )
    scan.add_argument(
        "--spacing",
        type=float,
        default=d.station_spacing,
        help=f"distance between stations along a path, m ({d.station_spacing:g})",
    )
    scan.add_argument("--seed", type=int, default=d.seed, help=f"random seed ({d.seed})")
    add_output_options(scan, required=True, help="point cloud to write (.las)")
    scan.set_defaults(func=run_scan)


def run_scan(args: argparse.Namespace) -> int:
    """``roughnav scan``."""
    from learch.checks import check_seed
    from learch.terrain.pointcloud import save_las
    from learch.world.world import load_world
    from sim.configs import LidarConfig
    from sim.lidar import along, survey

    inputs = (args.world,) if args.along is None else (args.world, args.along)
    check_output_file(args.out, inputs, args.force)
    seed = check_seed(args.seed)
    for name in ("density", "altitude", "noise", "dropout", "spacing"):
        if not math.isfinite(getattr(args, name)):
            from learch.errors import InputError

            raise InputError(f"--{name} must be finite, got {getattr(args, name)}")
    config = LidarConfig(
        density=args.density,
        altitude=args.altitude,
        range_noise=args.noise,
        dropout=args.dropout,
        station_spacing=args.spacing,
        seed=seed,
    )
    world = load_world(args.world)
    if args.survey:
        cloud = survey(world, config)
    else:
        from learch.demonstrations.tracks import load_geojson

        demos = load_geojson(args.along, world)
        cloud = along(world, [d.xy for d in demos], config)
    save_las(cloud, args.out)
    mode = "survey" if args.survey else f"along {args.along}"
    print(f"wrote {args.out}: {len(cloud)} returns of {world.world_id} ({mode})", file=sys.stdout)
    return 0
