"""Helpers shared by the CLI commands: argument parsing, run folders and progress bars."""

from __future__ import annotations

import contextlib
import shutil
import sys
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import TypeVar

from learch.errors import InputError
from learch.fileio import UMASK

T = TypeVar("T")


def parse_xy(text: str, name: str) -> tuple[float, float]:
    """Parse ``"X,Y"`` (metres) into a pair of floats, or raise :class:`InputError`."""
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        x, y = (float(p) for p in parts)
    except ValueError:
        raise InputError(f"{name} must be X,Y in metres, got {text!r}") from None
    return x, y


def check_new_output(path: str | Path, force: bool) -> Path:
    """Refuse to write over an existing, non-empty run folder unless ``force`` is set."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"{path}: output exists and is not a folder")
    if path.is_dir() and any(path.iterdir()) and not force:
        raise InputError(
            f"{path}: output folder exists and is not empty; pass --force to replace it"
        )
    parent = path.resolve().parent
    if not parent.is_dir():
        raise InputError(f"{path}: parent folder {parent} does not exist")
    return path


@contextlib.contextmanager
def staged_run_folder(out: str | Path, force: bool = False) -> Iterator[Path]:
    """Build a run folder in a temporary sibling and move it onto ``out`` only on success.

    A failed or interrupted run leaves ``out`` exactly as it was. With ``force`` an existing
    folder is replaced, but only once the new one is complete.
    """
    out = check_new_output(out, force)
    parent = out.resolve().parent
    try:
        stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=parent))
        stage.chmod(0o777 & ~UMASK)
    except OSError as exc:
        raise InputError(f"{out}: cannot write to folder {parent} ({exc.strerror})") from None
    try:
        yield stage
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    old = None
    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".old", dir=parent))
        out.rename(old / "run")
    stage.rename(out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def progress(items: Iterable[T], desc: str, total: int | None = None) -> Iterable[T]:
    """A progress bar on stderr around ``items`` (plain iteration when tqdm is missing)."""
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a declared dependency
        return items
    return tqdm(items, desc=desc, total=total, file=sys.stderr, dynamic_ncols=True, leave=False)
