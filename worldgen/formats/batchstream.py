"""The batch stream: many chunks in one response, each in a length-prefixed frame.

``POST /v1/worlds/{seed}/batch`` answers ``application/x-worldgen-batch``: the 4 bytes
``WGB1``, then one frame per requested chunk in the order they complete, then a final frame::

    frame   = header length (uint32, big-endian)
              header (that many bytes of UTF-8 JSON)
              payload (header["length"] bytes)

A chunk's header::

    {"chunk": [3, 0, -7], "status": 200, "etag": "\\"9f…\\"", "content_type": "model/gltf-binary",
     "cache": "miss", "length": 48213}

A chunk that could not be served has a problem document instead and no payload (the rest of
the batch goes on)::

    {"chunk": [0, 99, 0], "status": 422, "length": 0,
     "problem": {"type": "urn:worldgen:problem:chunk-out-of-bounds", "status": 422, ...}}

The final frame, always last, counts what was sent::

    {"end": true, "chunks": 64, "errors": 1, "length": 0}

A stream that ends without the final frame was cut off (the client should retry the chunks it
did not get). :func:`read_frames` is the reference decoder.
"""

from __future__ import annotations

import dataclasses
import json
import struct
from collections.abc import Iterable, Iterator
from typing import Any

from worldgen.errors import InvalidArgumentValue

MAGIC = b"WGB1"
MEDIA_TYPE = "application/x-worldgen-batch"
_LENGTH = struct.Struct(">I")
MAX_HEADER_BYTES = 1 << 16
"""A header is a few hundred bytes; anything near this is a corrupt stream."""


@dataclasses.dataclass(frozen=True)
class Frame:
    """One decoded frame: its JSON header and its payload bytes."""

    header: dict[str, Any]
    payload: bytes

    @property
    def is_end(self) -> bool:
        """Whether this is the final frame."""
        return bool(self.header.get("end"))


def encode_frame(header: dict[str, Any], payload: bytes = b"") -> bytes:
    """One frame; ``header["length"]`` is set to ``len(payload)``."""
    text = json.dumps({**header, "length": len(payload)}, separators=(",", ":")).encode()
    return _LENGTH.pack(len(text)) + text + payload


def read_frames(chunks: Iterable[bytes]) -> Iterator[Frame]:
    """Decode a batch stream given as an iterable of byte strings (any split).

    Raises ``InvalidArgumentValue`` on a wrong magic, a malformed header, or a stream that
    ends inside a frame or before the final frame.
    """
    buffer = bytearray()
    source = iter(chunks)

    def need(count: int) -> bool:
        while len(buffer) < count:
            try:
                buffer.extend(next(source))
            except StopIteration:
                return False
        return True

    if not need(len(MAGIC)) or bytes(buffer[: len(MAGIC)]) != MAGIC:
        raise InvalidArgumentValue("not a worldgen batch stream (bad magic)")
    del buffer[: len(MAGIC)]
    while True:
        if not need(_LENGTH.size):
            raise InvalidArgumentValue("batch stream cut off before its final frame")
        (header_length,) = _LENGTH.unpack_from(buffer)
        if header_length > MAX_HEADER_BYTES:
            raise InvalidArgumentValue(f"batch frame header of {header_length} bytes")
        if not need(_LENGTH.size + header_length):
            raise InvalidArgumentValue("batch stream cut off inside a frame header")
        try:
            header = json.loads(bytes(buffer[_LENGTH.size : _LENGTH.size + header_length]))
            length = int(header["length"])
        except (ValueError, KeyError, TypeError) as error:
            raise InvalidArgumentValue(f"malformed batch frame header: {error}") from error
        end = _LENGTH.size + header_length + length
        if not need(end):
            raise InvalidArgumentValue("batch stream cut off inside a payload")
        frame = Frame(header, bytes(buffer[_LENGTH.size + header_length : end]))
        del buffer[:end]
        yield frame
        if frame.is_end:
            return
