"""Content encodings for stored chunk bodies: gzip always, br and zstd when installed.

Bodies are compressed once, when generated, and stored compressed under a key of their own, so
a cache hit pays no compression. Output is deterministic (gzip without a timestamp, fixed
levels), so a compressed body is as reproducible as the plain one.
"""

from __future__ import annotations

import gzip
import importlib.util
from collections.abc import Callable

from worldgen.errors import InvalidArgumentValue

IDENTITY = "identity"

DEFAULT_LEVELS = {"gzip": 6, "br": 5, "zstd": 3}
"""Level of each coding for bodies of no listed format: zlib's default (most of level 9's
ratio at a fraction of its time), brotli's speed/ratio knee for dynamic content, zstd's
default."""
_VOXEL_LEVELS = {"gzip": 9, "zstd": 15}
FORMAT_LEVELS: dict[str, dict[str, int]] = {
    "glb": {"zstd": 15},
    "voxels": _VOXEL_LEVELS,
    "npy": _VOXEL_LEVELS,
    "rle": {"zstd": 19},
}
"""Levels per format where another level pays for itself. A body is compressed once, when
generated, and served many times, so a level pays when it saves bytes for a few CPU ms per
chunk (generating and meshing one costs ~1.5 ms). Measured by ``bench/mesh.py`` on nine
default surface chunks, CPU per chunk: zstd 15 makes plain and quantized GLBs 17-23 % smaller
than zstd 3 (4-9 ms), meshopt GLBs 3 % (1 ms), and voxels 32 % (1.2 ms); gzip 9 makes voxels
10 % smaller than 6 (2 ms; GLBs gain nothing); zstd 19 makes RLE 6 % smaller (0.3 ms). Brotli
5 stays: 6 is no smaller, 9 and 11 cost 10-200 ms for 1-10 %."""


def _gzip(data: bytes, level: int) -> bytes:
    return gzip.compress(data, compresslevel=level, mtime=0)


def _brotli(data: bytes, level: int) -> bytes:
    import brotli

    return bytes(brotli.compress(data, quality=level))


def _zstd(data: bytes, level: int) -> bytes:
    import zstandard

    return zstandard.ZstdCompressor(level=level).compress(data)


def _available() -> dict[str, Callable[[bytes, int], bytes]]:
    encoders: dict[str, Callable[[bytes, int], bytes]] = {"gzip": _gzip}
    if importlib.util.find_spec("brotli") is not None:
        encoders["br"] = _brotli
    if importlib.util.find_spec("zstandard") is not None:
        encoders["zstd"] = _zstd
    return encoders


LEVEL_ENCODERS = _available()
"""Content-coding name -> compressor taking a level, for the libraries installed here."""


def level(encoding: str, fmt: str | None = None) -> int:
    """The level ``encoding`` uses for bodies of format ``fmt``."""
    return FORMAT_LEVELS.get(fmt or "", {}).get(encoding, DEFAULT_LEVELS[encoding])


PREFERENCE = ("zstd", "br", "gzip")
"""Among encodings a client accepts equally, the one served (fastest to decode first)."""


def available_encodings() -> tuple[str, ...]:
    """The content codings this process can produce, in order of preference."""
    return tuple(name for name in PREFERENCE if name in LEVEL_ENCODERS)


def compress(data: bytes, encoding: str, fmt: str | None = None) -> bytes:
    """``data`` (a body of format ``fmt``) encoded with ``encoding`` at its level for that
    format (``identity`` returns it unchanged)."""
    if encoding == IDENTITY:
        return data
    try:
        encoder = LEVEL_ENCODERS[encoding]
    except KeyError:
        raise InvalidArgumentValue(
            f"content encoding {encoding!r} is not available here; "
            f"available: {', '.join((IDENTITY, *available_encodings()))}",
            parameter="encoding",
        ) from None
    return encoder(data, level(encoding, fmt))
