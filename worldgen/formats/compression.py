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

GZIP_LEVEL = 6
"""zlib's default: most of level 9's ratio at a fraction of its time."""
BROTLI_QUALITY = 5
"""Brotli's speed/ratio knee for dynamic content (11 is for static assets: ~50x slower)."""
ZSTD_LEVEL = 3
"""zstd's default level."""


def _gzip(data: bytes) -> bytes:
    return gzip.compress(data, compresslevel=GZIP_LEVEL, mtime=0)


def _brotli(data: bytes) -> bytes:
    import brotli

    return bytes(brotli.compress(data, quality=BROTLI_QUALITY))


def _zstd(data: bytes) -> bytes:
    import zstandard

    return zstandard.ZstdCompressor(level=ZSTD_LEVEL).compress(data)


def _available() -> dict[str, Callable[[bytes], bytes]]:
    encoders: dict[str, Callable[[bytes], bytes]] = {"gzip": _gzip}
    if importlib.util.find_spec("brotli") is not None:
        encoders["br"] = _brotli
    if importlib.util.find_spec("zstandard") is not None:
        encoders["zstd"] = _zstd
    return encoders


ENCODERS = _available()
"""Content-coding name -> compressor, for the libraries installed here."""

PREFERENCE = ("zstd", "br", "gzip")
"""Among encodings a client accepts equally, the one served (fastest to decode first)."""


def available_encodings() -> tuple[str, ...]:
    """The content codings this process can produce, in order of preference."""
    return tuple(name for name in PREFERENCE if name in ENCODERS)


def compress(data: bytes, encoding: str) -> bytes:
    """``data`` encoded with ``encoding`` (``identity`` returns it unchanged)."""
    if encoding == IDENTITY:
        return data
    try:
        return ENCODERS[encoding](data)
    except KeyError:
        raise InvalidArgumentValue(
            f"content encoding {encoding!r} is not available here; "
            f"available: {', '.join((IDENTITY, *available_encodings()))}",
            parameter="encoding",
        ) from None
