"""The embedded default store: a diskcache (SQLite) directory shared by the local processes.

It survives restarts and is safe for several processes at once (the worker processes of one
server, the CLI's pre-generation workers): SQLite in WAL mode serialises writers and never
blocks readers. diskcache's settings, and why:

- ``eviction_policy="least-recently-stored"``: a read is a pure SELECT. With
  ``least-recently-used`` every hit would be a write transaction, and all worker processes'
  hits would queue on SQLite's one write lock. The memory tier above gives recency anyway.
- ``size_limit``: the bound on the directory's volume (database pages plus value files);
  diskcache culls the oldest entries on each write once the volume exceeds it.
- ``disk_min_file_size`` (default 1 MiB): values smaller than this live in the database's pages,
  larger ones in separate files. Measured here, keeping 32 KB and 100 KB values in SQLite
  halves the get time of 32 KB values (21 vs 49 us) and the put time of both, so typical
  chunks stay in the database.
- ``timeout`` (SQLite's busy timeout, default 0.5 s instead of diskcache's 60 s): the longest a
  call waits for another process's write lock before failing with ``diskcache.Timeout``.
- ``statistics`` and ``tag_index`` off: the store keeps its own counters and uses no tags.

Threads: a get or contains runs on the caller's thread (the event loop). It takes 20 to 60 us
plus the checksum, less than the 107 us a hop to a worker thread was measured to cost. A put
or delete is a write that may wait for the lock, so it runs on a private writer thread. Open
one ``DiskStore`` per process (the database is opened lazily on first use, so one made before
a fork is safe as long as it was not used).

The writer's queue, so that a busy disk is not taken for a broken one:

- It is bounded: at most ``max_queued_writes`` writes wait or run at once. A write beyond
  that is refused at once with ``StoreBusy`` and counted in ``busy``; the tiered store skips
  it without counting a failure (a cache may drop a write; a caller that must not, such as
  pre-generation, sees the refusal). The default lets a full burst of the tiered store's
  background writes through.
- A write's deadline runs from when the writer thread starts it, not from when it was queued:
  time spent behind other writes is not the disk failing. Waiting in the queue is not timed;
  the queue's bound limits it. A write that hangs (a stuck network mount) holds up the writes
  queued behind it; its own caller fails at the deadline, and once the queue is full further
  writes are refused as busy, so memory stays bounded and reads go on.
- A queued write is never cancelled: once accepted it runs, even if its caller goes away or
  stops waiting after the deadline (the expired deadline counts as an error; the write's own
  outcome is then dropped).
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import logging
import os
import sqlite3
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import diskcache

from worldgen.errors import CorruptEntry, StoreBusy, StoreError
from worldgen.store.base import Stats, StoreCounters, StoredValue
from worldgen.store.integrity import decode_envelope, encode_envelope

logger = logging.getLogger("worldgen.store")

DEFAULT_SIZE_LIMIT = 2 * 2**30
"""2 GiB: about 20,000 typical 100 KB chunks, far more than the memory tier holds."""
DEFAULT_MIN_FILE_SIZE = 2**20
"""1 MiB: typical chunks (30 to 300 KB) stay in SQLite, which serves them faster (see above)."""
DEFAULT_SQLITE_TIMEOUT = 0.5
"""Seconds to wait for another process's write lock; writes take well under a millisecond."""
WRITE_DEADLINE_MARGIN_SECONDS = 1.0
"""Beyond the busy timeout, time allowed for the write itself (once started) before the
caller gives up on it."""
DEFAULT_MAX_QUEUED_WRITES = 512
"""Writes waiting or running on the writer thread before more are refused as busy: as many as
the tiered store keeps in the background (``MAX_BACKGROUND_WRITES``), so a full burst of
write-behind puts is queued, not dropped; about 50 MB of typical chunks at most."""
_EVICTION_POLICY = "least-recently-stored"

