"""``roughnav calibrate``: measure the robot's limits and time/energy curves in MuJoCo.

``roughnav calibrate [--out FILE.json] [--figure FILE.png] [--workers N] [--force]`` drives the
robot over the test terrains of :mod:`sim.calibrate` and writes the calibration
(:class:`learch.terrain.calibration.RobotCalibration`, JSON) atomically, by default to the
bundled ``assets/husky_calibration.json``; ``--figure`` also draws the limits and curves. An
existing output is replaced only with ``--force``, and only once the whole calibration is done.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

logger = logging.getLogger(__name__)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``calibrate`` command."""
    parser = subparsers.add_parser(
        "calibrate",
        help="measure the robot's limits and time/energy curves in MuJoCo",
        description=(
            "Drive the robot straight over controlled test terrains (slopes up, down and "
            "across, steps, rocks, vegetation, rough ground), bisect each limit, measure time "
            "and energy per metre relative to flat ground, and write the calibration that the "
            "calibrated true cost reads."
        ),
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="calibration file to write (default: the bundled assets/husky_calibration.json)",
    )
    parser.add_argument(
        "--figure", type=Path, default=None, help="also draw the limits and curves to this PNG"
    )
    parser.add_argument(
        "--workers", type=int, default=None, help="worker processes (default: all cores)"
    )
    parser.add_argument("--force", action="store_true", help="replace existing output files")
    parser.set_defaults(func=run)


def summary(calibration) -> str:
    """A one-screen summary of the limits (with their margins) and the flat reference."""
    from learch.terrain.calibration import LIMITS

    lines = [
        f"robot {calibration.robot}: flat ground {calibration.flat_speed:.3f} m/s, "
        f"{calibration.flat_energy:.1f} J/m"
    ]
    for name, (what, _, _) in LIMITS.items():
        lim = calibration.limits[name]
        lines.append(
            f"  {name:<13} {lim.passed:>8g}  (failed at {lim.failed:g}: {lim.failure}, "
            f"margin {lim.margin:.3g})  {what}"
        )
    for name, curve in calibration.curves.items():
        lines.append(
            f"  curve {name:<10} x {curve.x[0]:g}..{curve.x[-1]:g}: time x"
            f"{curve.time_factor.min():.2f}..{curve.time_factor.max():.2f}, energy x"
            f"{curve.energy_factor.min():.2f}..{curve.energy_factor.max():.2f}"
        )
    scans = calibration.provenance.get("scans", {})
    odd = [name for name, scan in scans.items() if not scan.get("monotone", True)]
    if odd:
        lines.append(f"  non-monotone scans (a value above the failure passed): {', '.join(odd)}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """``roughnav calibrate``."""
    from learch.errors import InputError
    from learch.terrain.calibration import DEFAULT_CALIBRATION
    from sim.cli._checks import check_workers
    from sim.cli._outputs import check_output_file

    workers = check_workers(args.workers)
    out = DEFAULT_CALIBRATION if args.out is None else args.out
    check_output_file(out, (), args.force)
    if args.figure is not None:
        check_output_file(args.figure, (out,), args.force, option="--figure")
        if args.figure.suffix.lower() != ".png":
            raise InputError(f"--figure {args.figure}: must be a .png file")

    from sim.calibrate import CalibrationConfig, calibrate, calibration_figure
    from sim.cli._checks import progress
    from sim.workers import worker_pool

    config = CalibrationConfig()
    bar = progress(iter(()), "calibration drives", total=config.expected_drives)
    step = getattr(bar, "update", lambda n: None)
    try:
        with worker_pool(max_workers=workers) as pool:
            calibration = calibrate(config, executor=pool, progress=step)
    finally:
        getattr(bar, "close", lambda: None)()
    calibration.save(out)
    if args.figure is not None:
        calibration_figure(calibration, args.figure)
    print(summary(calibration))
    timing = calibration.provenance["timing"]["wall_s"]
    print(f"{calibration.provenance['drives']} drives in {timing:.0f} s; wrote {out}")
    if args.figure is not None:
        print(f"wrote {args.figure}")
    return 0
