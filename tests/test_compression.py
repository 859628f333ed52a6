"""Content codings of stored bodies: round trips through the reference decoders, levels."""

from __future__ import annotations

import gzip

import brotli
import pytest
import zstandard

from worldgen.errors import InvalidArgumentValue
from worldgen.formats import compression

BODY = bytes(range(256)) * 64 + b"worldgen" * 500
DECODERS = {
    "gzip": gzip.decompress,
    "br": brotli.decompress,
    "zstd": lambda data: zstandard.ZstdDecompressor().decompress(data),
}


@pytest.mark.parametrize("encoding", ["gzip", "br", "zstd"])
@pytest.mark.parametrize("fmt", [None, "glb", "voxels", "rle", "json"])
def test_bodies_round_trip_and_repeat(encoding: str, fmt: str | None) -> None:
    packed = compression.compress(BODY, encoding, fmt)
    assert DECODERS[encoding](packed) == BODY
    assert compression.compress(BODY, encoding, fmt) == packed  # deterministic
    assert len(packed) < len(BODY)


def test_levels_come_from_the_format_table() -> None:
    for fmt, levels in compression.FORMAT_LEVELS.items():
        for encoding, level in levels.items():
            assert compression.level(encoding, fmt) == level
            direct = compression.LEVEL_ENCODERS[encoding](BODY, level)
            assert compression.compress(BODY, encoding, fmt) == direct
    assert compression.level("gzip", "no such format") == compression.DEFAULT_LEVELS["gzip"]


def test_identity_and_unknown_codings() -> None:
    assert compression.compress(BODY, compression.IDENTITY) is BODY
    with pytest.raises(InvalidArgumentValue, match="not available"):
        compression.compress(BODY, "lzma")
