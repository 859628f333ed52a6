"""Noise textures over the chunk store: validated, keyed, rendered once, cached like chunks.

What ``GET /v1/noise/{family}.png`` calls. :func:`prepare_texture` checks a request
(:func:`worldgen.noise.texture.check_texture`, plus the service's smaller size bound) and names
its bytes before they exist; :func:`fetch_texture` answers from the store's tiers or renders the
PNG on a thread and stores it. The key is readable, like a chunk's::

    wg:v<GENERATOR_VERSION>:noise:<family>:<seed>:<size>:<frequency>:<octaves>:<period>

    wg:v1:noise:perlin:42:256:0.03125:4:256

``noise`` stands where a chunk key has its config digest (hex digits only), so texture keys and
chunk keys never meet; the frequency is its ``repr`` (round-trips), a missing period is ``-``.
The ETag is the key's hash (:func:`worldgen.service.keys.etag_of`).
"""

from __future__ import annotations

import asyncio
import dataclasses

from worldgen.errors import InvalidArgumentValue
from worldgen.formats.compression import IDENTITY
from worldgen.noise import texture
from worldgen.service.keys import KEY_NAMESPACE, NO_OPTIONS, ChunkKey, etag_of
from worldgen.service.request import ChunkResult
from worldgen.store import StoredValue, TieredStore
from worldgen.version import GENERATOR_VERSION

MAX_SIZE = 1024
"""Largest texture the service renders: at most 16 octaves of 1024^2 samples, about a second of
one core, for any request."""
KEY_KIND = "noise"
CONTENT_TYPE = "image/png"


@dataclasses.dataclass(frozen=True)
class TextureRequest:
    """A still noise texture (see :mod:`worldgen.noise.texture`)."""

    family: str
    seed: int
    size: int = 256
    frequency: float = 1 / 32
    octaves: int = 1
    period: int | None = None


@dataclasses.dataclass(frozen=True)
class PreparedTexture:
    """A validated texture request with its key."""

    spec: texture.TextureSpec
    key: ChunkKey

    @property
    def etag(self) -> str:
        """The texture's strong ETag."""
        return self.key.etag


def texture_key(spec: texture.TextureSpec) -> ChunkKey:
    """The key and ETag of a still texture (layout in the module docstring)."""
    period = NO_OPTIONS if spec.period is None else str(spec.period)
    fields = (KEY_NAMESPACE, f"v{GENERATOR_VERSION}", KEY_KIND, spec.family, str(spec.seed))
    key = ":".join((*fields, str(spec.size), repr(spec.frequency), str(spec.octaves), period))
    return ChunkKey(key=key, etag=etag_of(key))


def prepare_texture(request: TextureRequest) -> PreparedTexture:
    """Validate ``request`` and compute its key (no I/O); raise the library's errors."""
    spec = texture.check_texture(
        request.family,
        request.seed,
        request.size,
        request.frequency,
        request.octaves,
        request.period,
    )
    if spec.size > MAX_SIZE:
        raise InvalidArgumentValue(
            f"size must be in [1, {MAX_SIZE}] here, got {spec.size}", parameter="size"
        )
    return PreparedTexture(spec=spec, key=texture_key(spec))


async def fetch_texture(store: TieredStore, prepared: PreparedTexture) -> ChunkResult:
    """The texture's PNG from ``store``, or rendered on a thread (the loop stays free), stored
    behind the response and returned with ``cache="miss"``."""
    lookup = await store.lookup(prepared.key.key)
    if lookup.value is not None:
        value = lookup.value
        return ChunkResult(
            value.data, CONTENT_TYPE, prepared.etag, IDENTITY, lookup.answered_by,
            value.generation_ms,
        )  # fmt: skip
    loop = asyncio.get_running_loop()
    started = loop.time()
    data = await asyncio.to_thread(texture.texture_png, prepared.spec)
    elapsed_ms = (loop.time() - started) * 1000.0
    await store.put(
        prepared.key.key, StoredValue(data, CONTENT_TYPE, prepared.etag, elapsed_ms), behind=True
    )
    return ChunkResult(data, CONTENT_TYPE, prepared.etag, IDENTITY, "miss", elapsed_ms)
