"""Voxel encodings of a chunk's materials: raw bytes, ``.npy`` and palette + run-length.

All three carry the (N, N, N) uint8 material ids of ``worldgen.terrain.materials`` in C order
[y][z][x]: byte ``(y * N + z) * N + x`` is voxel (x, y, z) relative to the chunk origin.
A chunk of level of detail k (``World.chunk(..., lod=k)``) has the same layouts: its voxel
(x, y, z) stands for the 2^k-block cell whose minimum corner is the block
``origin + (x, y, z) * 2^k`` (its material chosen by the terrain's LOD rule), so nothing in the
bytes says the level: the URL (and the ``json`` metadata's ``lod`` and ``spacing``) does.

**raw**: exactly N^3 bytes, nothing else.

**npy**: NumPy's ``.npy`` format (version 1.0) of the same (N, N, N) uint8 array.

**rle** (version 1), every multi-byte integer little-endian::

    offset  size  field
    0       4     magic b"WGRL"
    4       1     format version, 1
    5       1     chunk size N (16, 32 or 64)
    6       2     palette length P (uint16, 1..256)
    8       P     palette: the distinct material ids present, strictly ascending
    8+P     4     run count R (uint32)
    12+P    ...   R runs, each: palette index (1 byte, < P), then the run length as an
                  unsigned LEB128 varint (7 bits per byte, low group first, high bit set on
                  every byte but the last; lengths are >= 1)

The runs cover the N^3 voxels in [y][z][x] order; their lengths sum to N^3 and two consecutive
runs never share a palette index, so every chunk has exactly one encoding. A decoder rejects
anything else. Worked example: a 16^3 chunk, the lower half (y < 8) stone (id 1), the upper
half air (id 0), encodes as ::

    57 47 52 4c  01  10  02 00      "WGRL", version 1, N = 16, P = 2
    00 01                           palette [0 (air), 1 (stone)]
    02 00 00 00                     R = 2 runs
    01 80 10                        stone, 2048 voxels (0x80 0x10 = 0 + 16 * 128)
    00 80 10                        air, 2048 voxels

which is 20 bytes for 4,096 voxels.
"""

from __future__ import annotations

import io
import itertools
import struct

import numpy as np
import numpy.typing as npt

from worldgen.errors import InvalidArgumentValue

RLE_MAGIC = b"WGRL"
RLE_VERSION = 1
_HEADER = struct.Struct("<4sBBH")
_RUN_COUNT = struct.Struct("<I")
_CHUNK_SIZES = (16, 32, 64)
_VARINT_BITS = 7
_VARINT_CONTINUE = 0x80


def _check_materials(materials: npt.NDArray[np.uint8]) -> int:
    if materials.dtype != np.uint8 or materials.ndim != 3 or len(set(materials.shape)) != 1:
        raise InvalidArgumentValue(
            f"materials must be an (N, N, N) uint8 array, got {materials.shape} {materials.dtype}",
            parameter="materials",
        )
    size = int(materials.shape[0])
    if size not in _CHUNK_SIZES:
        raise InvalidArgumentValue(
            f"chunk size must be one of {_CHUNK_SIZES}, got {size}", parameter="materials"
        )
    return size


def encode_raw(materials: npt.NDArray[np.uint8]) -> bytes:
    """The N^3 bytes of ``materials`` ((N, N, N) uint8, [y, z, x]) in C order."""
    _check_materials(materials)
    return np.ascontiguousarray(materials).tobytes()


def decode_raw(data: bytes, size: int) -> npt.NDArray[np.uint8]:
    """(size, size, size) uint8 materials from raw bytes; the length must be size^3."""
    if len(data) != size**3:
        raise InvalidArgumentValue(
            f"raw voxels of a {size}^3 chunk are {size**3} bytes, got {len(data)}"
        )
    return np.frombuffer(data, dtype=np.uint8).reshape(size, size, size).copy()


def encode_npy(materials: npt.NDArray[np.uint8]) -> bytes:
    """``materials`` as ``.npy`` bytes (format 1.0, C order)."""
    _check_materials(materials)
    buffer = io.BytesIO()
    np.save(buffer, np.ascontiguousarray(materials), allow_pickle=False)
    return buffer.getvalue()


