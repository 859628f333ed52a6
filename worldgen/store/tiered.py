"""Memory, then disk, then Redis, then PostgreSQL: read-through with promotion, write-through,
breakers.

A get asks each tier in order and returns the first hit with the tier's name (the service
sends it as ``X-Cache``). A hit in a slower tier is written into the fastest tier before the
get returns, so the next get is a memory hit, and into the tiers between in the background: a
Redis hit does not wait for the disk write, which measured would double it to 1 ms for 100 KB.
A put writes every tier, the memory tier first and the slower tiers concurrently (``put``), or
the slower ones in the background (``put_behind``), or reports which tiers did not store the
value (``put_through``, for callers such as pre-generation that must know).

Each tier sits behind two :class:`~worldgen.store.breaker.CircuitBreaker`: one for reads (get,
contains) and one for writes (put, delete), so a burst of slow writes cannot turn a tier's
reads off. A ``StoreError`` counts as a failure of its kind and the tier is skipped (as a miss
for a get, a dropped write for a put), so a dead Redis or a damaged disk cache costs hit rate,
never a request. A ``StoreBusy`` (a tier's write queue is full) skips the write without
counting a failure: a busy tier is not a broken one; each tier's ``skipped_busy`` counts them.
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import time
from collections.abc import Awaitable, Callable
from typing import Literal, TypeVar

from worldgen.errors import StoreBusy, StoreError
from worldgen.store.base import ChunkStore, StoredValue
from worldgen.store.breaker import (
    DEFAULT_COOLDOWN_SECONDS,
    DEFAULT_FAILURE_THRESHOLD,
    BreakerState,
    CircuitBreaker,
)

logger = logging.getLogger("worldgen.store")

TierName = Literal["memory", "disk", "redis", "postgres"]
Answer = Literal["memory", "disk", "redis", "postgres", "miss"]
Kind = Literal["read", "write"]
"""The kind of a call, each with its own breaker: reads are get and contains, writes put and
delete."""
MAX_BACKGROUND_WRITES = 512
"""Background tier writes in flight before puts write synchronously again (about 50 MB of
GLBs held in memory at most)."""
_STATE_RANK = {BreakerState.CLOSED: 0, BreakerState.HALF_OPEN: 1, BreakerState.OPEN: 2}
"""Which state a tier's summary ``breaker_state`` shows when its two breakers differ."""

T = TypeVar("T")


@dataclasses.dataclass(frozen=True, slots=True)
class Lookup:
    """The result of :meth:`TieredStore.lookup`: the value (None on a miss) and who answered."""

    value: StoredValue | None
    answered_by: Answer


