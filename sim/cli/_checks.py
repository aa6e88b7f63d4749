"""Helpers shared by the CLI commands: argument checks, demonstration files, library output on
the terminal, progress bars. What the commands write is checked in :mod:`sim.cli._outputs`."""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import TypeVar

from learch.checks import check_count, check_point
from learch.errors import InputError

T = TypeVar("T")

log = logging.getLogger(__name__)

MAX_WORKERS = 1024
"""Most worker threads or processes a command accepts (``--workers``)."""


def parse_xy(text: str, name: str) -> tuple[float, float]:
    """Parse ``"X,Y"`` (metres) into a pair of floats checked by
    :func:`learch.checks.check_point`, or raise :class:`InputError`."""
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        xy = [float(p) for p in parts]
    except ValueError:
        raise InputError(f"{name} must be X,Y in metres, got {text!r}") from None
    return check_point(xy, name)


def add_executor_option(parser, runs: str) -> None:
    """Add ``--executor SPEC`` (:func:`sim.executors.parse_executor`): where ``runs`` run."""
    parser.add_argument(
        "--executor",
        default="local",
        metavar="SPEC",
        help=f"where {runs} run: local (this machine's process pool, the default), "
        "dask://HOST:PORT, dask-local:N, ray://HOST:PORT or ray-local:N (the cluster extra: "
        "pip install 'roughnav[cluster]'; see docs/scale.md)",
    )


def check_workers(value: int | None, name: str = "--workers") -> int | None:
    """``None`` (every core) or a count of workers in ``[1, MAX_WORKERS]``."""
    return None if value is None else check_count(value, name, limit=MAX_WORKERS)


def read_tracks(
    path: str | os.PathLike,
    worlds: Sequence,
    *,
    cell_size: float = 4.0,
    max_gap_m: float | None = None,
    option: str = "--demos",
) -> list:
    """The demonstrations of a GeoJSON file, or the one track of a CSV file (by its suffix).

    A CSV track names no world, so it goes with exactly one world.
    """
    from learch.demonstrations.tracks import load_csv, load_geojson

    path = Path(path)
    if path.suffix.lower() != ".csv":
        return load_geojson(path, list(worlds), cell_size=cell_size, max_gap_m=max_gap_m)
    if len(worlds) != 1:
        raise InputError(
            f"{option} {path}: a CSV track names no world; give exactly one --world with it, "
            f"not {len(worlds)}"
        )
    world = worlds[0]
    return load_csv(path, world.world_id, world, cell_size=cell_size, max_gap_m=max_gap_m)


@contextlib.contextmanager
def native_stderr(verbose: bool = False) -> Iterator[None]:
    """Hold back what C libraries (libpng, libtiff, OpenCV) write straight to file descriptor 2.

    The text is written out once the block succeeds (or when ``verbose``); when the block
    fails, the command's own one-line error says what went wrong, and the text is only logged
    at debug level.
    """
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:  # no stderr at all: nothing to hold back
        yield
        return
    ok = False
    with tempfile.TemporaryFile() as held:
        os.dup2(held.fileno(), 2)
        try:
            yield
            ok = True
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            held.seek(0)
            text = held.read().decode(errors="replace")
            if text.strip():
                if ok or verbose:
                    sys.stderr.write(text)
                    sys.stderr.flush()
                else:
                    log.debug("library output before the error: %s", " ".join(text.split()))


def progress(items: Iterable[T], desc: str, total: int | None = None) -> Iterable[T]:
    """A progress bar on stderr around ``items`` (plain iteration when tqdm is missing)."""
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a declared dependency
        return items
    return tqdm(items, desc=desc, total=total, file=sys.stderr, dynamic_ncols=True, leave=False)
