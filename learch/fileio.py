"""Atomic writes and the project's ``.npz`` + JSON metadata container.

Every file the project writes goes through :func:`atomic_write`: the bytes land in a temporary
file in the same folder, are flushed to disk, and only then renamed over the target. A run that
fails therefore never leaves a half-written file, nor replaces a good one.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import tempfile
import tokenize
import zipfile
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from learch.checks import MAX_NPZ_BYTES
from learch.errors import FormatError, InputError

META_KEY = "__meta__"


def _read_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


UMASK = _read_umask()
"""The process umask, read once at import (``os.umask`` can only be read by setting it)."""


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "wb") -> Iterator[io.IOBase]:
    """Open a temporary file beside ``path``; rename it onto ``path`` only if the block succeeds.

    The file gets the permissions a plain ``open`` would give it (``0o666`` less the umask).

    Raises
    ------
    InputError
        If the folder of ``path`` does not exist or cannot be written.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(f"{path}: output folder {folder} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise InputError(f"{path}: cannot write to folder {folder} ({exc.strerror})") from None
    try:
        with os.fdopen(fd, mode) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
            os.chmod(tmp, 0o666 & ~UMASK)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_text(path: str | os.PathLike, text: str) -> None:
    """Atomically write ``text`` (UTF-8) to ``path``."""
    with atomic_write(path, "w") as handle:
        handle.write(text)


def write_json(path: str | os.PathLike, obj: Any) -> None:
    """Atomically write ``obj`` as indented JSON to ``path``."""
    write_text(path, json.dumps(obj, indent=2, sort_keys=True) + "\n")


def parse_json(text: str | bytes, where: str) -> Any:
    """Parse JSON text; any failure is a :class:`FormatError` naming ``where``.

    What the standard parser raises beyond a syntax error is caught too: text nested deeper
    than the interpreter's recursion limit (``RecursionError``), bytes that are not UTF-8, and
    integers too long to convert.
    """
    try:
        return json.loads(text)
    except RecursionError:
        raise FormatError(f"{where}: not valid JSON (nested too deeply)") from None
    except ValueError as exc:  # JSONDecodeError, UnicodeDecodeError, too many digits
        raise FormatError(f"{where}: not valid JSON ({exc})") from None


def read_json(path: str | os.PathLike) -> Any:
    """Read a JSON file, with an :class:`InputError` naming the file on any failure."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file does not exist")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise FormatError(f"{path}: not valid JSON ({exc})") from None
    return parse_json(text, str(path))


def check_format(meta: dict, fmt: str, version: int, path: object, what: str) -> None:
    """Require ``meta["format"] == fmt`` and ``meta["version"] == version`` (an integer).

    Raises
    ------
    FormatError
        Naming ``path``, the field, what was found and what this roughnav reads.
    """
    if meta.get("format") != fmt:
        raise FormatError(f"{path}: field format: expected {fmt!r}, got {meta.get('format')!r}")
    found = meta.get("version")
    if isinstance(found, bool) or not isinstance(found, int) or found != version:
        raise FormatError(
            f"{path}: field version: unknown {what} version {found!r} "
            f"(this roughnav reads version {version})"
        )


def save_npz(path: str | os.PathLike, arrays: dict[str, np.ndarray], meta: dict) -> None:
    """Atomically save ``arrays`` and a JSON ``meta`` dict into one compressed ``.npz``."""
    if META_KEY in arrays:
        raise InputError(f"array name {META_KEY!r} is reserved for metadata")
    payload = dict(arrays)
    payload[META_KEY] = np.frombuffer(json.dumps(meta, sort_keys=True).encode(), dtype=np.uint8)
    with atomic_write(path, "wb") as handle:
        np.savez_compressed(handle, **payload)


_CORRUPT = (
    zipfile.BadZipFile,  # not a zip, or a member's CRC fails
    zlib.error,  # a member's deflate stream is broken
    OSError,
    ValueError,  # a bad .npy header or data (FormatError included)
    EOFError,
    KeyError,
    SyntaxError,  # a .npy header whose dict does not parse
    tokenize.TokenError,
    NotImplementedError,  # a compression method zipfile lacks
    RuntimeError,  # an encrypted member
)
"""What reading a corrupt ``.npz`` raises, from zipfile, zlib and ``numpy.lib.format``."""


def _member_headers(path: Path) -> None:
    """Check every member of the zip ``path`` from its ``.npy`` header, before any is read.

    Each member must be a plain ``.npy`` array (no folder, no other file) of booleans, integers
    or floats (no strings, complex numbers, records or objects), and their declared sizes
    together at most :data:`learch.checks.MAX_NPZ_BYTES`.
    """
    total = 0
    with zipfile.ZipFile(path) as archive:
        for info in archive.infolist():
            name = info.filename
            if info.is_dir() or not name.endswith(".npy"):
                raise FormatError(f"{path}: member {name!r} is not an .npy array")
            with archive.open(info) as member:
                try:
                    major, _ = np.lib.format.read_magic(member)
                    read_header = {
                        1: np.lib.format.read_array_header_1_0,
                        2: np.lib.format.read_array_header_2_0,
                    }.get(major)
                    if read_header is None:
                        raise ValueError(f"unsupported .npy format version {major}")
                    shape, _, dtype = read_header(member)
                except _CORRUPT as exc:
                    raise FormatError(
                        f"{path}: member {name!r} is not an .npy array ({exc})"
                    ) from None
            if dtype.hasobject:
                raise FormatError(f"{path}: field {name[:-4]}: holds Python objects ({dtype})")
            if dtype.kind not in "biuf":
                raise FormatError(
                    f"{path}: field {name[:-4]}: an array of {dtype}, not of numbers (an .npz of "
                    "roughnav holds booleans, integers and floats only)"
                )
            total += math.prod(shape) * dtype.itemsize
            if total > MAX_NPZ_BYTES:
                raise FormatError(
                    f"{path}: field {name[:-4]}: its header declares shape {shape} of {dtype}; "
                    f"the arrays of one .npz may hold at most {MAX_NPZ_BYTES} bytes"
                )


def load_npz(path: str | os.PathLike) -> tuple[dict[str, np.ndarray], dict]:
    """Load an ``.npz`` written by :func:`save_npz` (never with pickle).

    Every member's ``.npy`` header is read first: the file is refused, before any array is
    read, if a member is not an array, is not of booleans, integers or floats, or the declared
    sizes together exceed :data:`learch.checks.MAX_NPZ_BYTES`.

    Returns
    -------
    arrays : dict of str to ndarray
    meta : dict
        The JSON metadata, a JSON object; empty if the file has none.

    Raises
    ------
    InputError
        If the file does not exist, is not a readable ``.npz``, or holds corrupt data.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file does not exist")
    try:
        _member_headers(path)
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except FormatError:
        raise
    except _CORRUPT as exc:
        raise FormatError(f"{path}: not a readable .npz file ({exc})") from None
    meta: dict = {}
    if META_KEY in arrays:
        raw = arrays.pop(META_KEY)
        if raw.dtype != np.uint8 or raw.ndim != 1:
            raise FormatError(
                f"{path}: field {META_KEY}: corrupt metadata (an array of {raw.dtype}, "
                f"shape {raw.shape}, not of JSON bytes)"
            )
        try:
            text = raw.tobytes().decode()
        except UnicodeDecodeError as exc:
            raise FormatError(f"{path}: field {META_KEY}: corrupt metadata ({exc})") from None
        meta = parse_json(text, f"{path}: field {META_KEY}")
        if not isinstance(meta, dict):
            raise FormatError(
                f"{path}: field {META_KEY}: the metadata must be a JSON object, got "
                f"{type(meta).__name__}"
            )
    bad = next((k for k, v in arrays.items() if not isinstance(v, np.ndarray)), None)
    if bad is not None:
        raise FormatError(f"{path}: field {bad}: not an array")
    return arrays, meta
