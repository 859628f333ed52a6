"""The checksummed envelope that disk and Redis values are stored in.

An envelope is a 32-byte header, the content type, the ETag and the payload. All integers are
little-endian::

    offset size  field
         0    4  magic b"WGCE"
         4    1  envelope version (1)
         5    1  length of the content type in bytes (C)
         6    1  length of the ETag in bytes (E)
         7    1  reserved, 0
         8    8  created_at, float64 seconds since the Unix epoch
        16    8  generation_ms, float64
        24    4  payload length in bytes (P), uint32
        28    4  CRC-32 (zlib) of the key's UTF-8 bytes, header bytes 0..27, content type, ETag
                 and payload, in that order
        32    C  content type, ASCII
      32+C    E  ETag, ASCII
    32+C+E    P  payload

For example the 3-byte payload ``b"abc"`` with content type ``a/b``, ETag ``"e"``, created at
0.0 and made in 0.0 ms is ``WGCE 01 03 03 00``, sixteen zero bytes, ``03 00 00 00``, the CRC,
then ``a/b"e"abc``: 41 bytes in all.

The CRC covers the key, so a value moved or copied under another key fails verification too.
CRC-32 rather than a cryptographic hash: it detects every burst error up to 32 bits and misses
a random corruption with probability 2**-32, which is what flipped bits and torn writes need
(anyone who can write to the cache can write a valid envelope anyway), and it is fast: measured
on this project's machine, 28 us for 100 KB against 159 us for ``blake2b(digest_size=16)``,
whose cost alone would use half the 300 us budget of a disk hit. The memory tier keeps decoded,
already verified values and never verifies again.
"""

from __future__ import annotations

import struct
import zlib

from worldgen.errors import CorruptEntry
from worldgen.store.base import StoredValue

MAGIC = b"WGCE"
ENVELOPE_VERSION = 1
_HEADER = struct.Struct("<4sBBBBddI")
"""Every header field but the CRC; the CRC follows it as a separate uint32."""
_CRC = struct.Struct("<I")
HEADER_SIZE = _HEADER.size + _CRC.size
_MAX_TEXT_BYTES = 255  # the content type and ETag lengths are one byte each
_MAX_PAYLOAD_BYTES = 2**32 - 1  # the payload length is a uint32


def encode_envelope(key: str, value: StoredValue) -> bytes:
    """Return ``value`` wrapped in a checksummed envelope bound to ``key``.

    Raises ``ValueError`` if the content type or ETag is not ASCII of at most 255 bytes, or the
    payload is 4 GiB or more.
    """
    content_type = _ascii_field(value.content_type, "content_type")
    etag = _ascii_field(value.etag, "etag")
    if len(value.data) > _MAX_PAYLOAD_BYTES:
        raise ValueError(f"payload of {len(value.data)} bytes exceeds {_MAX_PAYLOAD_BYTES}")
    header = _HEADER.pack(
        MAGIC,
        ENVELOPE_VERSION,
        len(content_type),
        len(etag),
        0,
        value.created_at,
        value.generation_ms,
        len(value.data),
    )
    crc = _checksum(key, header, content_type, etag, value.data)
    return b"".join((header, _CRC.pack(crc), content_type, etag, value.data))


def decode_envelope(key: str, raw: bytes) -> StoredValue:
    """Verify an envelope read under ``key`` and return its value.

    Raises ``CorruptEntry`` naming the first check that failed: size, magic, version, lengths
    (a truncated or extended value) or checksum.
    """
    if len(raw) < HEADER_SIZE:
        raise CorruptEntry(f"entry {key!r}: {len(raw)} bytes, shorter than the header")
    header = raw[: _HEADER.size]
    magic, version, ct_len, etag_len, _, created_at, generation_ms, payload_len = _HEADER.unpack(
        header
    )
    if magic != MAGIC or version != ENVELOPE_VERSION:
        raise CorruptEntry(f"entry {key!r}: bad magic or envelope version")
    payload_start = HEADER_SIZE + ct_len + etag_len
    if len(raw) != payload_start + payload_len:
        raise CorruptEntry(
            f"entry {key!r}: {len(raw)} bytes, header says {payload_start + payload_len}"
        )
    view = memoryview(raw)
    content_type = view[HEADER_SIZE : HEADER_SIZE + ct_len]
    etag = view[HEADER_SIZE + ct_len : payload_start]
    payload = view[payload_start:]
    (stored_crc,) = _CRC.unpack_from(raw, _HEADER.size)
    if stored_crc != _checksum(key, header, content_type, etag, payload):
        raise CorruptEntry(f"entry {key!r}: checksum mismatch")
    try:
        return StoredValue(
            data=bytes(payload),
            content_type=str(content_type, "ascii"),
            etag=str(etag, "ascii"),
            generation_ms=generation_ms,
            created_at=created_at,
        )
    except UnicodeDecodeError as error:  # only a value written by something else gets here
        raise CorruptEntry(f"entry {key!r}: metadata is not ASCII") from error


def _checksum(
    key: str,
    header: bytes,
    content_type: bytes | memoryview,
    etag: bytes | memoryview,
    payload: bytes | memoryview,
) -> int:
    crc = zlib.crc32(key.encode())
    for part in (header, content_type, etag, payload):
        crc = zlib.crc32(part, crc)
    return crc


def _ascii_field(text: str, name: str) -> bytes:
    encoded = text.encode("ascii")
    if len(encoded) > _MAX_TEXT_BYTES:
        raise ValueError(f"{name} is {len(encoded)} bytes, at most {_MAX_TEXT_BYTES} allowed")
    return encoded
