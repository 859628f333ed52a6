"""Noise textures over the chunk store: validated, keyed, rendered once, cached like chunks.

What ``GET /v1/noise/{family}.png`` calls. :func:`prepare_texture` checks a request
(:func:`worldgen.noise.texture.check_texture`, plus the service's smaller size bound) and names
its bytes before they exist; :func:`fetch_texture` answers from the store's tiers or renders the
PNG once, on the service's background lane, and stores it. The key is readable, like a chunk's::

    wg:v<GENERATOR_VERSION>:noise:<family>:<seed>:<size>:<frequency>:<octaves>:<period>

    wg:v1:noise:perlin:42:256:0.03125:4:256

``noise`` stands where a chunk key has its config digest (hex digits only), so texture keys and
chunk keys never meet; the frequency is its ``repr`` (round-trips), a missing period is ``-``.
The ETag is the key's hash (:func:`worldgen.service.keys.etag_of`).
"""

from __future__ import annotations

import dataclasses
import functools
import time

from worldgen.errors import InvalidArgumentValue
from worldgen.formats.compression import IDENTITY
from worldgen.noise import texture
from worldgen.service.chunks import ChunkService
from worldgen.service.keys import KEY_NAMESPACE, NO_OPTIONS, ChunkKey, etag_of
from worldgen.service.request import ChunkResult
from worldgen.service.work import Cost, Runner
from worldgen.store import StoredValue
from worldgen.store.tiered import Answer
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


TEXTURE_PRIOR_MS_PER_SAMPLE = 4e-5
"""A texture's expected milliseconds per sample and octave before its size was measured."""


async def fetch_texture(service: ChunkService, prepared: PreparedTexture) -> ChunkResult:
    """The texture's PNG from ``service``'s store, or rendered once (single flight, on the
    background lane: chunk work goes first), stored behind the response and returned with
    ``cache="miss"``; ``Overloaded`` when the lane is full."""
    spec = prepared.spec
    key = prepared.key.key

    def answer(value: StoredValue, answered_by: Answer) -> ChunkResult:
        return ChunkResult(
            value.data, CONTENT_TYPE, prepared.etag, IDENTITY, answered_by, value.generation_ms
        )

    async def render(runner: Runner | None) -> ChunkResult:
        assert runner is not None  # work of a lane
        started = time.perf_counter()
        data = await runner.run(texture.texture_png, spec)
        value = StoredValue(
            data, CONTENT_TYPE, prepared.etag, (time.perf_counter() - started) * 1e3
        )
        await service.store.put(key, value, behind=True)
        return answer(value, "miss")

    samples = spec.size * spec.size * max(1, spec.octaves)
    return await service.board.share(
        key,
        render,
        lookup=functools.partial(service.stored, key, answer),
        lane=service.background_lane,
        cost=Cost("texture", f"{spec.size}:{spec.octaves}", samples * TEXTURE_PRIOR_MS_PER_SAMPLE),
        what=f"{spec.family} texture",
    )
