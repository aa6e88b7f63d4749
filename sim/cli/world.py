"""``roughnav world generate|import|show|annotate|realize``: make, import, look at and annotate
worlds, and realise annotated maps.

- ``generate --seed S [--size 200] [--kind mixed] [--resolution 0.5] --out W.npz``
- ``import FILE --resolution 0.5 [--vertical-scale M] [--pixel-size M] [--origin X,Y]
  [--crop-to H] [--nodata refuse|fill] [--aerial IMAGE] [--window XMIN,YMIN,XMAX,YMAX] --out
  W.npz``: a GeoTIFF (or a geographic ``.npz``) gives its pixel size, origin and CRS (printed
  in the summary line); ``--window`` imports a rectangle of it; see :mod:`learch.world.dem`.
- ``show W.npz --out W.png [--cell-size 4] [--slope-scale robot]``: the aerial image (the
  world's own when it stores one, else a render) and the
  annotation layers (vegetation density, rubble, slope coded at ``--slope-scale``) side by
  side.
- ``annotate W.npz --out A.npz [--cell-size 4] [--slope-scale robot] [--cloud CLOUD.las]``:
  the annotations of a world (``learch.terrain.annotate``), as an annotations file; with
  ``--cloud``, sensed from a LiDAR point cloud instead (``learch.terrain.sensed``).
- ``realize --world BARE.npz (--annotations A.npz|A.geojson | --layer CODE=FILE ...) --seed S
  [--cell-size H] --out W.npz``: rocks, plants and grass placed on a world so that it codes as
  the annotated map (``learch.world.realize``); its own rocks, plants and grass are replaced.

Every output is written atomically: a failed command leaves no file behind. An output that is
the input, or a file that exists, is refused (the latter unless ``--force`` is given).
"""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path

from learch.checks import check_seed
from learch.errors import InputError
from sim.cli._checks import native_stderr, parse_xy
from sim.cli._outputs import add_output_options, check_output_file

