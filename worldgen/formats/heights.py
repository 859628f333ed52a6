"""Height tiles as bytes: ``bin``, ``npy`` and ``png`` of a :class:`HeightTile`.

A tile holds, for the N x N columns of a LOD-k chunk column (column [j][i] at block
x = origin_x + i * 2^k, z = origin_z + j * 2^k), the y of the top solid voxel, the water depth
above it and its material (see :mod:`worldgen.terrain.columns`). Every format is a pure
function of the tile: no timestamps, the same bytes in every process.

**bin** (version 1), every multi-byte integer little-endian, arrays in C order [z][x] (x
varies fastest), each starting at a multiple of its item size::

    offset        size   field
    0             4      magic b"WGHT"
    4             1      format version, 1
    5             1      level of detail k (0..6); the columns are 2^k blocks apart
    6             2      N (uint16): columns per side
    8             4      origin x (int32): block x of column [0][0], cx * N * 2^k
    12            4      origin z (int32)
    16            4 N^2  heights (int32): y of the top solid voxel (min_y - 1 where none)
    16 + 4 N^2    2 N^2  water depths (uint16): depth of the water surface above the top
    16 + 6 N^2    N^2    materials (uint8): palette ids of ``worldgen.terrain.materials``

so a tile is 16 + 7 N^2 bytes (7,184 for N = 32). Worked example: the tile of chunk column
(cx, cz) = (-1, 3) at lod 2 with N = 32 starts ::

    57 47 48 54  01  02  20 00      "WGHT", version 1, lod 2, N = 32
    80 ff ff ff  80 01 00 00        origin x = -128, origin z = 384
    05 00 00 00  ...                height of column [0][0]: y = 5, ...

**npy**: NumPy ``.npy`` (format 1.0) of an (N, N) structured array [z][x] with the fields
``height`` (``<i4``), ``water_depth`` (``<u2``) and ``material`` (``u1``), packed (7 bytes an
element); ``np.load(..., allow_pickle=False)`` reads it. The origin and level are the URL's.

**png**: a 16-bit grayscale PNG, N x N pixels, row j = z offset j (north at the top), column
i = x offset i (east to the right); pixel value = height + ``PNG_HEIGHT_OFFSET`` (32768), so
y = 0 is gray 32768 and every world height (|y| <= 2049) fits. Heights only: materials and
water are in ``bin`` and ``npy``.
"""

from __future__ import annotations

import io
import struct
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from worldgen.errors import InvalidArgumentValue, UnknownFormat
from worldgen.terrain.columns import HeightTile

BIN_MAGIC = b"WGHT"
BIN_VERSION = 1
PNG_HEIGHT_OFFSET = 32768
"""Added to every height in the PNG: the world's y range [-2048, 2048] maps into uint16."""
NPY_DTYPE = np.dtype([("height", "<i4"), ("water_depth", "<u2"), ("material", "u1")])
"""The packed record of one column in the ``npy`` tile."""
_HEADER = struct.Struct("<4sBBHii")

MEDIA_TYPES = {
    "bin": "application/octet-stream",
    "npy": "application/x-npy",
    "png": "image/png",
}
"""Media type of each height tile format."""


def encode_bin(tile: HeightTile) -> bytes:
    """The tile in the ``bin`` layout of the module docstring."""
    n = tile.height.shape[0]
    header = _HEADER.pack(BIN_MAGIC, BIN_VERSION, tile.lod, n, tile.origin[0], tile.origin[1])
    return b"".join(
        (
            header,
            np.ascontiguousarray(tile.height, dtype="<i4").tobytes(),
            np.ascontiguousarray(tile.water_depth, dtype="<u2").tobytes(),
            np.ascontiguousarray(tile.material, dtype="u1").tobytes(),
        )
    )


def decode_bin(data: bytes) -> HeightTile:
    """A tile from ``bin`` bytes; ``InvalidArgumentValue`` if they are not one (the chunk
    coordinates are recovered from the origin)."""
    if len(data) < _HEADER.size:
        raise InvalidArgumentValue("not a height tile: shorter than its header", parameter="data")
    magic, version, lod, n, origin_x, origin_z = _HEADER.unpack_from(data)
    if magic != BIN_MAGIC or version != BIN_VERSION:
        raise InvalidArgumentValue(
            f"not a version {BIN_VERSION} height tile (magic {magic!r}, version {version})",
            parameter="data",
        )
    if n == 0 or len(data) != _HEADER.size + 7 * n * n:
        raise InvalidArgumentValue(
            f"a height tile of N = {n} is {_HEADER.size + 7 * n * n} bytes, got {len(data)}",
            parameter="data",
        )
    cells = n * n
    offset = _HEADER.size
    height = np.frombuffer(data, dtype="<i4", count=cells, offset=offset).reshape(n, n)
    water = np.frombuffer(data, dtype="<u2", count=cells, offset=offset + 4 * cells)
    material = np.frombuffer(data, dtype="u1", count=cells, offset=offset + 6 * cells)
    span = n << lod
    return HeightTile(
        lod=lod,
        cx=origin_x // span,
        cz=origin_z // span,
        spacing=1 << lod,
        origin=(origin_x, origin_z),
        height=height.astype(np.int32),
        material=material.reshape(n, n).copy(),
        water_depth=water.reshape(n, n).astype(np.uint16),
    )


def to_records(tile: HeightTile) -> npt.NDArray[np.void]:
    """(N, N) structured array of :data:`NPY_DTYPE`, [z][x]."""
    records = np.zeros(tile.height.shape, dtype=NPY_DTYPE)
    records["height"] = tile.height
    records["water_depth"] = tile.water_depth
    records["material"] = tile.material
    return records


def encode_npy(tile: HeightTile) -> bytes:
    """The tile as ``.npy`` bytes of :func:`to_records` (format 1.0)."""
    buffer = io.BytesIO()
    np.save(buffer, to_records(tile), allow_pickle=False)
    return buffer.getvalue()


def encode_png(tile: HeightTile) -> bytes:
    """The tile's heights as a 16-bit grayscale PNG (height + ``PNG_HEIGHT_OFFSET``)."""
    from PIL import Image  # Pillow is only needed for pictures

    gray = (tile.height.astype(np.int64) + PNG_HEIGHT_OFFSET).astype("<u2")
    buffer = io.BytesIO()
    Image.fromarray(gray).save(buffer, format="PNG")
    return buffer.getvalue()


ENCODERS: dict[str, Callable[[HeightTile], bytes]] = {
    "bin": encode_bin,
    "npy": encode_npy,
    "png": encode_png,
}
"""The encoder of each format, in the order the API lists them."""


def encode_heights(tile: HeightTile, fmt: str) -> bytes:
    """The tile in format ``fmt`` (``bin``, ``npy`` or ``png``); ``UnknownFormat`` otherwise."""
    encoder = ENCODERS.get(fmt)
    if encoder is None:
        raise UnknownFormat(
            f"unknown height tile format {fmt!r}: use one of {', '.join(ENCODERS)}",
            parameter="format",
        )
    return encoder(tile)
