"""Heightmap image files: what a file is (its magic bytes, not its name), its size from its
header, and a decoding that keeps the codec's messages off the terminal.

A heightmap must be lossless: PNG, or TIFF without JPEG-like compression. A JPEG (or a TIFF
compressed with JPEG or WebP) rounds heights into 8 x 8 blocks and rings around every edge, so
it is refused unless the caller asks for it (``lossy=True``). Whatever the file is called, its
first bytes decide what it is, and its header gives its size: an image of more than
:data:`learch.checks.MAX_PIXELS` pixels is refused before anything is decoded.

A TIFF that carries GeoTIFF or GDAL tags (:data:`GEO_TAGS`: a georeference, a nodata value) is
a GeoTIFF: :attr:`ImageHeader.geotiff` says so, and :mod:`learch.world.geotiff` reads it with
rasterio, never OpenCV (which knows none of those tags).

OpenCV and the libraries under it (libpng, libtiff) print their complaints about a broken file
on the process's standard error, below Python; :func:`decode` sends them into the error it
raises instead.
"""

from __future__ import annotations

import contextlib
import os
import struct
import sys
import tempfile
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from learch.checks import MAX_PIXELS
from learch.errors import FormatError, InputError

__all__ = ["GEO_TAGS", "ImageHeader", "decode", "read_header"]

