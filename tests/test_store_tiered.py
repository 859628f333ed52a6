"""TieredStore: who answers, promotion, write-through, and degradation past failing tiers.

The breakers run on a fake clock: a test moves time past the cool-down instead of sleeping.
"""

from __future__ import annotations

import asyncio
import dataclasses
import time
from collections.abc import AsyncIterator
from pathlib import Path

import pytest
from conftest import RedisServer

from worldgen.store import (
    BreakerState,
    ChunkStore,
    DiskStore,
    MemoryStore,
    RedisStore,
    StoredValue,
    TieredStore,
    TierOptions,
    build_store,
)
from worldgen.store.breaker import DEFAULT_FAILURE_THRESHOLD
from worldgen.store.redis import DEFAULT_SOCKET_TIMEOUT

pytestmark = pytest.mark.anyio
VALUE = StoredValue(b"\x01" * 50_000, "model/gltf-binary", '"e"', 2.5, created_at=0.0)
FAST_TIMEOUT = 0.2  # seconds, for Redis calls in the failure tests
COOLDOWN = 5.0  # seconds before a probe, on the fake clock
THRESHOLD = 2
HANG_SECONDS = 120.0
"""A test's calls still running after this hang: it fails them instead of waiting forever."""


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def clock() -> FakeClock:
    return FakeClock()


@pytest.fixture
def tiers(tmp_path: Path, redis_server: RedisServer) -> dict[str, ChunkStore]:
    return {
        "memory": MemoryStore(),
        "disk": DiskStore(tmp_path),
        "redis": RedisStore(
            redis_server.url,
            socket_timeout=FAST_TIMEOUT,
            connect_timeout=FAST_TIMEOUT,
            pool_timeout=FAST_TIMEOUT,
        ),
    }


@pytest.fixture
async def tiered(tiers: dict[str, ChunkStore], clock: FakeClock) -> AsyncIterator[TieredStore]:
    store = TieredStore(
        memory=tiers["memory"],
        disk=tiers["disk"],
        redis=tiers["redis"],
        failure_threshold=THRESHOLD,
        cooldown_seconds=COOLDOWN,
        clock=clock,
    )
    yield store
    await store.close()


async def test_write_through_then_memory_answers(tiered: TieredStore) -> None:
    await tiered.put("k", VALUE)
    lookup = await tiered.lookup("k")
    assert (lookup.value, lookup.answered_by) == (VALUE, "memory")
    stats = tiered.stats()
    assert [stats[name]["puts"] for name in tiered.tier_names] == [1, 1, 1]
    assert (await tiered.lookup("other")).answered_by == "miss"
    assert tiered.stats()["answered"] == {"memory": 1, "disk": 0, "redis": 0, "miss": 1}


@pytest.mark.parametrize(
    ("forgotten", "answers"),
    [
        (("memory",), ["disk", "memory"]),
        (("memory", "disk"), ["redis", "memory"]),
        (("memory", "disk", "redis"), ["miss", "miss"]),
    ],
)
async def test_a_slower_hit_is_promoted_into_the_faster_tiers(
    tiered: TieredStore,
    tiers: dict[str, ChunkStore],
    forgotten: tuple[str, ...],
    answers: list[str],
) -> None:
    await tiered.put("k", VALUE)
    for name in forgotten:
        await tiers[name].delete("k")
    assert [(await tiered.lookup("k")).answered_by for _ in answers] == answers
    await tiered.flush()
    present = [await store.contains("k") for store in tiers.values()]
    assert present == [answers[0] != "miss"] * 3


async def test_redis_killed_then_restarted(
    tiered: TieredStore, redis_server: RedisServer, clock: FakeClock
) -> None:
    await tiered.put("k", VALUE)
    redis_server.kill()
    started = time.monotonic()
    for index in range(5):  # every request succeeds from memory, disk or generation
        await tiered.put(f"new{index}", VALUE)
        assert (await tiered.lookup(f"new{index}")).answered_by == "memory"
        assert (await tiered.lookup(f"absent{index}")).answered_by == "miss"
    assert time.monotonic() - started < 2.0
    redis_stats = tiered.stats()["redis"]
    assert (redis_stats["read_breaker_state"], redis_stats["write_breaker_state"]) == (
        "open",
        "open",
    )
    # once open, Redis is no longer called: THRESHOLD failed reads and THRESHOLD failed writes
    assert redis_stats["errors"] == 2 * THRESHOLD
    redis_server.start()
    clock.now += COOLDOWN
    await tiered.put("after", VALUE)  # the write probe: succeeds and closes the write breaker
    assert tiered.breaker("redis", "write").state is BreakerState.CLOSED
    assert tiered.breaker("redis", "read").state is BreakerState.OPEN  # reads probe for themselves
    assert (await tiered.lookup("absent")).answered_by == "miss"  # the read probe
    assert tiered.stats()["redis"]["breaker_state"] == "closed"
    assert tiered.stats()["redis"]["puts"] == 2


