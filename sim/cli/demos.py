"""``roughnav demos generate|import|export``: demonstrations as GeoJSON, planned or from GPS.

``generate``: expert demonstrations on one or more worlds.

``--n`` is the total number of demonstrations, shared evenly over the worlds in the order given
(the first worlds take one more when it does not divide). Each world gets its own seed, drawn
from ``--seed`` by ``numpy.random.SeedSequence``, so the same command writes the same file.
``--noise none`` plans exact optima of the hidden true cost; ``--noise human`` adds the seeded,
human-like imperfection of :class:`learch.demonstrations.expert.ExpertNoise` with its defaults.

``import``: GPS tracks (GPX files) as demonstrations on one georeferenced world, split at time
and distance gaps (:func:`learch.demonstrations.gpx.load_gpx`); the summary of what was read,
split and dropped goes to stdout. ``export``: demonstrations on one world as a GPX file
(:func:`learch.demonstrations.gpx.save_gpx`). Both need the world's CRS and the ``geo`` extra.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from sim.cli._options import add_truth_options, truth_from_args
from sim.cli._outputs import add_output_options

log = logging.getLogger(__name__)

GENERATE_HELP = """\
Plan expert demonstrations on the hidden true cost of one or more worlds and write them as a
GeoJSON FeatureCollection of LineStrings in map metres.

--n is the total, shared evenly over the worlds in the order given (the first worlds take one
more when it does not divide). Each world gets its own seed drawn from --seed, so the same
command writes the same file. --noise none plans exact optima of the true cost; --noise human
adds seeded, human-like imperfection (noisy route choice, small detours, smoothing).
"""

IMPORT_HELP = """\
Read the track points of GPX files (latitude, longitude and time; waypoints and routes are not
read) as demonstrations on one world, and write them as GeoJSON in the world's map metres.

