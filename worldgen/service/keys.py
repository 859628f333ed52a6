"""Cache keys and ETags: one function names the bytes of a chunk before they exist.

:func:`chunk_key` builds the key from everything that determines the bytes, and the key's hash
is the chunk's strong ETag, so the service can answer ``If-None-Match`` without touching a store
or generating. The key is readable, for operators looking into Redis::

    wg:v<GENERATOR_VERSION>:<config digest>:<seed>:<chunk size>:<cx>,<cy>,<cz>:<format>:<options>

    wg:v1:9f86d081884c7d65:42:32:3,0,-7:glb:q=1&normals=true

A chunk of level of detail ``k >= 1`` (``worldgen.terrain.World.chunk(..., lod=k)``) has one
field more, ``lod<k>``, between the chunk size and the coordinates; a LOD-0 key has none, so
LOD 0 keys (and ETags) are the ones chunks had before levels existed::

    wg:v<version>:<config digest>:<seed>:<chunk size>:lod<k>:<cx>,<cy>,<cz>:<format>:<options>

    wg:v1:9f86d081884c7d65:42:32:lod2:3,0,-7:glb:-

- ``config digest`` is the world configuration's digest (``WorldConfig.digest()``), lowercase
  hex, kept whole (a truncated digest would let a crafted configuration collide with another).
- ``seed`` and the coordinates are decimal integers, with a ``-`` when negative.
- ``options`` are the format options sorted by name as ``name=value`` joined by ``&``, or ``-``
  when there are none. Values are rendered by type: bools as ``true``/``false``, ints in decimal,
  floats by ``repr`` (the shortest string that round-trips), strings as they are. Pass options
  in the typed form the format layer uses (``q=1``, not ``q="1"``): the key distinguishes them.

Every field is a token without ``:``, and option names and values have no ``&`` or ``=``, so
different inputs always give different keys (a LOD key has nine fields, a LOD-0 key eight, a
map key eight with ``map`` where a chunk key has its chunk size). The ETag is ``"`` + the first
32 hex digits of BLAKE2b-128 of the key's UTF-8 bytes + ``"``; any change of
``GENERATOR_VERSION`` changes every key and ETag at once.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import re
from collections.abc import Mapping

from worldgen.errors import InvalidArgumentType, InvalidArgumentValue
from worldgen.version import GENERATOR_VERSION

KEY_NAMESPACE = "wg"
"""First field of every key: tells chunk keys apart from anything else in a shared Redis."""
ETAG_DIGEST_BYTES = 16
"""128 bits: collisions between the keys of even 10**15 chunks stay below 10**-8."""
NO_OPTIONS = "-"

OptionValue = bool | int | float | str

_DIGEST = re.compile(r"[0-9a-f]{16,128}")
_FORMAT = re.compile(r"[a-z][a-z0-9_]*")
_OPTION_NAME = re.compile(r"[a-z][a-z0-9_]*")
_OPTION_TEXT = re.compile(r"[A-Za-z0-9._+-]+")


@dataclasses.dataclass(frozen=True, slots=True)
class ChunkKey:
    """A chunk's cache key and its strong ETag (quotes included)."""

    key: str
    etag: str