_PNG = b"\x89PNG\r\n\x1a\n"
_JPEG = b"\xff\xd8\xff"
_TIFF = (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+")
_LOSSY_TIFF = {
    6: "JPEG (old style)",
    7: "JPEG",
    34892: "lossy JPEG",
    50001: "WebP",
    50002: "JPEG XL",
}
"""TIFF compression codes (tag 259) whose pixels are stored lossily."""
GEO_TAGS = frozenset({33550, 33922, 34264, 34735, 34736, 34737, 42112, 42113})
"""TIFF tags of a GeoTIFF (pixel scale, tie points, transformation, the three GeoKey tags) and
of GDAL (its metadata and its nodata value)."""
_OTHER = {
    b"RIFF": "a RIFF (WebP) image",
    b"GIF8": "a GIF image",
    b"BM": "a BMP image",
    b"\x00\x00\x00\x0cjP": "a JPEG 2000 image",
    b"\xffO\xffQ": "a JPEG 2000 image",
}


@dataclass(frozen=True)
class ImageHeader:
    """What the first bytes of an image file say."""

    kind: str
    """``"png"``, ``"tiff"`` or ``"jpeg"``."""
    width: int
    """Pixels per row."""
    height: int
    """Rows."""
    lossy: str | None
    """Why the pixels are lossy (``"JPEG"``, ...), or None for a lossless image."""
    geotiff: bool = False
    """True for a TIFF carrying any of :data:`GEO_TAGS`."""


def read_header(path: str | os.PathLike) -> ImageHeader:
    """The kind, size and lossiness of the image ``path``, from its first bytes only.

    Raises
    ------
    FormatError
        If the file is not a PNG, TIFF or JPEG, or its header is broken or declares no pixels.
    """
    path = Path(path)
    with open(path, "rb") as handle:
        head = handle.read(33)
        if head.startswith(_PNG):
            return _png(path, head)
        if head.startswith(_TIFF):
            return _tiff(path, handle, head)
        if head.startswith(_JPEG):
            return _jpeg(path, handle)
    what = next((name for magic, name in _OTHER.items() if head.startswith(magic)), None)
    raise FormatError(
        f"{path}: not a readable image: {what or 'neither a PNG nor a TIFF file'} (a heightmap "
        "is a PNG or TIFF image)"
    )


def _png(path: Path, head: bytes) -> ImageHeader:
    # The signature (8 bytes), then the IHDR chunk: length 13, type, 13 bytes of data, CRC.
    if len(head) < 33 or head[12:16] != b"IHDR" or struct.unpack(">I", head[8:12])[0] != 13:
        raise FormatError(f"{path}: not a readable image: a PNG without its IHDR header chunk")
    if struct.unpack(">I", head[29:33])[0] != zlib.crc32(head[12:29]) & 0xFFFFFFFF:
        raise FormatError(f"{path}: not a readable image: the PNG header (IHDR) fails its CRC")
    width, height = struct.unpack(">II", head[16:24])
    return ImageHeader("png", width, height, None)


def _tiff(path: Path, handle, head: bytes) -> ImageHeader:
    order = "<" if head[:2] == b"II" else ">"
    big = head[2:4] in (b"+\x00", b"\x00+")
    broken = FormatError(f"{path}: not a readable image: a TIFF with a broken header")
    try:
        if big:
            (offset,) = struct.unpack(order + "Q", head[8:16])
            handle.seek(offset)
            (count,) = struct.unpack(order + "Q", handle.read(8))
            entry, value_at, value_size = 20, 12, 8
        else:
            (offset,) = struct.unpack(order + "I", head[4:8])
            handle.seek(offset)
            (count,) = struct.unpack(order + "H", handle.read(2))
            entry, value_at, value_size = 12, 8, 4
        if count > 4096:
            raise broken
        table = handle.read(count * entry)
        if len(table) < count * entry:
            raise broken
    except (struct.error, OSError, OverflowError, ValueError):
        raise broken from None
    tags: dict[int, int] = {}
    seen: set[int] = set()
    for i in range(count):
        item = table[i * entry : (i + 1) * entry]
        tag, kind = struct.unpack(order + "HH", item[:4])
        seen.add(tag)
        raw = item[value_at : value_at + value_size]
        if kind == 3:  # SHORT
            tags[tag] = struct.unpack(order + "H", raw[:2])[0]
        elif kind == 4:  # LONG
            tags[tag] = struct.unpack(order + "I", raw[:4])[0]
        elif kind == 16 and big:  # LONG8
            tags[tag] = struct.unpack(order + "Q", raw[:8])[0]
    if 256 not in tags or 257 not in tags:
        raise FormatError(f"{path}: not a readable image: a TIFF without its width and height")
    compression = tags.get(259, 1)
    lossy = _LOSSY_TIFF.get(compression)
    return ImageHeader(
        "tiff",
        tags[256],
        tags[257],
        None if lossy is None else f"{lossy}-TIFF",
        geotiff=bool(seen & GEO_TAGS),
    )


def _jpeg(path: Path, handle) -> ImageHeader:
    handle.seek(2)
    for _ in range(1000):
        marker = handle.read(2)
        if len(marker) < 2 or marker[0] != 0xFF:
            break
        code = marker[1]
        if code == 0xFF:  # fill byte
            handle.seek(-1, os.SEEK_CUR)
            continue
        size = handle.read(2)
        if len(size) < 2:
            break
        (length,) = struct.unpack(">H", size)
        if code in (0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF):
            frame = handle.read(5)
            if len(frame) < 5:
                break
            height, width = struct.unpack(">HH", frame[1:5])
            return ImageHeader("jpeg", width, height, "JPEG")
        handle.seek(length - 2, os.SEEK_CUR)
    raise FormatError(f"{path}: not a readable image: a JPEG without its frame header")


def check_header(path: str | os.PathLike, lossy: bool = False) -> ImageHeader:
    """:func:`read_header`, refusing a lossy image (unless ``lossy``) and one of no pixels or
    of more than :data:`learch.checks.MAX_PIXELS`."""
    header = read_header(path)
    if header.lossy and not lossy:
        raise InputError(
            f"{path}: a {header.lossy} image, whose compression is lossy; a heightmap must be "
            "a lossless PNG or TIFF (pass lossy=True to accept it anyway)"
        )
    if header.width == 0 or header.height == 0:
        raise FormatError(
            f"{path}: not a readable image: its header declares {header.width} x "
            f"{header.height} pixels"
        )
    if header.width * header.height > MAX_PIXELS:
        raise InputError(
            f"{path}: its header declares {header.width} x {header.height} pixels, more than "
            f"{MAX_PIXELS} (8192 x 8192)"
        )
    return header


@contextlib.contextmanager
def _stderr_into(sink) -> Iterator[None]:
    """Point the process's file descriptor 2 at ``sink`` for the block (C libraries included)."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        os.dup2(sink.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def decode(path: str | os.PathLike, lossy: bool = False) -> np.ndarray:
    """Decode the image ``path`` as stored (``cv2.IMREAD_UNCHANGED``), checked first by
    :func:`check_header`.

    The codec's own messages are caught, not printed: the first of them becomes part of the
    :class:`FormatError` of an image that cannot be decoded.
    """
    import cv2

    check_header(path, lossy)
    with tempfile.TemporaryFile(mode="w+b") as sink:
        with _stderr_into(sink):
            image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED | cv2.IMREAD_ANYDEPTH)
        sink.seek(0)
        said = [line.strip() for line in sink.read(4096).decode(errors="replace").splitlines()]
    if image is None:
        reason = next((line for line in said if line), "")
        raise FormatError(f"{path}: not a readable image" + (f" ({reason})" if reason else ""))
    return image
