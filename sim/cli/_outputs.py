"""What the CLI commands write: checked against their inputs and existing files, locked, staged.

Every command that writes goes through one of two checks before it does any work:

- :func:`check_output_file` for a single file (``world generate|import|show``, ``demos generate``,
  ``plan``): it must not be one of the inputs (compared by resolved path and by
  ``os.path.samefile``, so another spelling or a hard link is caught) nor lie inside an input
  folder, and an existing file is replaced only with ``--force``;
- :func:`check_run_folder` for a folder (``train``, ``evaluate``, ``simulate``, ``demo``): it must
  hold no input and lie inside none, must not be the current folder or one above it, and an
  existing, non-empty folder is replaced only with ``--force``.

A folder being written is held by :func:`hold_output`, an exclusive ``fcntl.flock`` on a hidden
``.NAME.lock`` beside it (a lock dies with its process, so a crash never blocks a later run), and
a second run into it is refused. :func:`staged_run_folder` builds a run folder in a hidden
sibling ``.NAME.PID.XXXX.partial`` and moves it into place only when complete; the next run into
the same folder removes what a dead run left behind.
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import os
import re
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

from learch.errors import InputError
from learch.fileio import UMASK

__all__ = [
    "add_output_options",
    "check_output_file",
    "check_run_folder",
    "hold_output",
    "staged_run_folder",
]

PathLike = str | os.PathLike


def add_output_options(
    parser: argparse.ArgumentParser, *, force_help: str = "replace an existing output", **out
) -> None:
    """Add the pair every writing command has: ``--out`` (with the keywords ``out``) and
    ``--force`` (without which an existing output is refused)."""
    parser.add_argument("--out", **out)
    parser.add_argument("--force", action="store_true", help=force_help)


def _location(path: PathLike) -> Path:
    """Where the entry ``path`` names lives: its folder resolved, its own name kept (a link at
    ``path`` is the entry, not its target)."""
    absolute = Path(os.path.abspath(path))
    return absolute.parent.resolve() / absolute.name


def _same(a: Path, b: Path) -> bool:
    if a.resolve() == b.resolve():
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def _within(path: Path, folder: Path) -> bool:
    """Whether ``path`` (resolved) is ``folder`` (resolved) or lies under it."""
    p, f = path.resolve(), folder.resolve()
    return p == f or f in p.parents


def check_output_file(
    out: PathLike, inputs: Iterable[PathLike], force: bool, option: str = "--out"
) -> Path:
    """Refuse an output file that is an input, lies in an input folder, or exists without
    ``force``; return it as a :class:`Path`."""
    out = Path(out)
    for given in map(Path, inputs):
        if _same(out, given):
            raise InputError(f"{option} {out} is the input {given}; write the output elsewhere")
        if given.is_dir() and _within(out, given):
            raise InputError(
                f"{option} {out} lies inside the input folder {given}; write the output elsewhere"
            )
    if out.is_dir():
        raise InputError(f"{out}: output is a folder; expected a file path")
    if os.path.lexists(out) and not force:
        raise InputError(f"{out}: output file exists; pass --force to replace it")
    parent = _location(out).parent
    if not parent.is_dir():
        raise InputError(f"{out}: output folder {parent} does not exist")
    return out


def check_run_folder(
    out: PathLike,
    inputs: Iterable[PathLike],
    force: bool,
    *,
    what: str = "run folder",
    hint: str = "pass --force to replace it",
    parents: bool = False,
    staged: bool = True,
    option: str = "--out",
) -> Path:
    """Refuse a run folder that would destroy an input or the current folder, or an existing,
    non-empty one without ``force``; return it as a :class:`Path`.

    With ``parents``, missing parent folders are allowed (:func:`staged_run_folder` makes them).
    A ``staged`` folder is replaced by renaming a new one onto it, which the current folder, or
    one above it, cannot be; a folder written in place (``train``'s model folder) can.
    """
    out = Path(out)
    here = Path.cwd().resolve()
    where = _location(out)
    if staged and (where == here or where in here.parents):
        raise InputError(
            f"{option} {out}: the {what} would replace the current folder or one above it; "
            "run from another folder or name another output"
        )
    for given in map(Path, inputs):
        if _same(out, given):
            raise InputError(f"{option} {out} is the input {given}; write the {what} elsewhere")
        if _within(given, out):
            raise InputError(
                f"{option} {out}: the {what} holds the input {given}; write it elsewhere"
            )
        if given.is_dir() and _within(out, given):
            raise InputError(
                f"{option} {out} lies inside the input folder {given}; write it elsewhere"
            )
    if os.path.lexists(out) and not out.is_dir():
        raise InputError(f"{out}: output exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise InputError(f"{out}: {what} exists and is not empty; {hint}")
    if not parents and not where.parent.is_dir():
        raise InputError(f"{out}: parent folder {where.parent} does not exist")
    return out


@contextlib.contextmanager
def hold_output(out: PathLike, what: str = "output folder") -> Iterator[None]:
    """Hold an exclusive lock on the output ``out`` for the block, or refuse: another run holds it.

    The lock is ``fcntl.flock`` on ``.NAME.lock`` beside ``out``, which records the holder's pid
    and is removed when the block ends. The kernel drops the lock when its process dies, so a
    lock file a killed run left behind locks nothing.
    """
    where = _location(out)
    path = where.parent / f".{where.name}.lock"
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666 & ~UMASK)
        except OSError as exc:
            raise InputError(f"{out}: cannot lock the {what} ({exc.strerror})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            owner = os.pread(fd, 32, 0).decode(errors="replace").strip()
            os.close(fd)
            by = f" (pid {owner})" if owner.isdigit() else ""
            raise InputError(
                f"{out}: the {what} is in use by another roughnav run{by}; wait for it to end"
            ) from None
        try:  # the holder before us may have removed the file between our open and our lock
            current = os.stat(path)
            mine = os.fstat(fd)
            if (current.st_dev, current.st_ino) == (mine.st_dev, mine.st_ino):
                break
        except FileNotFoundError:
            pass
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)
        os.close(fd)


def _make_parents(folder: Path) -> list[Path]:
    """Create ``folder`` and its missing parents; return those created, deepest first."""
    missing = []
    for candidate in (folder, *folder.parents):
        if candidate.exists():
            break
        missing.append(candidate)
    for candidate in reversed(missing):
        try:
            candidate.mkdir()
        except OSError as exc:
            _remove_empty(missing[missing.index(candidate) + 1 :])
            raise InputError(f"{candidate}: cannot create the folder ({exc.strerror})") from None
    return missing


def _remove_empty(folders: list[Path]) -> None:
    for folder in folders:
        with contextlib.suppress(OSError):
            folder.rmdir()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _clean_stale(where: Path) -> None:
    """Remove the staging leftovers of dead runs into ``where`` (the caller holds its lock).

    A ``.partial`` is an unfinished run: removed. An ``.old`` holds the previous run, moved
    aside just before the new one was moved in: put back if nothing took its place, else removed.
    """
    pattern = re.compile(re.escape(f".{where.name}.") + r"(\d+)\.[A-Za-z0-9_]+\.(partial|old)")
    for entry in where.parent.iterdir():
        match = pattern.fullmatch(entry.name)
        if not match or _alive(int(match.group(1))):
            continue
        previous = entry / "run"
        if match.group(2) == "old" and previous.is_dir() and not os.path.lexists(where):
            with contextlib.suppress(OSError):
                previous.rename(where)
        shutil.rmtree(entry, ignore_errors=True)


@contextlib.contextmanager
def staged_run_folder(
    out: PathLike, force: bool = False, inputs: Iterable[PathLike] = (), parents: bool = False
) -> Iterator[Path]:
    """Build a run folder in a temporary sibling and move it onto ``out`` only on success.

    The checks of :func:`check_run_folder` come first; the folder is then held
    (:func:`hold_output`) until the block ends. A failed or interrupted run leaves ``out``
    exactly as it was. With ``force`` an existing folder is replaced, but only once the new one
    is complete. With ``parents``, missing parent folders are created, and removed again if the
    run fails.
    """
    inputs = list(inputs)
    out = check_run_folder(out, inputs, force, parents=parents)
    where = _location(out)
    created = _make_parents(where.parent) if parents else []
    try:
        with hold_output(out, "run folder"):
            check_run_folder(out, inputs, force)  # what changed before the lock was taken
            _clean_stale(where)
            with _stage(out, where) as stage:
                yield stage
    except BaseException:
        _remove_empty(created)
        raise


@contextlib.contextmanager
def _stage(out: Path, where: Path) -> Iterator[Path]:
    prefix = f".{where.name}.{os.getpid()}."
    try:
        stage = Path(tempfile.mkdtemp(prefix=prefix, suffix=".partial", dir=where.parent))
        stage.chmod(0o777 & ~UMASK)
    except OSError as exc:
        raise InputError(f"{out}: cannot write to folder {where.parent} ({exc.strerror})") from None
    try:
        yield stage
        _move_into_place(out, where, stage, prefix)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _move_into_place(out: Path, where: Path, stage: Path, prefix: str) -> None:
    """Rename ``stage`` onto ``where``, moving a previous run aside first and back on failure."""
    old = None
    try:
        if os.path.lexists(where):
            old = Path(tempfile.mkdtemp(prefix=prefix, suffix=".old", dir=where.parent))
            where.rename(old / "run")
        stage.rename(where)
    except BaseException as exc:
        if old is not None:
            if (old / "run").exists() and not os.path.lexists(where):
                with contextlib.suppress(OSError):
                    (old / "run").rename(where)
            if not (old / "run").exists():
                shutil.rmtree(old, ignore_errors=True)
        if isinstance(exc, OSError):
            raise InputError(
                f"{out}: cannot move the finished run into place ({exc.strerror or exc})"
            ) from None
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
