"""Memory, then disk, then Redis, then PostgreSQL: read-through with promotion, write-through,
breakers.

A get asks each tier in order and returns the first hit with the tier's name (the service
sends it as ``X-Cache``). A hit in a slower tier is written into the fastest tier before the
get returns, so the next get is a memory hit, and into the tiers between in the background: a
Redis hit does not wait for the disk write, which measured would double it to 1 ms for 100 KB.
A put writes every tier, the memory tier first and the slower tiers concurrently. Each tier
sits behind its own :class:`~worldgen.store.breaker.CircuitBreaker`: a ``StoreError`` counts as
a failure and the tier is skipped (as a miss for a get, a dropped write for a put), so a dead
Redis or a damaged disk cache costs hit rate, never a request.
"""

from __future__ import annotations

import asyncio
import dataclasses
from collections.abc import Awaitable, Callable
from typing import Literal, TypeVar

from worldgen.errors import StoreError
from worldgen.store.base import ChunkStore, StoredValue
from worldgen.store.breaker import (
    DEFAULT_COOLDOWN_SECONDS,
    DEFAULT_FAILURE_THRESHOLD,
    CircuitBreaker,
)

TierName = Literal["memory", "disk", "redis", "postgres"]
Answer = Literal["memory", "disk", "redis", "postgres", "miss"]
MAX_BACKGROUND_WRITES = 512
"""Background tier writes in flight before puts write synchronously again (about 50 MB of
GLBs held in memory at most)."""

T = TypeVar("T")


@dataclasses.dataclass(frozen=True, slots=True)
class Lookup:
    """The result of :meth:`TieredStore.lookup`: the value (None on a miss) and who answered."""

    value: StoredValue | None
    answered_by: Answer


@dataclasses.dataclass(frozen=True, slots=True)
class _Tier:
    name: TierName
    store: ChunkStore
    breaker: CircuitBreaker


