"""``roughnav demos generate``: expert demonstrations on one or more worlds, as GeoJSON.

``--n`` is the total number of demonstrations, shared evenly over the worlds in the order given
(the first worlds take one more when it does not divide). Each world gets its own seed, drawn
from ``--seed`` by ``numpy.random.SeedSequence``, so the same command writes the same file.
``--noise none`` plans exact optima of the hidden true cost; ``--noise human`` adds the seeded,
human-like imperfection of :class:`learch.demonstrations.expert.ExpertNoise` with its defaults.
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


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``demos`` command group."""
    parser = subparsers.add_parser(
        "demos", help="generate expert demonstrations", description="Expert demonstrations."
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
    add_output_options(
        gen,
        required=True,
        type=Path,
        metavar="D.geojson",
        help="output file",
        force_help="replace an existing output file",
    )
    gen.set_defaults(func=generate)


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
