"""A PostgreSQL store: the durable shared tier, on asyncpg.

Redis is a cache that evicts; this is a store that keeps what it is given: regions pre-generated
beyond Redis memory, and chunks of custom world configs. One table maps a key to its value in a
checksummed envelope (:mod:`worldgen.store.integrity`, the same bytes the disk and Redis tiers
keep); the payload is the body as the service sends it, already compressed per encoding, and
PostgreSQL's TOAST compresses what still compresses (raw voxels)::

    CREATE TABLE worldgen_chunks (key text PRIMARY KEY, value bytea NOT NULL)

Values are immutable (a key names one generator version's bytes), so a put is ``INSERT ... ON
CONFLICT DO NOTHING``: replicas writing the same chunk concurrently neither fail nor rewrite
it. A corrupt entry is deleted on read, so the next put stores it again.

Every call is bounded: ``connect_timeout`` to open a connection, ``acquire_timeout`` for a free
one from the pool (at most ``max_connections``), ``command_timeout`` for the statement, and an
overall deadline of their sum. A connection broken by a server restart fails its call (a
``StoreError``) and is replaced on the next; the tiered store's breaker decides when to try
again. asyncpg rather than psycopg 3: it speaks the binary protocol natively (a bytea arrives
as bytes with no text decoding), which keeps a 100 KB hit near the 1.5 ms loopback budget, and
its pool has the acquire and command timeouts this tier needs built in.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import re
from collections.abc import Awaitable, Callable
from typing import Any, TypeVar

import asyncpg

from worldgen.errors import CorruptEntry, StoreError
from worldgen.store.base import Stats, StoreCounters, StoredValue
from worldgen.store.integrity import decode_envelope, encode_envelope
from worldgen.store.urls import redact, scrub

logger = logging.getLogger("worldgen.store")

DEFAULT_TABLE = "worldgen_chunks"
DEFAULT_CONNECT_TIMEOUT = 2.0
"""Seconds to open a connection (TCP, startup, authentication): ten times a loopback connect,
short enough that a dead server costs one slow request per breaker cool-down."""
DEFAULT_ACQUIRE_TIMEOUT = 0.5
"""Seconds to wait for a free pooled connection before failing the call."""
DEFAULT_COMMAND_TIMEOUT = 1.0
"""Seconds for one statement: a 100 KB read takes about a millisecond on a LAN."""
DEFAULT_MAX_CONNECTIONS = 8
"""Connections per process: PostgreSQL spends a process per connection, so a fleet of replicas
stays well under its default ``max_connections`` of 100."""
_IDENTIFIER = re.compile(r"^[a-z_][a-z0-9_]{0,62}$")
"""A table name that needs no quoting (PostgreSQL's limit is 63 bytes)."""

T = TypeVar("T")

_BACKEND_ERRORS = (asyncpg.PostgresError, asyncpg.InterfaceError, OSError, TimeoutError)
"""Refused or reset connections, timeouts, closed pools and server error replies."""


class PostgresStore:
    """A ``ChunkStore`` on PostgreSQL; the pool opens lazily, on the running event loop.

    Parameters
    ----------
    url : str
        A libpq-style URL, e.g. ``postgresql://worldgen@db:5432/worldgen``.
    table : str
        The table's name (lower-case letters, digits and underscores); created if missing.
    connect_timeout, acquire_timeout, command_timeout : float
        Seconds; see the module docstring.
    max_connections : int
        Size of the connection pool.
    """

    def __init__(
        self,
        url: str,
        *,
        table: str = DEFAULT_TABLE,
        connect_timeout: float = DEFAULT_CONNECT_TIMEOUT,
        acquire_timeout: float = DEFAULT_ACQUIRE_TIMEOUT,
        command_timeout: float = DEFAULT_COMMAND_TIMEOUT,
        max_connections: int = DEFAULT_MAX_CONNECTIONS,
    ) -> None:
        if not _IDENTIFIER.match(table):
            raise ValueError(f"table must match {_IDENTIFIER.pattern}, got {table!r}")
        if max_connections < 1:
            raise ValueError(f"max_connections must be at least 1, got {max_connections}")
        self.url = url
        self.table = table
        self._connect_timeout = connect_timeout
        self._acquire_timeout = acquire_timeout
        self._command_timeout = command_timeout
        self._max_connections = max_connections
        self._deadline = connect_timeout + acquire_timeout + command_timeout
        self._pool: asyncpg.Pool | None = None
        self._opening = asyncio.Lock()
        self._counters = StoreCounters()
        self._sql = {
            "get": f"SELECT value FROM {table} WHERE key = $1",
            "put": f"INSERT INTO {table} (key, value) VALUES ($1, $2) ON CONFLICT (key) DO NOTHING",
            "delete": f"DELETE FROM {table} WHERE key = $1",
            "contains": f"SELECT EXISTS (SELECT 1 FROM {table} WHERE key = $1)",
        }

    async def get(self, key: str) -> StoredValue | None:
        """Return the verified value under ``key``; None if absent or corrupt (then deleted)."""
        raw = await self._call(lambda db: db.fetchval(self._sql["get"], key))
        if raw is None:
            self._counters.misses += 1
            return None
        try:
            value = decode_envelope(key, raw)
        except CorruptEntry as error:
            self._counters.corrupt += 1
            logger.warning("postgres store: deleting corrupt entry: %s", error)
            with contextlib.suppress(StoreError):  # counted in errors; still a miss
                await self._call(lambda db: db.execute(self._sql["delete"], key))
            return None
        self._counters.hits += 1
        self._counters.bytes_read += len(raw)
        return value

    async def put(self, key: str, value: StoredValue) -> None:
        """Store ``value`` under ``key`` unless the key is present already (values are
        immutable: the same key always names the same bytes)."""
        envelope = encode_envelope(key, value)
        await self._call(lambda db: db.execute(self._sql["put"], key, envelope))
        self._counters.puts += 1
        self._counters.bytes_written += len(envelope)

    async def delete(self, key: str) -> bool:
        """Remove ``key``; return whether it was present."""
        status: str = await self._call(lambda db: db.execute(self._sql["delete"], key))
        deleted = status == "DELETE 1"
        self._counters.deletes += deleted
        return deleted

    async def contains(self, key: str) -> bool:
        """Return whether ``key`` is present (its value is not read or verified)."""
        return bool(await self._call(lambda db: db.fetchval(self._sql["contains"], key)))

    def stats(self) -> Stats:
        """The common counters."""
        return self._counters.as_stats()

    async def close(self) -> None:
        """Close every pooled connection (waiting at most the command timeout for each)."""
        if self._pool is None:
            return
        pool, self._pool = self._pool, None
        try:
            async with asyncio.timeout(self._command_timeout):
                await pool.close()
        except (*_BACKEND_ERRORS, asyncio.CancelledError):
            pool.terminate()

    async def _call(self, statement: Callable[[Any], Awaitable[T]]) -> T:
        try:
            async with asyncio.timeout(self._deadline):
                pool = await self._open()
                async with pool.acquire(timeout=self._acquire_timeout) as connection:
                    return await statement(connection)
        except _BACKEND_ERRORS as error:
            self._counters.errors += 1
            message = scrub(repr(error), self.url)
            raise StoreError(f"postgres store {redact(self.url)}: {message}") from error

    async def _open(self) -> asyncpg.Pool:
        """The pool, created with the table on first use (and again after a failed start)."""
        if self._pool is not None:
            return self._pool
        async with self._opening:
            if self._pool is None:
                pool = await asyncpg.create_pool(
                    self.url,
                    min_size=0,
                    max_size=self._max_connections,
                    timeout=self._connect_timeout,
                    command_timeout=self._command_timeout,
                )
                try:
                    await _create_table(pool, self.table)
                except BaseException:
                    pool.terminate()
                    raise
                self._pool = pool
        return self._pool


async def _create_table(pool: asyncpg.Pool, table: str) -> None:
    """Create the table if missing; replicas racing to create it are fine."""
    statement = f"CREATE TABLE IF NOT EXISTS {table} (key text PRIMARY KEY, value bytea NOT NULL)"
    # two sessions running CREATE TABLE IF NOT EXISTS at once can both pass the check; the
    # loser fails on the catalog's unique index, and the table exists either way
    with contextlib.suppress(asyncpg.UniqueViolationError, asyncpg.DuplicateTableError):
        await pool.execute(statement)
