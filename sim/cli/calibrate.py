"""``roughnav calibrate``: measure the robot's limits and time/energy curves in MuJoCo; draw them.

``roughnav calibrate [--out FILE.json] [--figure FILE.png] [--workers N] [--force]`` drives the
robot over the test terrains of :mod:`sim.calibrate` and writes the calibration
(:class:`learch.terrain.calibration.RobotCalibration`, JSON) atomically, by default to the
bundled ``assets/husky_calibration.json``; ``--figure`` also draws the limits and curves. An
existing output is replaced only with ``--force``, and only once the whole calibration is done.
"""

from __future__ import annotations

import argparse
from pathlib import Path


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

    from sim.calibrate import CalibrationConfig, calibrate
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
    if args.figure is not None:  # first: a figure that fails leaves the calibration file as it was
        calibration_figure(calibration, args.figure)
    calibration.save(out)
    print(summary(calibration))
    timing = calibration.provenance["timing"]["wall_s"]
    print(f"{calibration.provenance['drives']} drives in {timing:.0f} s; wrote {out}")
    if args.figure is not None:
        print(f"wrote {args.figure}")
    return 0


SLID_COLOUR = (0, 150, 210)
"""RGB colour of ``slid`` in the figure (a verdict of the calibration only)."""


def calibration_figure(calibration, path) -> None:
    """Draw the limits with their scan points and the time/energy curves to a PNG at ``path``.

    Top row: each limit's scan and bisection points, coloured by verdict, and the bracket
    ``[passed, failed]``. Bottom row: each curve's time factor (left axis) and energy factor
    (right axis, logarithmic).
    """
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    from learch.evaluation.figures import _save
    from learch.terrain.calibration import LIMITS
    from sim.outcomes import VERDICT_COLOURS

    def colour(verdict: str) -> tuple[float, float, float]:
        rgb = SLID_COLOUR if verdict == "slid" else VERDICT_COLOURS.get(verdict, (128, 128, 128))
        return tuple(c / 255 for c in rgb)

    fig = Figure(figsize=(15.0, 7.0), layout="constrained")
    grid = fig.add_gridspec(2, 6, height_ratios=(1.0, 2.2))
    scans = calibration.provenance.get("scans", {})
    seen: set[str] = set()
    units = {
        "climb_deg": "slope up (deg)",
        "descend_deg": "slope down (deg)",
        "cross_deg": "slope across (deg)",
        "step_m": "step up (m)",
        "rock_m": "rock height (m)",
        "vegetation_n": "resistance (N)",
    }
    for i, name in enumerate(LIMITS):
        ax = fig.add_subplot(grid[0, i])
        lim = calibration.limits[name]
        for p in scans.get(name, {}).get("points", []):
            seen.add(p["verdict"])
            ax.plot(p["value"], 0.0, "o" if p["passed"] else "X", color=colour(p["verdict"]))
        ax.axvspan(lim.passed, lim.failed, color="0.6", alpha=0.5, lw=0)
        ax.axvline(lim.passed, color="k", lw=0.8)
        ax.set_yticks([])
        ax.set_ylim(-1.0, 1.0)
        ax.set_title(f"{name} = {lim.passed:g}\n({lim.failure} at {lim.failed:g})", fontsize=9)
        ax.set_xlabel(units.get(name, name), fontsize=8)
        ax.tick_params(labelsize=7)
    order = ["reached", "slid", *(v for v in VERDICT_COLOURS if v != "reached")]
    handles = [
        Line2D([], [], ls="", marker="o" if v == "reached" else "X", color=colour(v), label=v)
        for v in order
        if v in seen
    ]
    fig.legend(handles=handles, loc="outside upper right", ncols=len(handles), fontsize=8)
    labels = {
        "slope": "along-track slope (deg, < 0 downhill)",
        "roughness": "RMS height about the plane (m)",
        "vegetation": "vegetation resistance (N)",
    }
    for j, (name, c) in enumerate(calibration.curves.items()):
        ax = fig.add_subplot(grid[1, 2 * j : 2 * j + 2])
        ax.plot(c.x, c.time_factor, "o-", color="tab:blue")
        ax.axhline(1.0, color="0.7", lw=0.6)
        ax.set_xlabel(labels.get(name, name))
        ax.set_ylabel("time per metre / flat", color="tab:blue")
        ax.set_ylim(bottom=0.0)
        energy = ax.twinx()
        energy.semilogy(c.x, c.energy_factor, "s--", color="tab:red")
        energy.set_ylabel("energy per metre / flat (log)", color="tab:red")
    fig.suptitle(
        f"{calibration.robot}: measured limits and curves (flat ground: "
        f"{calibration.flat_speed:.2f} m/s, {calibration.flat_energy:.1f} J/m)",
        x=0.02,
        ha="left",
    )
    _save(fig, path)