async def test_a_stalled_redis_costs_at_most_threshold_timeouts(
    tiered: TieredStore, redis_server: RedisServer
) -> None:
    await tiered.put("k", VALUE)
    redis_server.pause()
    try:
        started = time.monotonic()
        for index in range(6):
            assert (await tiered.lookup(f"absent{index}")).answered_by == "miss"
        elapsed = time.monotonic() - started
    finally:
        redis_server.resume()
    assert elapsed < (THRESHOLD + 1) * 4 * FAST_TIMEOUT
    assert tiered.stats()["redis"]["breaker_state"] == "open"
    assert tiered.stats()["redis"]["read_breaker_rejections"] == 6 - THRESHOLD


async def test_only_memory_is_a_valid_stack() -> None:
    store = TieredStore(memory=MemoryStore())
    await store.put("k", VALUE)
    assert await store.get("k") == VALUE
    assert await store.contains("k")
    assert await store.delete("k")
    assert not await store.delete("k")
    assert store.tier_names == ("memory",)


PLAYERS = 16
"""Concurrent lookups in flight, as many as the fault run's players."""
LOOKUPS_PER_PLAYER = 200
"""Each player's lookups while Redis is stalled: 3,200 in all, so that the most that may wait
for Redis (below) is under 1 % of them."""
PLAYER_PAUSE_SECONDS = 0.01
"""Between one player's lookups (a player asks for chunks, it does not spin)."""
STALL_LATENCY_AIM_SECONDS = 0.25
"""The issue's aim for p99 while Redis is stalled; the measured p99 is printed, not asserted
(a speed on a shared machine is the benchmarks' to watch)."""


async def test_a_redis_stall_opens_the_read_breaker_before_p99_suffers(
    redis_server: RedisServer, clock: FakeClock
) -> None:
    # The store's default timeouts, as the server runs it. The breakers' clock stands still:
    # no probe, however long the lookups take on a loaded machine.
    store = TieredStore(memory=MemoryStore(), redis=RedisStore(redis_server.url), clock=clock)
    await store.put("warm", VALUE)  # pooled connections exist before the stall
    reads = store.breaker("redis")
    latencies: list[float] = []

    async def player(index: int) -> None:
        for count in range(LOOKUPS_PER_PLAYER):
            started = time.monotonic()
            assert (await store.lookup(f"absent-{index}-{count}")).answered_by == "miss"
            latencies.append(time.monotonic() - started)
            await asyncio.sleep(PLAYER_PAUSE_SECONDS)

    redis_server.pause()
    try:
        async with asyncio.timeout(HANG_SECONDS):
            await asyncio.gather(*(player(index) for index in range(PLAYERS)))
    finally:
        redis_server.resume()
    await store.close()
    latencies.sort()
    print(f"\nstalled Redis: p99 {1000 * latencies[int(0.99 * len(latencies))]:.0f} ms")
    lookups = PLAYERS * LOOKUPS_PER_PLAYER
    stats = reads.stats()
    failed, refused = int(stats["breaker_failures"]), int(stats["breaker_rejections"])
    # Each lookup asked Redis once (memory missed): it either waited for Redis and failed at
    # its timeout, or the open breaker refused it at once.
    assert failed + refused == lookups, stats
    assert (reads.state, stats["breaker_opens"]) == (BreakerState.OPEN, 1), stats
    # What waited: the lookups started before the breaker opened, the one each player had in
    # flight when Redis froze and those started after the failures before the threshold.
    waited_at_most = PLAYERS + DEFAULT_FAILURE_THRESHOLD - 1
    assert failed <= waited_at_most, stats
    # So under 1 % of the lookups waited for Redis: the 99th percentile is one that did not.
    assert waited_at_most < 0.01 * lookups
    # And those that did waited for a timeout well under the aim (at 0.5 s, a 1 s stall
    # measured p99 520 ms).
    assert DEFAULT_SOCKET_TIMEOUT <= STALL_LATENCY_AIM_SECONDS / 2


@pytest.mark.parametrize(
    ("options", "names"),
    [
        (TierOptions(), ("memory",)),
        (TierOptions(memory_bytes=0, disk_dir="d"), ("disk",)),
        (TierOptions(disk_dir="d", redis_url="redis://127.0.0.1:1/0"), ("memory", "disk", "redis")),
    ],
)
async def test_build_store_stacks_the_tiers_the_options_ask_for(
    tmp_path: Path, options: TierOptions, names: tuple[str, ...]
) -> None:
    if options.disk_dir is not None:
        options = dataclasses.replace(options, disk_dir=tmp_path, disk_bytes=123_456)
    store = build_store(options)
    assert store.tier_names == names
    if "disk" in names:
        disk = store.tier("disk")
        assert isinstance(disk, DiskStore)
        assert disk.size_limit == 123_456
    await store.close()