FORCE_HELP = "replace an existing output file"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``world`` command group to the top-level CLI."""
    from learch.names import WORLD_KINDS
    from learch.world.geotiff import NODATA_POLICIES

    world = subparsers.add_parser("world", help="generate, import and show worlds")
    commands = world.add_subparsers(dest="world_command", metavar="ACTION", required=True)

    gen = commands.add_parser("generate", help="generate a procedural world")
    gen.add_argument("--seed", type=int, required=True, help="random seed (integer >= 0)")
    gen.add_argument("--size", type=float, default=200.0, help="map edge in metres (200)")
    gen.add_argument("--kind", choices=WORLD_KINDS, default="mixed", help="preset (mixed)")
    gen.add_argument("--resolution", type=float, default=0.5, help="sample spacing, m (0.5)")
    add_output_options(gen, required=True, help="world file to write (.npz)", force_help=FORCE_HELP)
    gen.set_defaults(func=run_generate)

    imp = commands.add_parser("import", help="import a DEM (.npz, GeoTIFF) or a PNG/TIFF heightmap")
    imp.add_argument("file", help="DEM .npz or GeoTIFF, or 8/16-bit .png/.tif/.tiff heightmap")
    imp.add_argument("--resolution", type=float, default=0.5, help="world sample spacing, m")
    imp.add_argument("--vertical-scale", type=float, default=None, help="metres per pixel unit (1)")
    imp.add_argument(
        "--pixel-size",
        type=float,
        default=None,
        help="source metres per pixel: from an .npz DEM or a GeoTIFF's georeference by "
        "default (must agree with it); required for an image",
    )
    imp.add_argument(
        "--origin",
        default=None,
        help="south-west corner X,Y in metres: a GeoTIFF's own (must agree with it), else 0,0",
    )
    imp.add_argument(
        "--nodata",
        choices=NODATA_POLICIES,
        default="refuse",
        help="nodata (and NaN) samples: refuse the file, or fill them from the nearest valid "
        "ones (refuse)",
    )
    imp.add_argument(
        "--aerial",
        default=None,
        metavar="IMAGE",
        help="aerial image to store in the world: a GeoTIFF on the DEM's CRS covering it, or "
        "a PNG/JPEG of the DEM's extent",
    )
    imp.add_argument("--id", default=None, help="world id (default: the file name)")
    imp.add_argument(
        "--crop-to",
        type=float,
        default=None,
        metavar="H",
        help="crop the east and north edges to a whole number of H-metre cells",
    )
    imp.add_argument(
        "--window",
        default=None,
        metavar="XMIN,YMIN,XMAX,YMAX",
        help="import this rectangle only, in the world's metres (its CRS after any projection "
        "to UTM, else from --origin); the source is cropped before it is resampled",
    )
    add_output_options(imp, required=True, help="world file to write (.npz)", force_help=FORCE_HELP)
    imp.set_defaults(func=run_import)

    show = commands.add_parser("show", help="draw a world's aerial image and annotations")
    show.add_argument("world", help="world file (.npz)")
    _add_coding_options(show)
    add_output_options(show, required=True, help="PNG file to write", force_help=FORCE_HELP)
    show.set_defaults(func=run_show)
    _register_annotate(commands)
    _register_realize(commands)


def _summary(world, out: str) -> str:
    from learch.world.geotiff import crs_label

    rows, cols = world.shape
    text = (
        f"wrote {out}: {world.world_id}, {cols} x {rows} samples of {world.resolution:g} m, "
        f"{len(world.rock_xy)} rocks, {len(world.plant_xy)} plants"
    )
    if world.crs is not None:
        x0, y0 = world.origin
        text += f", crs {crs_label(world.crs)}, south-west corner ({x0:.10g}, {y0:.10g})"
    if world.aerial is not None:
        text += f", aerial image {world.aerial.shape[1]} x {world.aerial.shape[0]}"
    return text


def run_generate(args: argparse.Namespace) -> int:
    """``roughnav world generate``."""
    from learch.world.generate import generate_world
    from learch.world.world import save_world

    seed = check_seed(args.seed, "--seed")
    check_output_file(args.out, (), args.force)
    world = generate_world(seed, size_m=args.size, kind=args.kind, resolution=args.resolution)
    save_world(world, args.out)
    print(_summary(world, args.out), file=sys.stdout)
    return 0


def run_import(args: argparse.Namespace) -> int:
    """``roughnav world import``."""
    from learch.world.dem import import_heightmap
    from learch.world.world import save_world

    origin = None if args.origin is None else parse_xy(args.origin, "--origin")
    window = None
    if args.window is not None:
        try:
            window = tuple(float(v) for v in args.window.split(","))
        except ValueError:
            window = ()
        if len(window) != 4:
            raise InputError(f"--window must be XMIN,YMIN,XMAX,YMAX in metres, got {args.window!r}")
    inputs = (args.file,) if args.aerial is None else (args.file, args.aerial)
    check_output_file(args.out, inputs, args.force)
    # libpng, libtiff and OpenCV write their complaints straight to stderr: held back
    with native_stderr(verbose=getattr(args, "verbose", False)):
        world = import_heightmap(
            args.file,
            resolution=args.resolution,
            pixel_size=args.pixel_size,
            vertical_scale=args.vertical_scale,
            origin=origin,
            world_id=args.id,
            crop_to=args.crop_to,
            nodata=args.nodata,
            aerial=args.aerial,
            window=window,
        )
    save_world(world, args.out)
    print(_summary(world, args.out), file=sys.stdout)
    return 0


def run_show(args: argparse.Namespace) -> int:
    """``roughnav world show``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from learch.fileio import atomic_write
    from learch.terrain.annotate import annotate
    from learch.world.aerial import aerial_image
    from learch.world.geotiff import crs_label
    from learch.world.world import load_world

    check_output_file(args.out, (args.world,), args.force)
    world = load_world(args.world)
    try:
        ann = annotate(world, cell_size=args.cell_size, slope_scale=args.slope_scale)
    except InputError as exc:
        raise InputError(f"{args.world}: {exc}") from None
    x0, y0, x1, y1 = world.bounds
    extent = (x0, x1, y0, y1)
    layers = (
        ("vegetation density", ann.vegetation, "Greens", (0.0, 1.0)),
        ("rubble", ann.rubble, "Greys", (0.0, 1.0)),
        (f"slope (deg, {ann.slope_scale} scale)", np.degrees(ann.slope), "magma", (0.0, 60.0)),
    )
    fig, axes = plt.subplots(1, 4, figsize=(17, 4.6), constrained_layout=True)
    axes[0].imshow(aerial_image(world), extent=extent, origin="upper", interpolation="nearest")
    source = "aerial" if world.aerial is not None else "aerial (rendered)"
    axes[0].set_title(f"{source}: {world.world_id}")
    for ax, (title, data, cmap, (lo, hi)) in zip(axes[1:], layers, strict=True):
        image = ax.imshow(
            data,
            extent=extent,
            origin="lower",
            cmap=cmap,
            vmin=lo,
            vmax=hi,
            interpolation="nearest",
        )
        ax.set_title(f"{title}, {ann.cell_size:g} m cells")
        fig.colorbar(image, ax=ax, shrink=0.8)
    on = "" if world.crs is None else f", {crs_label(world.crs)}"
    for ax in axes:
        ax.set_xlabel(f"x (m, east{on})")
    axes[0].set_ylabel(f"y (m, north{on})")
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=90)
    plt.close(fig)
    with atomic_write(Path(args.out), "wb") as handle:
        handle.write(buffer.getvalue())
    print(f"wrote {args.out}", file=sys.stdout)
    return 0


