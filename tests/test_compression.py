"""Content codings of stored bodies: decoded by outside decoders, levels as the libraries make them.

The levels are written down here (the choices ``worldgen.formats.compression`` documents), and
each body is compared with what the compression library itself makes at that level, called
directly: never with the module's own tables or encoders.
"""

from __future__ import annotations

import gzip
import random
import subprocess

import brotli
import pytest
import zstandard

from worldgen.errors import InvalidArgumentValue
from worldgen.formats import compression


def _text_like_body() -> bytes:
    """192 KB of words from a small vocabulary: compressible, and (unlike a short repeated
    pattern) compressed to different bytes at every level the tests tell apart."""
    rng = random.Random(7)
    words = [
        bytes(rng.choice(b"abcdefghijklmnop") for _ in range(rng.randint(2, 9))) for _ in range(400)
    ]
    return b" ".join(rng.choice(words) for _ in range(30_000))


BODY = _text_like_body()
DECODERS = {
    "gzip": gzip.decompress,
    "br": brotli.decompress,
    "zstd": lambda data: zstandard.ZstdDecompressor().decompress(data),
}
LIBRARIES = {
    "gzip": lambda data, level: gzip.compress(data, compresslevel=level, mtime=0),
    "br": lambda data, level: brotli.compress(data, quality=level),
    "zstd": lambda data, level: zstandard.ZstdCompressor(level=level).compress(data),
}
"""Each coding made by its library directly: zlib (no timestamp), brotli, zstandard."""
DEFAULT = {"gzip": 6, "br": 5, "zstd": 3}
LEVELS = {
    None: DEFAULT,
    "json": DEFAULT,
    "glb": {**DEFAULT, "zstd": 15},
    "voxels": {**DEFAULT, "gzip": 9, "zstd": 15},
    "npy": {**DEFAULT, "gzip": 9, "zstd": 15},
    "rle": {**DEFAULT, "zstd": 19},
}
"""The level of each coding for bodies of each format (None: a body of no listed format)."""


@pytest.mark.parametrize("encoding", ["gzip", "br", "zstd"])
@pytest.mark.parametrize("fmt", [None, "glb", "voxels", "rle", "json"])
def test_bodies_round_trip_and_repeat(encoding: str, fmt: str | None) -> None:
    packed = compression.compress(BODY, encoding, fmt)
    assert DECODERS[encoding](packed) == BODY
    assert compression.compress(BODY, encoding, fmt) == packed  # deterministic
    assert len(packed) < len(BODY) / 2


@pytest.mark.parametrize("fmt", [None, "voxels"])
def test_gzip_bodies_are_read_by_gnu_gzip_and_carry_no_timestamp(fmt: str | None) -> None:
    # GNU gzip has an inflate of its own (not zlib's): an outside reader of the stream.
    packed = compression.compress(BODY, "gzip", fmt)
    assert packed[:3] == b"\x1f\x8b\x08"  # gzip, deflate
    assert packed[4:8] == b"\0\0\0\0"  # MTIME 0: the same bytes whenever they are made
    unpacked = subprocess.run(
        ["gzip", "--decompress", "--stdout"], input=packed, capture_output=True, check=True
    )
    assert unpacked.stdout == BODY


@pytest.mark.parametrize(("fmt", "encoding"), [(f, e) for f in LEVELS for e in DEFAULT])
def test_each_format_gets_its_level(fmt: str | None, encoding: str) -> None:
    level = LEVELS[fmt][encoding]
    packed = compression.compress(BODY, encoding, fmt)
    assert packed == LIBRARIES[encoding](BODY, level)
    # The body tells this level from the other levels the coding is used at.
    for other in {levels[encoding] for levels in LEVELS.values()} - {level}:
        assert packed != LIBRARIES[encoding](BODY, other), other


def test_a_format_without_levels_of_its_own_gets_the_defaults() -> None:
    for encoding, level in DEFAULT.items():
        expected = LIBRARIES[encoding](BODY, level)
        assert compression.compress(BODY, encoding, "no such format") == expected


def test_identity_and_unknown_codings() -> None:
    assert compression.compress(BODY, compression.IDENTITY) is BODY
    with pytest.raises(InvalidArgumentValue, match="not available"):
        compression.compress(BODY, "lzma")