def chunk_key(
    *,
    config_digest: str,
    seed: int,
    chunk_size: int,
    coords: tuple[int, int, int],
    fmt: str,
    options: Mapping[str, OptionValue] | None = None,
    lod: int = 0,
) -> ChunkKey:
    """Return the key and ETag of one encoded chunk.

    Parameters
    ----------
    config_digest : str
        The world configuration's digest, 16 to 128 lowercase hex digits.
    seed : int
        The world seed.
    chunk_size : int
        Voxels per chunk axis (positive).
    coords : (int, int, int)
        Chunk coordinates ``(cx, cy, cz)``.
    fmt : str
        Output format name, e.g. ``glb``.
    options : mapping of str to bool, int, float or str, optional
        Format options; their order does not matter.
    lod : int
        Level of detail, 0 or more (validated by the world, not here): 0 adds no field.

    Raises ``InvalidArgumentType`` or ``InvalidArgumentValue`` naming the offending field.
    """
    if not isinstance(config_digest, str) or not _DIGEST.fullmatch(config_digest):
        raise InvalidArgumentValue(
            f"config_digest must be 16 to 128 lowercase hex digits, got {config_digest!r}",
            parameter="config_digest",
        )
    _check_int(seed, "seed")
    _check_int(chunk_size, "chunk_size")
    if chunk_size < 1:
        raise InvalidArgumentValue(
            f"chunk_size must be positive, got {chunk_size}", parameter="chunk_size"
        )
    if not isinstance(coords, tuple) or len(coords) != 3:
        raise InvalidArgumentType(
            f"coords must be a tuple (cx, cy, cz), got {coords!r}", parameter="coords"
        )
    for name, value in zip(("cx", "cy", "cz"), coords, strict=True):
        _check_int(value, name)
    if not isinstance(fmt, str) or not _FORMAT.fullmatch(fmt):
        raise InvalidArgumentValue(
            f"fmt must be a lowercase name like 'glb', got {fmt!r}", parameter="fmt"
        )
    _check_int(lod, "lod")
    if lod < 0:
        raise InvalidArgumentValue(f"lod must not be negative, got {lod}", parameter="lod")
    cx, cy, cz = coords
    level = (f"lod{lod}",) if lod else ()
    key = ":".join(
        (
            KEY_NAMESPACE,
            f"v{GENERATOR_VERSION}",
            config_digest,
            str(seed),
            str(chunk_size),
            *level,
            f"{cx},{cy},{cz}",
            fmt,
            canonical_options(options or {}),
        )
    )
    return ChunkKey(key=key, etag=etag_of(key))


def map_key(*, config_digest: str, seed: int, x: int, z: int, size: int, scale: int) -> ChunkKey:
    """The key and ETag of a top-down map picture (``worldgen.terrain.topdown``), centred on (x, z).

    Layout: ``wg:v<GENERATOR_VERSION>:<config digest>:<seed>:map:<x>,<z>:<size>:<scale>``; the
    ``map`` field keeps map keys apart from chunk keys (whose field there is a chunk size).
    """
    if not isinstance(config_digest, str) or not _DIGEST.fullmatch(config_digest):
        raise InvalidArgumentValue(
            f"config_digest must be 16 to 128 lowercase hex digits, got {config_digest!r}",
            parameter="config_digest",
        )
    for name, value in (("seed", seed), ("x", x), ("z", z), ("size", size), ("scale", scale)):
        _check_int(value, name)
    fields = (KEY_NAMESPACE, f"v{GENERATOR_VERSION}", config_digest, str(seed), "map")
    key = ":".join((*fields, f"{x},{z}", str(size), str(scale)))
    return ChunkKey(key=key, etag=etag_of(key))


def canonical_options(options: Mapping[str, OptionValue]) -> str:
    """Return the options as ``name=value`` pairs sorted by name and joined by ``&``, or ``-``."""
    if not options:
        return NO_OPTIONS
    pairs = []
    for name in sorted(options):
        if not isinstance(name, str) or not _OPTION_NAME.fullmatch(name):
            raise InvalidArgumentValue(
                f"option names must be lowercase identifiers, got {name!r}", parameter="options"
            )
        pairs.append(f"{name}={_option_text(name, options[name])}")
    return "&".join(pairs)


def etag_of(key: str) -> str:
    """Return the strong ETag of ``key``: 32 hex digits of its BLAKE2b-128, in double quotes."""
    digest = hashlib.blake2b(key.encode(), digest_size=ETAG_DIGEST_BYTES).hexdigest()
    return f'"{digest}"'


def _option_text(name: str, value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise InvalidArgumentValue(
                f"option {name} must be finite, got {value}", parameter="options"
            )
        return repr(value)
    if isinstance(value, str) and _OPTION_TEXT.fullmatch(value):
        return value
    raise InvalidArgumentType(
        f"option {name} must be a bool, int, finite float or a string of letters, digits and "
        f"'._+-', got {value!r}",
        parameter="options",
    )


def _check_int(value: object, name: str) -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        raise InvalidArgumentType(
            f"{name} must be an int, got {type(value).__name__} {value!r}", parameter=name
        )