def _add_coding_options(parser: argparse.ArgumentParser) -> None:
    """``--cell-size`` and ``--slope-scale``: how a world is coded into annotations."""
    from learch.names import SLOPE_SCALE, SLOPE_SCALES

    parser.add_argument("--cell-size", type=float, default=4.0, help="annotation cell, m (4)")
    parser.add_argument(
        "--slope-scale",
        choices=SLOPE_SCALES,
        default=SLOPE_SCALE,
        help="slope coding: robot, the steepest sample slope in a cell, or cell, its best-fit "
        f"plane ({SLOPE_SCALE})",
    )


def _register_annotate(commands: argparse._SubParsersAction) -> None:
    ann = commands.add_parser("annotate", help="code a world into per-cell annotations (.npz)")
    ann.add_argument("world", help="world file (.npz)")
    _add_coding_options(ann)
    ann.add_argument(
        "--cloud",
        default=None,
        metavar="CLOUD.las",
        help="code the cells from this LAS/LAZ point cloud instead of the world's ground truth",
    )
    add_output_options(
        ann, required=True, help="annotations file to write (.npz)", force_help=FORCE_HELP
    )
    ann.set_defaults(func=run_annotate)


def _register_realize(commands: argparse._SubParsersAction) -> None:
    from learch.terrain.annotation_io import LAYER_CODES
    from learch.world.realize import RealizeConfig

    defaults = RealizeConfig()
    rea = commands.add_parser(
        "realize", help="place rocks, plants and grass on a world to match an annotated map"
    )
    rea.add_argument("--world", required=True, help="the (bare) world file (.npz)")
    source = rea.add_mutually_exclusive_group(required=True)
    source.add_argument(
        "--annotations",
        default=None,
        help="an .npz grid (annotations file, or vegetation/rubble arrays) or .geojson polygons",
    )
    source.add_argument(
        "--layer",
        action="append",
        default=None,
        metavar="CODE=FILE",
        help=f"a painted 8-bit grey PNG/TIFF layer, north-up, CODE one of {', '.join(LAYER_CODES)}"
        " (repeat for each code)",
    )
    rea.add_argument("--seed", type=int, required=True, help="random seed (integer >= 0)")
    rea.add_argument(
        "--cell-size",
        type=float,
        default=None,
        help="annotation cell, m (an annotations file's own, else 4)",
    )
    rea.add_argument(
        "--rock-size",
        type=float,
        default=defaults.rock_size,
        help=f"rock base diameter where the map gives none, m ({defaults.rock_size:g})",
    )
    rea.add_argument(
        "--rock-cover",
        type=float,
        default=defaults.rock_cover,
        help=f"fraction of a rubble cell its rocks aim to cover ({defaults.rock_cover:g})",
    )
    add_output_options(rea, required=True, help="world file to write (.npz)", force_help=FORCE_HELP)
    rea.set_defaults(func=run_realize)