_BACKEND_ERRORS = (sqlite3.Error, OSError, diskcache.Timeout)
"""What diskcache raises when the disk or database fails: damaged or locked database, disk full,
read-only file system, a lock held past the timeout."""

T = TypeVar("T")


def default_cache_dir() -> Path:
    """The disk cache the server uses by default: ``$XDG_CACHE_HOME/worldgen`` or
    ``~/.cache/worldgen``."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "worldgen"


class DiskStore:
    """A ``ChunkStore`` on a diskcache directory; values are checksummed envelopes.

    Parameters
    ----------
    directory : str or os.PathLike
        The cache directory (created if missing).
    size_limit : int
        Bound on the directory's volume in bytes.
    min_file_size : int
        Envelopes of at least this many bytes are kept in separate files.
    sqlite_timeout : float
        SQLite busy timeout in seconds.
    max_queued_writes : int
        Writes waiting or running on the writer thread before more are refused (``StoreBusy``).
    """

    def __init__(
        self,
        directory: str | os.PathLike[str],
        *,
        size_limit: int = DEFAULT_SIZE_LIMIT,
        min_file_size: int = DEFAULT_MIN_FILE_SIZE,
        sqlite_timeout: float = DEFAULT_SQLITE_TIMEOUT,
        max_queued_writes: int = DEFAULT_MAX_QUEUED_WRITES,
    ) -> None:
        if max_queued_writes < 1:
            raise ValueError(f"max_queued_writes must be at least 1, got {max_queued_writes}")
        self.directory = os.fspath(directory)
        self.size_limit = size_limit
        self._settings = {
            "size_limit": size_limit,
            "disk_min_file_size": min_file_size,
            "eviction_policy": _EVICTION_POLICY,
            "statistics": 0,
            "tag_index": 0,
        }
        self._sqlite_timeout = sqlite_timeout
        self._cache: diskcache.Cache | None = None
        self._open_lock = threading.Lock()
        # one writer thread: writes serialise on SQLite's lock anyway, and its connection
        # (diskcache keeps one per thread) can then be closed from that thread by ``close``
        self._writer = concurrent.futures.ThreadPoolExecutor(
            max_workers=1, thread_name_prefix="worldgen-disk-store"
        )
        self._counters = StoreCounters()
        self.max_queued_writes = max_queued_writes
        self._queued = 0  # writes accepted and not yet finished, under _queue_lock
        self._queue_lock = threading.Lock()
        self._busy = 0

    async def get(self, key: str) -> StoredValue | None:
        """Return the verified value under ``key``; None if absent or corrupt (then deleted)."""
        raw = self._read(lambda cache: cache.get(key, retry=False))
        if raw is None:
            self._counters.misses += 1
            return None
        try:
            if not isinstance(raw, bytes):
                raise CorruptEntry(f"entry {key!r}: a {type(raw).__name__}, not bytes")
            value = decode_envelope(key, raw)
        except CorruptEntry as error:
            await self._discard(key, error)
            return None
        self._counters.hits += 1
        self._counters.bytes_read += len(raw)
        return value

    async def put(self, key: str, value: StoredValue) -> None:
        """Write ``value`` under ``key`` on the writer thread; diskcache evicts past the limit."""
        envelope = encode_envelope(key, value)
        await self._write(lambda cache: cache.set(key, envelope, retry=False))
        self._counters.puts += 1
        self._counters.bytes_written += len(envelope)

    async def delete(self, key: str) -> bool:
        """Remove ``key``; return whether it was present."""
        deleted = bool(await self._write(lambda cache: cache.delete(key, retry=False)))
        self._counters.deletes += deleted
        return deleted

    async def contains(self, key: str) -> bool:
        """Return whether ``key`` is present (its value is not read or verified)."""
        return bool(self._read(lambda cache: key in cache))

    def stats(self) -> Stats:
        """Counters, ``size_limit``, the writer's queue (``write_queue`` now, ``busy``: writes
        refused when it was full) and, once the database is open and readable, ``volume``."""
        stats: Stats = {
            **self._counters.as_stats(),
            "size_limit": self.size_limit,
            "write_queue": self._queued,
            "max_queued_writes": self.max_queued_writes,
            "busy": self._busy,
        }
        if self._cache is not None:
            # a failing database shows in ``errors``; stats must not raise
            with contextlib.suppress(*_BACKEND_ERRORS):
                stats["volume"] = self._cache.volume()
        return stats

    async def close(self) -> None:
        """Finish pending writes, stop the writer thread and close the database.

        The last connection to close checkpoints SQLite's write-ahead log into ``cache.db``.
        """
        cache = self._cache
        if cache is not None:
            await asyncio.get_running_loop().run_in_executor(self._writer, cache.close)
        self._writer.shutdown(wait=True)
        if cache is not None:
            cache.close()

    def _on_cache(self, operation: Callable[[diskcache.Cache], T]) -> T:
        """Run ``operation`` on the (lazily opened) cache; backend errors become StoreError."""
        try:
            return operation(self._open())
        except _BACKEND_ERRORS as error:
            raise StoreError(f"disk store {self.directory}: {error!r}") from error

    def _read(self, operation: Callable[[diskcache.Cache], T]) -> T:
        try:
            return self._on_cache(operation)
        except StoreError:
            self._counters.errors += 1
            raise

    async def _write(self, operation: Callable[[diskcache.Cache], T]) -> T:
        """Queue ``operation`` on the writer thread and await it, with a deadline from its start.

        Raises ``StoreBusy`` at once when the queue is full, ``StoreError`` when the write
        fails or runs past its deadline. Neither the deadline nor the caller's cancellation
        cancels an accepted write.
        """
        with self._queue_lock:
            if self._queued >= self.max_queued_writes:
                self._busy += 1
                raise StoreBusy(
                    f"disk store {self.directory}: {self._queued} writes queued "
                    f"(limit {self.max_queued_writes}); write skipped"
                )
            self._queued += 1
        loop = asyncio.get_running_loop()
        started: asyncio.Future[None] = loop.create_future()

        def run() -> T:
            with contextlib.suppress(RuntimeError):  # the loop may be gone: write all the same
                loop.call_soon_threadsafe(_resolve, started)
            try:
                return self._on_cache(operation)
            finally:
                with self._queue_lock:
                    self._queued -= 1

        future = loop.run_in_executor(self._writer, run)
        future.add_done_callback(_retrieve)  # a write nobody awaits any more still finishes
        deadline = self._sqlite_timeout + WRITE_DEADLINE_MARGIN_SECONDS
        try:
            await asyncio.shield(started)
            async with asyncio.timeout(deadline):
                return await asyncio.shield(future)
        except StoreError:
            self._counters.errors += 1
            raise
        except TimeoutError as error:
            self._counters.errors += 1
            raise StoreError(
                f"disk store {self.directory}: a write took over {deadline} s once started"
            ) from error

    async def _discard(self, key: str, error: CorruptEntry) -> None:
        self._counters.corrupt += 1
        logger.warning("disk store %s: deleting corrupt entry: %s", self.directory, error)
        # a failed delete is counted; the entry is found corrupt again on the next read
        with contextlib.suppress(StoreError):
            await self._write(lambda cache: cache.delete(key, retry=False))

    def _open(self) -> diskcache.Cache:
        with self._open_lock:
            if self._cache is None:
                self._cache = diskcache.Cache(
                    self.directory, timeout=self._sqlite_timeout, **self._settings
                )
            return self._cache


def _resolve(started: asyncio.Future[None]) -> None:
    if not started.done():
        started.set_result(None)


def _retrieve(future: asyncio.Future[Any]) -> None:
    """Mark the outcome of a write as seen: its caller reports it, or has gone away."""
    if not future.cancelled():
        future.exception()
