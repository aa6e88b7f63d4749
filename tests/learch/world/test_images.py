"""Heightmap image headers: what a file is comes from its bytes, its size from its header."""

from __future__ import annotations

import struct
import zlib

import cv2
import numpy as np
import pytest

from learch.checks import MAX_PIXELS
from learch.errors import FormatError, InputError
from learch.world.dem import import_heightmap
from learch.world.images import check_header, decode, read_header


def _png_header_only(path, width, height):
    ihdr = b"IHDR" + struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    crc = struct.pack(">I", zlib.crc32(ihdr) & 0xFFFFFFFF)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + struct.pack(">I", 13) + ihdr + crc)
    return path


def _ramp(size=16):
    return np.add.outer(np.arange(size), np.arange(size)).astype(np.uint8)


@pytest.mark.parametrize(("ext", "kind"), [(".png", "png"), (".tif", "tiff"), (".jpg", "jpeg")])
def test_header_gives_kind_and_size(tmp_path, ext, kind):
    path = tmp_path / f"a{ext}"
    assert cv2.imwrite(str(path), np.zeros((7, 11), np.uint8))
    header = read_header(path)
    assert (header.kind, header.width, header.height) == (kind, 11, 7)
    assert (header.lossy is not None) == (kind == "jpeg")


@pytest.mark.parametrize("name", ["photo.png", "photo.tif"])
def test_a_jpeg_under_a_lossless_name_is_lossy(tmp_path, name):
    ok, blob = cv2.imencode(".jpg", _ramp())
    assert ok
    path = tmp_path / name
    path.write_bytes(blob.tobytes())
    with pytest.raises(InputError, match="a JPEG image, whose compression is lossy"):
        import_heightmap(path, resolution=0.5, pixel_size=0.5)
    world = import_heightmap(path, resolution=0.5, pixel_size=0.5, lossy=True)
    assert world.shape == (16, 16)


def test_a_jpeg_compressed_tiff_is_lossy(tmp_path):
    path = tmp_path / "j.tif"
    if not cv2.imwrite(str(path), _ramp(), [cv2.IMWRITE_TIFF_COMPRESSION, 7]):
        pytest.skip("this OpenCV writes no JPEG-compressed TIFF")
    if read_header(path).lossy is None:
        pytest.skip("this OpenCV wrote the TIFF uncompressed")
    with pytest.raises(InputError, match="JPEG-TIFF"):
        check_header(path)


def test_size_refused_from_the_header_before_decoding(tmp_path):
    path = _png_header_only(tmp_path / "big.png", 20000, 20000)
    with pytest.raises(InputError, match=rf"20000 x 20000 pixels, more than {MAX_PIXELS}"):
        decode(path)
    with pytest.raises(FormatError, match="declares 0 x 16 pixels"):
        check_header(_png_header_only(tmp_path / "thin.png", 0, 16))


@pytest.mark.parametrize(
    ("blob", "match"),
    [
        (b"II*\x00" + b"\xff" * 200, "a TIFF with a broken header"),
        (b"GIF89a" + b"\x00" * 40, "a GIF image"),
        (b"hello, world" * 4, "neither a PNG nor a TIFF"),
        (b"\x89PNG\r\n\x1a\n" + b"\x00" * 30, "a PNG without its IHDR"),
    ],
)
def test_what_is_not_a_heightmap_image(tmp_path, blob, match):
    path = tmp_path / "x.png"
    path.write_bytes(blob)
    with pytest.raises(FormatError, match=match):
        read_header(path)


def test_a_bad_crc_and_a_broken_stream_are_one_error_each(tmp_path, capfd):
    path = _png_header_only(tmp_path / "crc.png", 8, 8)
    data = bytearray(path.read_bytes())
    data[29] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(FormatError, match="fails its CRC"):
        read_header(path)
    # Pixels that are not zlib data: libpng complains; its words go into the error, not stderr.
    ihdr = b"IHDR" + struct.pack(">IIBBBBB", 8, 8, 8, 0, 0, 0, 0)

    def chunk(data):
        return struct.pack(">I", len(data) - 4) + data + struct.pack(">I", zlib.crc32(data))

    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(ihdr) + chunk(b"IDATnot zlib") + chunk(b"IEND"))
    with pytest.raises(FormatError, match="not a readable image"):
        decode(path)
    assert capfd.readouterr().err == ""