class TieredStore:
    """A ``ChunkStore`` over up to four tiers, fastest first; absent tiers are left out.

    Parameters
    ----------
    memory, disk, redis, postgres : ChunkStore or None
        The tiers, usually a ``MemoryStore``, a ``DiskStore``, a ``RedisStore`` and a
        ``PostgresStore`` (the durable one: read last, written behind by ``put(behind=True)``).
    failure_threshold : int
        Consecutive failures that open a tier's breaker.
    cooldown_seconds : float
        Seconds before an open breaker lets a probe through.
    """

    def __init__(
        self,
        *,
        memory: ChunkStore | None = None,
        disk: ChunkStore | None = None,
        redis: ChunkStore | None = None,
        postgres: ChunkStore | None = None,
        failure_threshold: int = DEFAULT_FAILURE_THRESHOLD,
        cooldown_seconds: float = DEFAULT_COOLDOWN_SECONDS,
    ) -> None:
        candidates: tuple[tuple[TierName, ChunkStore | None], ...] = (
            ("memory", memory),
            ("disk", disk),
            ("redis", redis),
            ("postgres", postgres),
        )
        self._tiers = tuple(
            _Tier(
                name,
                store,
                CircuitBreaker(
                    name, failure_threshold=failure_threshold, cooldown_seconds=cooldown_seconds
                ),
            )
            for name, store in candidates
            if store is not None
        )
        self._background: set[asyncio.Task[tuple[bool, None]]] = set()
        self._answers: dict[str, int] = {"memory": 0, "disk": 0, "redis": 0, "miss": 0}
        if postgres is not None:  # the durable tier is counted where it is configured
            self._answers["postgres"] = 0

    @property
    def tier_names(self) -> tuple[TierName, ...]:
        """The tiers in the order they are asked."""
        return tuple(tier.name for tier in self._tiers)

    def breaker(self, name: TierName) -> CircuitBreaker:
        """The breaker of tier ``name`` (for tests and health checks)."""
        return next(tier.breaker for tier in self._tiers if tier.name == name)

    async def lookup(self, key: str, *, count: bool = True) -> Lookup:
        """Ask the tiers in order; promote a hit into the faster tiers; say who answered.

        ``count=False`` leaves the ``answered`` statistics alone (for polling loops, which
        would otherwise report each look as a miss).
        """
        for index, tier in enumerate(self._tiers):
            found, value = await _guarded(tier, lambda store: store.get(key))
            if found and value is not None:
                await self._promote(key, value, self._tiers[:index])
                self._answers[tier.name] += count
                return Lookup(value, tier.name)
        self._answers["miss"] += count
        return Lookup(None, "miss")

    async def _promote(self, key: str, value: StoredValue, faster: tuple[_Tier, ...]) -> None:
        """Write a hit into the fastest tier now and into the others in the background."""
        await self._write_behind(key, value, faster)

    async def _write_behind(self, key: str, value: StoredValue, tiers: tuple[_Tier, ...]) -> None:
        """Write ``tiers[0]`` now and the rest in the background, unless too many background
        writes are pending already: then write them all now (backpressure, not loss)."""
        if not tiers:
            return
        first, *others = tiers
        await _guarded(first, lambda store: store.put(key, value))
        if len(self._background) >= MAX_BACKGROUND_WRITES:
            await asyncio.gather(
                *(_guarded(t, lambda store: store.put(key, value)) for t in others)
            )
            return
        for tier in others:
            task = asyncio.create_task(_guarded(tier, lambda store: store.put(key, value)))
            self._background.add(task)
            task.add_done_callback(self._background.discard)

    async def flush(self) -> None:
        """Wait for the background writes (promotions, write-behind puts) started so far."""
        await asyncio.gather(*self._background)

    async def get(self, key: str) -> StoredValue | None:
        """Return the value from the fastest tier that has it, or None."""
        return (await self.lookup(key)).value

    async def put(self, key: str, value: StoredValue, *, behind: bool = False) -> None:
        """Write ``value`` to every tier whose breaker allows it; failures are skipped.

        ``behind=True`` returns once the fastest tier has it and writes the slower ones in
        the background (``flush`` and ``close`` wait for them): a request that generated a
        chunk need not wait for its disk write.
        """
        if not self._tiers:
            return  # a stack with no tiers (caching switched off) stores nothing
        if behind:
            await self._write_behind(key, value, self._tiers)
            return
        first, *slower = self._tiers
        await _guarded(first, lambda store: store.put(key, value))
        await asyncio.gather(
            *(_guarded(tier, lambda store: store.put(key, value)) for tier in slower)
        )

    async def delete(self, key: str) -> bool:
        """Delete ``key`` from every reachable tier; return whether any tier had it."""
        results = await asyncio.gather(
            *(_guarded(tier, lambda store: store.delete(key)) for tier in self._tiers)
        )
        return any(found and deleted for found, deleted in results)

    async def contains(self, key: str) -> bool:
        """Return whether any reachable tier has ``key``."""
        for tier in self._tiers:
            found, present = await _guarded(tier, lambda store: store.contains(key))
            if found and present:
                return True
        return False

    def stats(self) -> dict[str, dict[str, object]]:
        """Per tier: its store's counters plus its breaker's; under ``answered``: who answered."""
        stats: dict[str, dict[str, object]] = {
            tier.name: {**dict(tier.store.stats()), **tier.breaker.stats()} for tier in self._tiers
        }
        stats["answered"] = {**self._answers}
        return stats

    async def close(self) -> None:
        """Finish the background writes, then close every tier."""
        await self.flush()
        for tier in self._tiers:
            await tier.store.close()


async def _guarded(
    tier: _Tier, operation: Callable[[ChunkStore], Awaitable[T]]
) -> tuple[bool, T | None]:
    """Run ``operation`` on the tier behind its breaker: (True, result), or (False, None) if
    the breaker refused or the tier failed."""
    if not tier.breaker.allow():
        return False, None
    try:
        result = await operation(tier.store)
    except StoreError as error:
        tier.breaker.record_failure(error)
        return False, None
    tier.breaker.record_success()
    return True, result
