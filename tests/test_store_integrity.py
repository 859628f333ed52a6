"""The checksummed envelope: the documented bytes, and every damage detected."""

from __future__ import annotations

import binascii
import struct

import pytest

from worldgen.errors import CorruptEntry
from worldgen.store import StoredValue
from worldgen.store.integrity import HEADER_SIZE, decode_envelope, encode_envelope

KEY = "wg:v1:9f86d081884c7d65:42:32:3,0,-7:glb:-"
EXAMPLE = StoredValue(b"abc", "a/b", '"e"', generation_ms=0.0, created_at=0.0)


def test_worked_example_of_the_docstring() -> None:
    envelope = encode_envelope(KEY, EXAMPLE)
    prefix = b"WGCE\x01\x03\x03\x00" + bytes(16) + b"\x03\x00\x00\x00"
    crc = binascii.crc32(KEY.encode() + prefix + b'a/b"e"abc')  # a second CRC-32 implementation
    assert envelope == prefix + struct.pack("<I", crc) + b'a/b"e"abc'
    assert len(envelope) == 41


def test_round_trip_keeps_data_and_metadata() -> None:
    value = StoredValue(bytes(range(256)) * 400, "model/gltf-binary", '"0f"', 12.5, 1.7e9)
    assert decode_envelope(KEY, encode_envelope(KEY, value)) == value


def test_every_single_bit_flip_is_detected() -> None:
    envelope = encode_envelope(KEY, EXAMPLE)
    for position in range(len(envelope)):
        for bit in range(8):
            damaged = bytearray(envelope)
            damaged[position] ^= 1 << bit
            with pytest.raises(CorruptEntry):
                decode_envelope(KEY, bytes(damaged))


@pytest.mark.parametrize("length", [0, 1, HEADER_SIZE - 1, HEADER_SIZE, 40])
def test_truncated_envelopes_are_detected(length: int) -> None:
    with pytest.raises(CorruptEntry):
        decode_envelope(KEY, encode_envelope(KEY, EXAMPLE)[:length])


def test_an_extended_envelope_is_detected() -> None:
    with pytest.raises(CorruptEntry, match="header says"):
        decode_envelope(KEY, encode_envelope(KEY, EXAMPLE) + b"\x00")


def test_a_value_under_another_key_is_detected() -> None:
    with pytest.raises(CorruptEntry, match="checksum"):
        decode_envelope(KEY.replace("42", "43"), encode_envelope(KEY, EXAMPLE))


@pytest.mark.parametrize(
    "value",
    [
        StoredValue(b"", "é/x", '"e"'),  # not ASCII
        StoredValue(b"", "a/b", '"' + "e" * 300 + '"'),  # longer than 255 bytes
    ],
)
def test_unencodable_metadata_is_refused(value: StoredValue) -> None:
    with pytest.raises(ValueError, match=r"ascii|at most 255"):
        encode_envelope(KEY, value)