@dataclasses.dataclass(slots=True)
class _Tier:
    name: TierName
    store: ChunkStore
    read: CircuitBreaker
    write: CircuitBreaker
    skipped_busy: int = 0

    def breaker(self, kind: Kind) -> CircuitBreaker:
        return self.read if kind == "read" else self.write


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
    clock : callable
        Monotonic time in seconds for the breakers; tests pass a fake one.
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
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        candidates: tuple[tuple[TierName, ChunkStore | None], ...] = (
            ("memory", memory),
            ("disk", disk),
            ("redis", redis),
            ("postgres", postgres),
        )

        def breaker(name: str) -> CircuitBreaker:
            return CircuitBreaker(
                name,
                failure_threshold=failure_threshold,
                cooldown_seconds=cooldown_seconds,
                clock=clock,
            )

        self._tiers = tuple(
            _Tier(name, store, breaker(f"{name} (reads)"), breaker(f"{name} (writes)"))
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

    def breaker(self, name: TierName, kind: Kind = "read") -> CircuitBreaker:
        """The read or write breaker of tier ``name`` (for tests and health checks)."""
        return next(tier.breaker(kind) for tier in self._tiers if tier.name == name)

    def breaker_state(self, name: TierName) -> BreakerState:
        """The less healthy state of tier ``name``'s two breakers (for health checks)."""
        tier = next(tier for tier in self._tiers if tier.name == name)
        return _worst(tier)

    def tier(self, name: TierName) -> ChunkStore:
        """The store of tier ``name`` (for start-up probes)."""
        return next(tier.store for tier in self._tiers if tier.name == name)

    async def lookup(self, key: str, *, count: bool = True) -> Lookup:
        """Ask the tiers in order; promote a hit into the faster tiers; say who answered.

        ``count=False`` leaves the ``answered`` statistics alone (for polling loops, which
        would otherwise report each look as a miss).

        After a miss in the slower tiers the fastest tier is asked once more: a value stored
        while they were asked (this process's own generation, finished in the meantime) is
        found there, so a caller never generates what was just generated.
        """
        for index, tier in enumerate(self._tiers):
            found, value = await _guarded(tier, "read", lambda store: store.get(key))
            if found and value is not None:
                await self._promote(key, value, self._tiers[:index])
                self._answers[tier.name] += count
                return Lookup(value, tier.name)
        if len(self._tiers) > 1:
            fastest = self._tiers[0]
            found, value = await _guarded(fastest, "read", lambda store: store.get(key))
            if found and value is not None:
                self._answers[fastest.name] += count
                return Lookup(value, fastest.name)
        self._answers["miss"] += count
        return Lookup(None, "miss")

    async def _promote(self, key: str, value: StoredValue, faster: tuple[_Tier, ...]) -> None:
        """Write a hit into the fastest tier now and into the others in the background."""
        if faster:
            await _guarded(faster[0], "write", _putter(key, value))
            _detach(await self._write_behind(key, value, faster[1:]))

    async def _write_behind(
        self, key: str, value: StoredValue, tiers: tuple[_Tier, ...]
    ) -> Awaitable[object]:
        """Start writing ``tiers`` in the background, unless too many background writes are
        pending already: then write them now (backpressure, not loss). Returns what to await
        for them all to be done."""
        if len(self._background) >= MAX_BACKGROUND_WRITES:
            await asyncio.gather(*(_guarded(t, "write", _putter(key, value)) for t in tiers))
            return _done()
        tasks = []
        for tier in tiers:
            task = asyncio.create_task(_guarded(tier, "write", _putter(key, value)))
            self._background.add(task)
            task.add_done_callback(self._background.discard)
            tasks.append(task)
        return asyncio.gather(*tasks)

    async def flush(self) -> None:
        """Wait for the background writes (promotions, write-behind puts) started so far."""
        await asyncio.gather(*self._background)

    async def get(self, key: str) -> StoredValue | None:
        """Return the value from the fastest tier that has it, or None."""
        return (await self.lookup(key)).value

    async def put(self, key: str, value: StoredValue, *, behind: bool = False) -> None:
        """Write ``value`` to every tier whose write breaker allows it; failures are skipped.

        ``behind=True`` returns once the fastest tier has it and writes the slower ones in
        the background (``flush`` and ``close`` wait for them): a request that generated a
        chunk need not wait for its disk write.
        """
        if behind:
            _detach(await self.put_behind(key, value))
        else:
            await self.put_through(key, value)

    async def put_behind(self, key: str, value: StoredValue) -> Awaitable[object]:
        """Write the fastest tier now and the others in the background; return what to await
        for the others to be written (or skipped), e.g. before releasing a fleet lock."""
        if not self._tiers:
            return _done()  # a stack with no tiers (caching switched off) stores nothing
        first, *slower = self._tiers
        await _guarded(first, "write", _putter(key, value))
        return await self._write_behind(key, value, tuple(slower))

    async def put_through(self, key: str, value: StoredValue) -> tuple[TierName, ...]:
        """Write every tier now (the fastest first, the others concurrently); return the tiers
        that did not store ``value``: breaker open, failed or busy."""
        if not self._tiers:
            return ()
        first, *slower = self._tiers
        stored = [(await _guarded(first, "write", _putter(key, value)))[0]]
        stored += [
            found
            for found, _ in await asyncio.gather(
                *(_guarded(tier, "write", _putter(key, value)) for tier in slower)
            )
        ]
        return tuple(tier.name for tier, ok in zip(self._tiers, stored, strict=True) if not ok)

    async def delete(self, key: str) -> bool:
        """Delete ``key`` from every reachable tier; return whether any tier had it."""
        results = await asyncio.gather(
            *(_guarded(tier, "write", lambda store: store.delete(key)) for tier in self._tiers)
        )
        return any(found and deleted for found, deleted in results)

    async def contains(self, key: str) -> bool:
        """Return whether any reachable tier has ``key``."""
        for tier in self._tiers:
            found, present = await _guarded(tier, "read", lambda store: store.contains(key))
            if found and present:
                return True
        return False

    def stats(self) -> dict[str, dict[str, object]]:
        """Per tier: its store's counters, its breakers' (``read_breaker_state``, ...,
        ``write_breaker_state``, ...; ``breaker_state`` is the less healthy of the two) and
        ``skipped_busy``; under ``answered``: who answered."""
        stats: dict[str, dict[str, object]] = {}
        for tier in self._tiers:
            stats[tier.name] = {
                **dict(tier.store.stats()),
                **{f"read_{k}": v for k, v in tier.read.stats().items()},
                **{f"write_{k}": v for k, v in tier.write.stats().items()},
                "breaker_state": _worst(tier).value,
                "skipped_busy": tier.skipped_busy,
            }
        stats["answered"] = {**self._answers}
        return stats

    async def close(self) -> None:
        """Finish the background writes, then close every tier."""
        await self.flush()
        for tier in self._tiers:
            await tier.store.close()


async def _guarded(
    tier: _Tier, kind: Kind, operation: Callable[[ChunkStore], Awaitable[T]]
) -> tuple[bool, T | None]:
    """Run ``operation`` on the tier behind its breaker of ``kind``: (True, result), or
    (False, None) if the breaker refused, the tier failed or was busy."""
    breaker = tier.breaker(kind)
    permit = breaker.allow()
    if permit is None:
        return False, None
    try:
        result = await operation(tier.store)
    except StoreBusy:
        tier.skipped_busy += 1  # neither a success nor a failure of the tier
        return False, None
    except StoreError as error:
        breaker.record_failure(error, permit)
        return False, None
    breaker.record_success(permit)
    return True, result


def _worst(tier: _Tier) -> BreakerState:
    return max(tier.read.state, tier.write.state, key=_STATE_RANK.__getitem__)


def _putter(key: str, value: StoredValue) -> Callable[[ChunkStore], Awaitable[None]]:
    return lambda store: store.put(key, value)


def _done() -> asyncio.Future[None]:
    future: asyncio.Future[None] = asyncio.get_running_loop().create_future()
    future.set_result(None)
    return future


def _detach(pending: Awaitable[object]) -> None:
    """Nobody waits for ``pending``; its tasks are kept (and awaited by ``flush``) anyway."""
    if isinstance(pending, asyncio.Future):
        pending.add_done_callback(_retrieve)


def _retrieve(future: asyncio.Future[object]) -> None:
    """Log, once, what went wrong in a background write that nobody awaits: not a tier
    failure (those are a breaker's business) but a bug."""
    if future.cancelled():
        return
    error = future.exception()
    if error is not None and not isinstance(error, asyncio.CancelledError):
        logger.error("background tier write failed", exc_info=error)