The world must carry a projected CRS in metres (its crs, e.g. EPSG:32614 from a georeferenced
DEM); the points are projected into it and must all lie inside the map. Each track segment is
split between points more than --max-gap-s apart in time or --max-gap-m apart in space; pieces
of fewer than 2 distinct points are dropped. Point times (UTC) are kept in each feature's
"times" property. What was read, split and dropped is printed. Needs the geo extra:
pip install 'roughnav[geo]'.
"""

EXPORT_HELP = """\
Write demonstrations on one world (GeoJSON, or one CSV track) as a GPX file: one track per
demonstration, its points projected from the world's CRS back to latitude and longitude, with
their times when the demonstrations have them. Needs the geo extra: pip install 'roughnav[geo]'.
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``demos`` command group."""
    parser = subparsers.add_parser(
        "demos",
        help="generate, import and export demonstrations",
        description="Demonstrations: planned by the expert, or imported from and exported to GPS.",
    )
    actions = parser.add_subparsers(dest="demos_command", metavar="ACTION", required=True)
    gen = actions.add_parser(
        "generate",
        help="plan expert demonstrations on the hidden true cost of worlds",
        description=GENERATE_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    gen.add_argument(
        "--world", action="append", required=True, type=Path, metavar="W.npz", help="a world file"
    )
    from learch.checks import MAX_DEMOS

    gen.add_argument(
        "--n", type=int, default=100, help=f"total demonstrations, 1 to {MAX_DEMOS} (default 100)"
    )
    gen.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    gen.add_argument(
        "--cell-size", type=float, default=4.0, metavar="M", help="cell edge, m (default 4)"
    )
    gen.add_argument(
        "--min-separation",
        type=float,
        default=100.0,
        metavar="M",
        help="least straight-line distance from start to goal, m (default 100)",
    )
    gen.add_argument(
        "--noise",
        choices=("none", "human"),
        default="none",
        help="none: exact optima of the true cost; human: seeded human-like imperfection",
    )
    add_truth_options(gen)
    _add_output(gen, "D.geojson")
    gen.set_defaults(func=generate)
    _register_import(actions)
    _register_export(actions)


def _add_output(parser: argparse.ArgumentParser, metavar: str) -> None:
    """The required output file and ``--force`` of every demos action."""
    add_output_options(
        parser,
        required=True,
        type=Path,
        metavar=metavar,
        help="output file",
        force_help="replace an existing output file",
    )


def _register_import(actions: argparse._SubParsersAction) -> None:
    imp = actions.add_parser(
        "import",
        help="read GPS tracks (GPX) as demonstrations on a georeferenced world",
        description=IMPORT_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    imp.add_argument("tracks", nargs="+", type=Path, metavar="TRACK.gpx", help="GPX files")
    imp.add_argument(
        "--world", required=True, type=Path, metavar="W.npz", help="the world, with a crs"
    )
    imp.add_argument(
        "--cell-size",
        type=float,
        default=4.0,
        metavar="M",
        help="cell edge of the grid the tracks will be learned on, m (default 4)",
    )
    imp.add_argument(
        "--max-gap-s",
        type=float,
        default=None,
        metavar="S",
        help="split where consecutive points are more than S seconds apart (default 30; inf: "
        "never)",
    )
    imp.add_argument(
        "--max-gap-m",
        type=float,
        default=None,
        metavar="M",
        help="split where consecutive points are more than M metres apart (default: 3 cell "
        "diagonals, the continuity limit of every imported track)",
    )
    _add_output(imp, "D.geojson")
    imp.set_defaults(func=import_tracks)


def _register_export(actions: argparse._SubParsersAction) -> None:
    exp = actions.add_parser(
        "export",
        help="write demonstrations as GPS tracks (GPX)",
        description=EXPORT_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    exp.add_argument(
        "demos", type=Path, metavar="D.geojson", help="demonstrations (GeoJSON, or a .csv track)"
    )
    exp.add_argument(
        "--world", required=True, type=Path, metavar="W.npz", help="their world, with a crs"
    )
    exp.add_argument(
        "--format", choices=("gpx",), default="gpx", help="the output format (default gpx)"
    )
    _add_output(exp, "T.gpx")
    exp.set_defaults(func=export_tracks)


def _georeferenced(path: Path):
    """The world at ``path``, refused (naming the file) unless it has a projected CRS."""
    from learch.demonstrations.gpx import world_crs
    from learch.errors import InputError
    from learch.world.world import load_world

    world = load_world(path)
    try:
        world_crs(world)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    return world


def _one_crs(worlds) -> str | None:
    """The CRS the worlds share (None for plain map metres); worlds on several are refused."""
    from learch.errors import InputError

    found = sorted({w.crs for w in worlds}, key=str)
    if len(found) > 1:
        raise InputError(
            f"--world: the worlds lie on different CRSs ({', '.join(map(str, found))}); one "
            "GeoJSON file holds coordinates on one"
        )
    return found[0] if found else None


def generate(args: argparse.Namespace) -> int:
    """Run ``roughnav demos generate``."""
    import numpy as np

    from learch.checks import MAX_DEMOS, check_count, check_seed, check_unique_ids
    from learch.demonstrations.expert import ExpertNoise, generate_demos
    from learch.demonstrations.tracks import save_geojson
    from learch.world.world import load_world
    from sim.cli._checks import progress
    from sim.cli._outputs import check_output_file

    seed = check_seed(args.seed, "--seed")
    n = check_count(args.n, "--n", limit=MAX_DEMOS)
    out = check_output_file(args.out, args.world, args.force)
    truth = truth_from_args(args)
    worlds = [load_world(path) for path in args.world]
    check_unique_ids([w.world_id for w in worlds], "--world", args.world)
    crs = _one_crs(worlds)
    counts = [n // len(worlds) + (i < n % len(worlds)) for i in range(len(worlds))]
    seeds = np.random.SeedSequence(seed).spawn(len(worlds))
    noise = ExpertNoise() if args.noise == "human" else None
    demos = []
    for world, count, seed in progress(
        list(zip(worlds, counts, seeds, strict=True)), "worlds", total=len(worlds)
    ):
        if count == 0:
            continue
        demos += generate_demos(
            world,
            count,
            np.random.default_rng(seed),
            args.cell_size,
            noise=noise,
            min_separation_m=args.min_separation,
            truth=truth,
        )
        log.info("%s: %d demonstrations", world.world_id, count)
    save_geojson(demos, out, crs=crs)
    print(f"wrote {len(demos)} demonstrations on {len(worlds)} world(s) to {out}")
    return 0


def import_tracks(args: argparse.Namespace) -> int:
    """Run ``roughnav demos import``."""
    from learch.demonstrations.gpx import check_gaps, load_gpx
    from learch.demonstrations.tracks import save_geojson
    from sim.cli._outputs import check_output_file

    gaps = {} if args.max_gap_s is None else {"max_gap_s": args.max_gap_s}
    check_gaps(args.cell_size, max_gap_m=args.max_gap_m, **gaps)
    out = check_output_file(args.out, [*args.tracks, args.world], args.force)
    world = _georeferenced(args.world)
    demos, summary = load_gpx(
        args.tracks, world, cell_size=args.cell_size, max_gap_m=args.max_gap_m, **gaps
    )
    save_geojson(demos, out, crs=world.crs)
    for line in summary.lines():
        print(line)
    print(f"wrote {len(demos)} demonstrations on world {world.world_id!r} to {out}")
    return 0


def export_tracks(args: argparse.Namespace) -> int:
    """Run ``roughnav demos export``."""
    import math

    from learch.demonstrations.gpx import save_gpx
    from sim.cli._checks import read_tracks
    from sim.cli._outputs import check_output_file

    out = check_output_file(args.out, [args.demos, args.world], args.force)
    world = _georeferenced(args.world)
    # Export keeps what the file holds: inside the map, with no continuity limit.
    demos = read_tracks(args.demos, [world], max_gap_m=math.inf, option="demos")
    save_gpx(demos, world, out)
    timed = sum(d.times is not None for d in demos)
    print(
        f"wrote {len(demos)} tracks ({timed} with times, "
        f"{sum(len(d.xy) for d in demos)} points) on world {world.world_id!r} to {out}"
    )
    return 0
