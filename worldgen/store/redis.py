"""A Redis store shared by a fleet of replicas, on the asyncio client of redis-py.

Values are checksummed envelopes (:mod:`worldgen.store.integrity`) under ``key_prefix + key``,
with an optional TTL. Every call is bounded: ``connect_timeout`` for a new connection,
``pool_timeout`` for a free connection from the pool (``BlockingConnectionPool``, at most
``max_connections``), ``socket_timeout`` for each reply, and an overall deadline of their sum
on top, in case a stage ignores its own. redis-py's own retries are off (its client default is
ten retries with back-off, seconds of waiting on a dead server): the tiered store's circuit
breaker decides when to try again.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Awaitable
from typing import TypeVar

import redis.asyncio
import redis.exceptions
from redis.asyncio.retry import Retry
from redis.backoff import NoBackoff

from worldgen.errors import CorruptEntry, StoreError
from worldgen.store.base import Stats, StoreCounters, StoredValue
from worldgen.store.integrity import decode_envelope, encode_envelope
from worldgen.store.urls import redact, scrub

logger = logging.getLogger("worldgen.store")

DEFAULT_SOCKET_TIMEOUT = 0.1
"""Seconds to wait for a reply: a 100 KB GET on a LAN takes about a millisecond, so a tenth of
a second means the server is stalled, not busy. It is also what every request in flight when
Redis stalls waits before its lookup fails (the read breaker opens on the third such failure,
so later requests skip Redis): 100 ms keeps those requests' latency, and so p99 during a
stall, well under 250 ms; at 0.5 s a 1 s stall measured p99 520 ms."""
DEFAULT_CONNECT_TIMEOUT = 0.1
"""Seconds to establish a connection: a loopback or LAN handshake takes well under a
millisecond, and a refused connection fails at once anyway."""
DEFAULT_POOL_TIMEOUT = 0.1
"""Seconds to wait for a free pooled connection before failing the call: as long as a
reply may take, since a connection is busy for at most that long."""
DEFAULT_MAX_CONNECTIONS = 32
"""Connections per process; more concurrent calls wait for one (up to ``pool_timeout``)."""

T = TypeVar("T")

_BACKEND_ERRORS = (redis.exceptions.RedisError, OSError, TimeoutError)
"""Connection refused or reset, timeouts, and error replies (out of memory, read-only replica)."""


class RedisStore:
    """A ``ChunkStore`` on Redis; connections are opened lazily, on the running event loop.

    Parameters
    ----------
    url : str
        A redis-py URL, e.g. ``redis://redis:6379/0``; ``self.url`` keeps it without its
        password (:func:`worldgen.store.urls.redact`), as every message shows it.
    key_prefix : str
        Prepended to every key, to share one Redis between deployments.
    ttl_seconds : int or None
        Expiry of stored values in seconds; None keeps them until Redis evicts them (run Redis
        with a ``maxmemory`` and an ``allkeys-lru`` policy for a bounded cache).
    socket_timeout, connect_timeout, pool_timeout : float
        Seconds; see the module docstring.
    max_connections : int
        Size of the connection pool.
    """

    def __init__(
        self,
        url: str,
        *,
        key_prefix: str = "",
        ttl_seconds: int | None = None,
        socket_timeout: float = DEFAULT_SOCKET_TIMEOUT,
        connect_timeout: float = DEFAULT_CONNECT_TIMEOUT,
        pool_timeout: float = DEFAULT_POOL_TIMEOUT,
        max_connections: int = DEFAULT_MAX_CONNECTIONS,
    ) -> None:
        if ttl_seconds is not None and ttl_seconds < 1:
            raise ValueError(f"ttl_seconds must be at least 1 or None, got {ttl_seconds}")
        self.url = redact(url)
        self._secret_url = url  # only to scrub the password out of client errors
        self.key_prefix = key_prefix
        self.ttl_seconds = ttl_seconds
        self._deadline = socket_timeout + connect_timeout + pool_timeout
        pool = redis.asyncio.BlockingConnectionPool.from_url(
            url,
            max_connections=max_connections,
            timeout=pool_timeout,
            socket_timeout=socket_timeout,
            socket_connect_timeout=connect_timeout,
            retry=Retry(NoBackoff(), retries=0),
        )
        self._client = redis.asyncio.Redis.from_pool(pool)  # the client owns and closes the pool
        self._counters = StoreCounters()

    async def get(self, key: str) -> StoredValue | None:
        """Return the verified value under ``key``; None if absent or corrupt (then deleted)."""
        raw = await self._call(self._client.get(self.key_prefix + key))
        if raw is None:
            self._counters.misses += 1
            return None
        try:
            if not isinstance(raw, bytes):
                raise CorruptEntry(f"entry {key!r}: a {type(raw).__name__}, not bytes")
            value = decode_envelope(key, raw)
        except CorruptEntry as error:
            self._counters.corrupt += 1
            logger.warning("redis store: deleting corrupt entry: %s", error)
            # as the disk store does: a failed delete is counted (in errors); the entry is
            # found corrupt again on the next read, and this read is still a miss
            with contextlib.suppress(StoreError):
                await self._call(self._client.delete(self.key_prefix + key))
            return None
        self._counters.hits += 1
        self._counters.bytes_read += len(raw)
        return value

    async def put(self, key: str, value: StoredValue) -> None:
        """Store ``value`` under ``key`` with the store's TTL."""
        envelope = encode_envelope(key, value)
        await self._call(self._client.set(self.key_prefix + key, envelope, ex=self.ttl_seconds))
        self._counters.puts += 1
        self._counters.bytes_written += len(envelope)

    async def delete(self, key: str) -> bool:
        """Remove ``key``; return whether it was present."""
        deleted = bool(await self._call(self._client.delete(self.key_prefix + key)))
        self._counters.deletes += deleted
        return deleted

    async def contains(self, key: str) -> bool:
        """Return whether ``key`` is present (its value is not read or verified)."""
        return bool(await self._call(self._client.exists(self.key_prefix + key)))

    def stats(self) -> Stats:
        """The common counters."""
        return self._counters.as_stats()

    async def close(self) -> None:
        """Close the client and every pooled connection."""
        await self._client.aclose()

    async def _call(self, command: Awaitable[T]) -> T:
        try:
            async with asyncio.timeout(self._deadline):
                return await command
        except _BACKEND_ERRORS as error:
            self._counters.errors += 1
            detail = scrub(repr(error), self._secret_url)
            raise StoreError(f"redis store {self.url}: {detail}") from error
