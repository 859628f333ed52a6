"""Small RGBA images as PNG bytes that never change: uncompressed (stored) deflate blocks.

A compressor's output is not part of any standard (zlib, zlib-ng and libdeflate give
different bytes for the same level), so an image whose bytes must stay the same for a
generator version is written here, stored, and only its checksums computed by ``zlib``
(CRC-32 and Adler-32 are fixed functions). A 16 x 16 RGBA image is 1,108 bytes:

=========  ======  =================================================================
offset     bytes   content
=========  ======  =================================================================
0          8       signature ``89 50 4E 47 0D 0A 1A 0A``
8          25      IHDR: length 13, ``IHDR``, width, height (uint32 big-endian), bit
                   depth 8, colour type 6 (RGBA), compression 0, filter 0, interlace 0,
                   CRC-32 of type and data
33         1,063   IDAT: length 1,051, ``IDAT``, the zlib stream, CRC-32
1,096      12      IEND: length 0, ``IEND``, CRC ``AE 42 60 82``
=========  ======  =================================================================

The zlib stream is ``78 01`` (deflate, 32 KiB window, no dictionary, check bits), one
final stored block ``01``, its length and the length's complement (uint16 little-endian:
``10 04 EF FB`` for 16 x 65 = 1,040 bytes), the scanlines (each a filter byte 0, then the row's
RGBA bytes), and the Adler-32 of the scanlines (big-endian). Images of up to 65,535
scanline bytes fit one block (126 x 126 RGBA pixels and more); larger ones take several.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np
import numpy.typing as npt

from worldgen.errors import InvalidArgumentValue

SIGNATURE = b"\x89PNG\r\n\x1a\n"
BIT_DEPTH = 8
COLOR_RGBA = 6
ZLIB_HEADER = b"\x78\x01"  # CM 8 (deflate), CINFO 7 (32 KiB window), FLEVEL 0, FCHECK 1
STORED_FINAL, STORED_MORE = 1, 0  # BFINAL bit, BTYPE 00 (stored)
MAX_STORED = 0xFFFF
"""Most bytes in one stored deflate block (its length is a uint16)."""
RGBA = 4


def encode_rgba(pixels: npt.NDArray[np.uint8]) -> bytes:
    """PNG bytes of ``pixels``: (H, W, 4) uint8 RGBA, rows top to bottom, sRGB.

    Raises ``InvalidArgumentValue`` for another shape or dtype, or an empty image.
    """
    if pixels.dtype != np.uint8 or pixels.ndim != 3 or pixels.shape[2] != RGBA or not pixels.size:
        raise InvalidArgumentValue(
            f"pixels must be (H, W, 4) uint8 with H, W >= 1, got {pixels.dtype} {pixels.shape}",
            parameter="pixels",
        )
    height, width = pixels.shape[:2]
    header = struct.pack(">IIBBBBB", width, height, BIT_DEPTH, COLOR_RGBA, 0, 0, 0)
    rows = np.zeros((height, 1 + width * RGBA), dtype=np.uint8)  # filter byte 0: none
    rows[:, 1:] = np.ascontiguousarray(pixels).reshape(height, -1)
    scanlines = rows.tobytes()
    return (
        SIGNATURE
        + _chunk(b"IHDR", header)
        + _chunk(b"IDAT", _stored_zlib(scanlines))
        + _chunk(b"IEND", b"")
    )


def _stored_zlib(data: bytes) -> bytes:
    """A zlib stream of ``data`` in stored deflate blocks."""
    blocks = []
    for start in range(0, max(len(data), 1), MAX_STORED):
        piece = data[start : start + MAX_STORED]
        final = STORED_FINAL if start + MAX_STORED >= len(data) else STORED_MORE
        blocks.append(struct.pack("<BHH", final, len(piece), len(piece) ^ 0xFFFF) + piece)
    return ZLIB_HEADER + b"".join(blocks) + struct.pack(">I", zlib.adler32(data))


def _chunk(kind: bytes, data: bytes) -> bytes:
    """One PNG chunk: length, type, data, CRC-32 of type and data."""
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
