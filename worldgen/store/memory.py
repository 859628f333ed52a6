"""An in-process LRU store bounded by the bytes it holds.

The fastest tier: a hit is a dictionary lookup under a lock, with no copy and no verification
(values arrive already verified, from generation or from a slower tier that checked them).
Thread-safe, so the service's event loop and the CLI's worker threads may share one.
"""

from __future__ import annotations

import threading
from collections import OrderedDict

from worldgen.store.base import Stats, StoreCounters, StoredValue

DEFAULT_MAX_BYTES = 256 * 2**20
"""256 MiB: about 2,500 typical 100 KB GLB chunks, a player's surroundings many times over."""
ENTRY_OVERHEAD_BYTES = 256
"""Charged per entry on top of the key and payload: the value object, its metadata strings and
the dictionary slot, so that many tiny entries cannot exceed the budget."""


class MemoryStore:
    """LRU over ``StoredValue`` objects; evicts the least recently used until the total fits.

    Parameters
    ----------
    max_bytes : int
        Budget for payloads, keys and ``ENTRY_OVERHEAD_BYTES`` per entry. A value larger than
        the whole budget is not stored (counted as ``rejected``).
    """

    def __init__(self, max_bytes: int = DEFAULT_MAX_BYTES) -> None:
        if max_bytes < 1:
            raise ValueError(f"max_bytes must be positive, got {max_bytes}")
        self.max_bytes = max_bytes
        self._entries: OrderedDict[str, StoredValue] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()
        self._counters = StoreCounters()
        self._evictions = 0
        self._rejected = 0

    async def get(self, key: str) -> StoredValue | None:
        """Return the value under ``key`` and mark it most recently used, or None."""
        with self._lock:
            value = self._entries.get(key)
            if value is None:
                self._counters.misses += 1
                return None
            self._entries.move_to_end(key)
            self._counters.hits += 1
            self._counters.bytes_read += len(value.data)
            return value

    async def put(self, key: str, value: StoredValue) -> None:
        """Store ``value``, evicting least recently used entries until the budget holds."""
        size = _entry_size(key, value)
        with self._lock:
            if size > self.max_bytes:
                self._rejected += 1
                return
            previous = self._entries.pop(key, None)
            if previous is not None:
                self._bytes -= _entry_size(key, previous)
            self._entries[key] = value
            self._bytes += size
            self._counters.puts += 1
            self._counters.bytes_written += len(value.data)
            while self._bytes > self.max_bytes:
                old_key, old_value = self._entries.popitem(last=False)
                self._bytes -= _entry_size(old_key, old_value)
                self._evictions += 1

    async def delete(self, key: str) -> bool:
        """Remove ``key``; return whether it was present."""
        with self._lock:
            value = self._entries.pop(key, None)
            if value is None:
                return False
            self._bytes -= _entry_size(key, value)
            self._counters.deletes += 1
            return True

    async def contains(self, key: str) -> bool:
        """Return whether ``key`` is present, without changing its recency."""
        with self._lock:
            return key in self._entries

    def stats(self) -> Stats:
        """Counters plus ``entries``, ``bytes`` (as charged), ``max_bytes``, ``evictions``."""
        with self._lock:
            return {
                **self._counters.as_stats(),
                "entries": len(self._entries),
                "bytes": self._bytes,
                "max_bytes": self.max_bytes,
                "evictions": self._evictions,
                "rejected": self._rejected,
            }

    async def close(self) -> None:
        """Drop every entry."""
        with self._lock:
            self._entries.clear()
            self._bytes = 0


def _entry_size(key: str, value: StoredValue) -> int:
    return len(key) + len(value.data) + ENTRY_OVERHEAD_BYTES
