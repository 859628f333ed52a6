"""The chunk store protocol, the stored value and the counters every store keeps.

A store maps a key (a string, from :func:`worldgen.service.keys.chunk_key` in the service) to a
:class:`StoredValue`: the encoded chunk's bytes plus the metadata the HTTP service sends with
them. The protocol is asynchronous because the service is: a memory hit is a coroutine that
never suspends (about a microsecond), a Redis call awaits the network, and a disk store decides
per call whether a worker thread is worth its cost (see :mod:`worldgen.store.disk`). Callers
outside an event loop (the CLI, scripts) drive a store with ``asyncio.run``.

Every method but ``stats`` may raise :class:`worldgen.errors.StoreError` when the backend fails
(a connection refused, a timeout, a damaged database); a corrupt entry is not a failure: the
store counts it, deletes it and answers a miss. :class:`worldgen.store.tiered.TieredStore`
turns failures into a bypass behind a circuit breaker.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping
from typing import Protocol, runtime_checkable

StatValue = int | float | str
Stats = dict[str, StatValue]


@dataclasses.dataclass(frozen=True, slots=True)
class StoredValue:
    """An encoded chunk and its metadata, immutable.

    Attributes
    ----------
    data : bytes
        The encoded chunk (a GLB, voxels, ...), exactly the response body.
    content_type : str
        Its media type, e.g. ``model/gltf-binary``; ASCII, at most 255 bytes.
    etag : str
        The strong ETag of its key, quotes included (:func:`worldgen.service.keys.chunk_key`);
        ASCII, at most 255 bytes.
    generation_ms : float
        How long generating and encoding took, in milliseconds.
    created_at : float
        When it was generated, in seconds since the Unix epoch.
    """

    data: bytes
    content_type: str
    etag: str
    generation_ms: float = 0.0
    created_at: float = dataclasses.field(default_factory=time.time)


@runtime_checkable
class ChunkStore(Protocol):
    """What the service needs from a cache tier (or from a stack of them)."""

    async def get(self, key: str) -> StoredValue | None:
        """Return the value stored under ``key``, or None if absent (or found corrupt)."""
        ...

    async def put(self, key: str, value: StoredValue) -> None:
        """Store ``value`` under ``key``, replacing any previous value."""
        ...

    async def delete(self, key: str) -> bool:
        """Remove ``key``; return whether it was present."""
        ...

    async def contains(self, key: str) -> bool:
        """Return whether ``key`` is present (without reading or verifying its value)."""
        ...

    def stats(self) -> Mapping[str, object]:
        """Return a plain dict of counters, cheap enough for every metrics scrape."""
        ...

    async def close(self) -> None:
        """Release connections, files and threads; the store is unusable afterwards."""
        ...


@dataclasses.dataclass(slots=True)
class StoreCounters:
    """The counters every store reports; each store updates them from one thread at a time.

    ``errors`` counts backend failures (each raised as ``StoreError``); ``corrupt`` counts
    entries that failed their integrity check and were deleted.
    """

    hits: int = 0
    misses: int = 0
    puts: int = 0
    deletes: int = 0
    errors: int = 0
    corrupt: int = 0
    bytes_read: int = 0
    bytes_written: int = 0

    def as_stats(self) -> Stats:
        """Return the counters as a new plain dict."""
        return dataclasses.asdict(self)
