"""``roughnav review RUN/``: open a run's recording in the rerun viewer, or summarise it as text.

Where a display exists (``DISPLAY`` or ``WAYLAND_DISPLAY`` is set) and the ``rerun`` viewer is
installed, the command opens ``RUN/run.rrd`` in it and waits for the viewer to close. Otherwise,
or with ``--no-viewer``, it prints the command that opens the file and the learning and
traversal tables of ``RUN/metrics.json``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path

from learch.errors import InputError

RECORDING_NAME = "run.rrd"
METRICS_NAME = "metrics.json"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``review`` command."""
    parser = subparsers.add_parser(
        "review",
        help="open a run's recording in rerun, or print its summary",
        description=(
            "Open RUN/run.rrd in the rerun viewer where a display exists; otherwise print how "
            "to open it and the learning and traversal tables of RUN/metrics.json."
        ),
    )
    parser.add_argument("run", type=Path, metavar="RUN", help="a run folder")
    parser.add_argument(
        "--no-viewer",
        action="store_true",
        help="print the summary even where a display and the viewer are available",
    )
    parser.set_defaults(func=run)


def has_display(environ: dict[str, str] | None = None) -> bool:
    """Whether an X11 or Wayland display is available to open a window on."""
    env = os.environ if environ is None else environ
    return bool(env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"))


def viewer_command() -> list[str] | None:
    """The ``rerun`` executable: on ``PATH``, else beside the Python interpreter; or None."""
    found = shutil.which("rerun")
    if found:
        return [found]
    beside = Path(sys.executable).with_name("rerun")
    return [str(beside)] if beside.is_file() and os.access(beside, os.X_OK) else None


def _recording(run_dir: Path, metrics: dict | None, metrics_path: Path) -> Path:
    """The recording of ``run_dir``: the ``recording`` field of its metrics, else ``run.rrd``;
    refused unless it resolves (links followed) inside the run folder."""
    rel = (metrics or {}).get("recording")
    where = f"{metrics_path}: field recording"
    if rel is None or rel == "":
        rel, where = RECORDING_NAME, f"{run_dir / RECORDING_NAME}"
    elif not isinstance(rel, str):
        raise InputError(f"{where} must be a path inside {run_dir}, got {rel!r}")
    recording = run_dir / rel
    root = run_dir.resolve()
    if root not in recording.resolve().parents:
        raise InputError(
            f"{where}: the recording {rel!r} resolves to {recording.resolve()}, outside the run "
            f"folder {run_dir}; refused"
        )
    return recording


def run(args: argparse.Namespace) -> int:
    """Open the viewer or print the summary; 0 on success."""
    from learch.fileio import read_json
    from sim.report import summary_text

    run_dir: Path = args.run
    if not run_dir.is_dir():
        raise InputError(f"{run_dir}: run folder does not exist")
    metrics_path = run_dir / METRICS_NAME
    metrics = read_json(metrics_path) if metrics_path.is_file() else None
    if metrics is not None and not isinstance(metrics, dict):
        raise InputError(f"{metrics_path}: expected a JSON object, got {type(metrics).__name__}")
    recording = _recording(run_dir, metrics, metrics_path)
    if metrics is None and not recording.is_file():
        raise InputError(
            f"{run_dir}: neither {METRICS_NAME} nor {RECORDING_NAME}; not a run folder"
        )
    try:  # before anything is printed, so that a bad metrics file is one line
        summary = None if metrics is None else summary_text(metrics)
    except InputError as exc:
        raise InputError(f"{metrics_path}: {exc}") from None

    viewer = viewer_command()
    if recording.is_file() and viewer and has_display() and not args.no_viewer:
        print(f"opening {recording} in the rerun viewer", flush=True)
        return subprocess.run([*viewer, str(recording)], check=False).returncode

    if recording.is_file():
        print(f"recording: {recording}")
        print(f"open it with:  rerun {recording}")
        if not has_display():
            print("(no display here: copy the file to a machine with one, or open it in the web")
            print(f" viewer with  rerun --web-viewer {recording})")
        elif not viewer:
            print("(the rerun viewer is not installed: pip install rerun-sdk)")
    else:
        print(f"{run_dir} holds no recording ({RECORDING_NAME})")
    if metrics is None:
        print(f"{run_dir} holds no {METRICS_NAME}: no summary to print")
    else:
        print()
        print(f"run {run_dir}")
        print()
        print(summary, end="")
    return 0