def _varint_bytes(
    lengths: npt.NDArray[np.int64],
) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.int64]]:
    """Per run, the LEB128 bytes of its length, padded to one width, and how many count."""
    groups = np.ones(lengths.size, dtype=np.int64)
    remaining = lengths >> _VARINT_BITS
    while remaining.any():
        groups += remaining > 0
        remaining >>= _VARINT_BITS
    width = int(groups.max()) if lengths.size else 1
    shifts = np.arange(width, dtype=np.int64) * _VARINT_BITS
    digits = ((lengths[:, None] >> shifts[None, :]) & 0x7F).astype(np.uint8)
    more = np.arange(width)[None, :] < (groups[:, None] - 1)
    digits |= np.where(more, _VARINT_CONTINUE, 0).astype(np.uint8)
    return digits, groups


def encode_rle(materials: npt.NDArray[np.uint8]) -> bytes:
    """The palette + run-length encoding documented above."""
    size = _check_materials(materials)
    flat = np.ascontiguousarray(materials).ravel()
    starts = np.concatenate(([0], np.flatnonzero(flat[1:] != flat[:-1]) + 1))
    lengths = np.diff(np.concatenate((starts, [flat.size]))).astype(np.int64)
    values = flat[starts]
    palette = np.unique(values)
    indices = np.searchsorted(palette, values).astype(np.uint8)
    digits, groups = _varint_bytes(lengths)
    width = digits.shape[1]
    # Each run is its index byte followed by its varint bytes: lay runs out in a padded
    # table, then keep only the bytes that belong to each run.
    table = np.zeros((lengths.size, width + 1), dtype=np.uint8)
    table[:, 0] = indices
    table[:, 1:] = digits
    keep = np.arange(width + 1)[None, :] <= groups[:, None]
    header = _HEADER.pack(RLE_MAGIC, RLE_VERSION, size, palette.size)
    return b"".join(
        (header, palette.tobytes(), _RUN_COUNT.pack(lengths.size), table[keep].tobytes())
    )


def _corrupt(message: str) -> InvalidArgumentValue:
    return InvalidArgumentValue(f"not a valid worldgen RLE chunk: {message}", parameter="data")


def decode_rle(data: bytes) -> npt.NDArray[np.uint8]:
    """(N, N, N) uint8 materials from RLE bytes; raises ``InvalidArgumentValue`` on any defect.

    This is the reference decoder: plain and sequential, as a client would write it.
    """
    if len(data) < _HEADER.size:
        raise _corrupt(f"{len(data)} bytes is shorter than the {_HEADER.size}-byte header")
    magic, version, size, palette_length = _HEADER.unpack_from(data)
    if magic != RLE_MAGIC:
        raise _corrupt(f"magic is {magic!r}, expected {RLE_MAGIC!r}")
    if version != RLE_VERSION:
        raise _corrupt(f"version {version} is not supported (only {RLE_VERSION})")
    if size not in _CHUNK_SIZES or not 1 <= palette_length <= 256:
        raise _corrupt(f"bad header (chunk size {size}, palette length {palette_length})")
    offset = _HEADER.size
    palette = data[offset : offset + palette_length]
    if len(palette) != palette_length or any(a >= b for a, b in itertools.pairwise(palette)):
        raise _corrupt("the palette must be strictly ascending material ids")
    offset += palette_length
    if len(data) < offset + _RUN_COUNT.size:
        raise _corrupt("truncated before the run count")
    (run_count,) = _RUN_COUNT.unpack_from(data, offset)
    offset += _RUN_COUNT.size
    total = size**3
    out = np.empty(total, dtype=np.uint8)  # every element written below, or we raise
    position = 0
    previous = -1
    for _ in range(run_count):
        if offset >= len(data):
            raise _corrupt("truncated inside the runs")
        index = data[offset]
        offset += 1
        if index >= palette_length or index == previous:
            raise _corrupt(f"run palette index {index} is out of range or repeats the last run")
        length = 0
        shift = 0
        while True:
            if offset >= len(data) or shift > 28:
                raise _corrupt("truncated or overlong run length")
            byte = data[offset]
            offset += 1
            length |= (byte & 0x7F) << shift
            shift += _VARINT_BITS
            if not byte & _VARINT_CONTINUE:
                break
        if length == 0 or position + length > total:
            raise _corrupt("run lengths must be >= 1 and sum to N^3")
        out[position : position + length] = palette[index]
        position += length
        previous = index
    if position != total or offset != len(data):
        raise _corrupt(f"runs cover {position} of {total} voxels, {len(data) - offset} bytes left")
    return out.reshape(size, size, size)