def run_annotate(args: argparse.Namespace) -> int:
    """``roughnav world annotate``."""
    from learch.terrain.annotate import annotate, save_annotations
    from learch.world.world import load_world

    inputs = (args.world,) if args.cloud is None else (args.world, args.cloud)
    check_output_file(args.out, inputs, args.force)
    world = load_world(args.world)
    sparse = ""
    if args.cloud is None:
        try:
            ann = annotate(world, cell_size=args.cell_size, slope_scale=args.slope_scale)
        except InputError as exc:
            raise InputError(f"{args.world}: {exc}") from None
    else:
        from learch.terrain.pointcloud import load_las
        from learch.terrain.sensed import annotate_cloud

        cloud = load_las(args.cloud)
        ann, report = annotate_cloud(
            cloud, world, args.cell_size, slope_scale=args.slope_scale, where=args.cloud
        )
        sparse = f", {int(report.sparse.sum())} sparse (too few ground returns)"
    save_annotations(ann, args.out)
    rows, cols = ann.shape
    print(
        f"wrote {args.out}: {ann.world_id}, {cols} x {rows} cells of {ann.cell_size:g} m, "
        f"{int(ann.rubble.sum())} with rubble{sparse}",
        file=sys.stdout,
    )
    return 0


def _layers(given: list[str]) -> dict[str, str]:
    layers: dict[str, str] = {}
    for item in given:
        code, sep, path = item.partition("=")
        if not sep or not code or not path:
            raise InputError(f"--layer {item!r}: expected CODE=FILE, e.g. vegetation=veg.png")
        if code in layers:
            raise InputError(f"--layer {code} is given twice")
        layers[code] = path
    return layers


def _file_cell_size(path: str) -> float | None:
    """The cell size an annotations ``.npz`` records, or None for any other file."""
    from learch.fileio import load_npz
    from learch.terrain.annotate import ANNOTATIONS_FORMAT

    if not path.lower().endswith(".npz") or not Path(path).is_file():
        return None
    _, meta = load_npz(path)
    size = meta.get("cell_size") if meta.get("format") == ANNOTATIONS_FORMAT else None
    return size if isinstance(size, int | float) and not isinstance(size, bool) else None


def run_realize(args: argparse.Namespace) -> int:
    """``roughnav world realize``."""
    from learch.terrain.annotation_io import load_codes
    from learch.world.realize import RealizeConfig, realize
    from learch.world.world import load_world, save_world

    seed = check_seed(args.seed, "--seed")
    layers = _layers(args.layer) if args.layer else None
    inputs = [
        args.world,
        *([args.annotations] if args.annotations else []),
        *(layers or {}).values(),
    ]
    check_output_file(args.out, inputs, args.force)
    config = RealizeConfig(rock_size=args.rock_size, rock_cover=args.rock_cover)
    world = load_world(args.world)
    cell_size = args.cell_size
    if cell_size is None:
        cell_size = (_file_cell_size(args.annotations) if args.annotations else None) or 4.0
    with native_stderr(verbose=getattr(args, "verbose", False)):
        codes = load_codes(world, cell_size, annotations=args.annotations, layers=layers)
    realised = realize(world, codes, cell_size=cell_size, seed=seed, config=config)
    save_world(realised, args.out)
    print(_summary(realised, args.out), file=sys.stdout)
    return 0
