"""MemoryStore: LRU bounded by bytes, exact accounting, thread safety."""

from __future__ import annotations

import asyncio
import threading

import pytest

from worldgen.store import MemoryStore, StoredValue
from worldgen.store.memory import ENTRY_OVERHEAD_BYTES

pytestmark = pytest.mark.anyio
PAYLOAD = 1000
KEY_LENGTH = 2  # keys "k0".."k9"
ENTRY = PAYLOAD + KEY_LENGTH + ENTRY_OVERHEAD_BYTES


def value(size: int = PAYLOAD, fill: int = 0) -> StoredValue:
    return StoredValue(bytes([fill]) * size, "application/octet-stream", '"e"')


async def test_evicts_least_recently_used_by_bytes() -> None:
    store = MemoryStore(max_bytes=3 * ENTRY)
    for index in range(3):
        await store.put(f"k{index}", value())
    assert await store.get("k0") is not None  # k1 is now the least recently used
    await store.put("k3", value())
    assert [await store.contains(f"k{i}") for i in range(4)] == [True, False, True, True]
    stats = store.stats()
    assert (stats["entries"], stats["bytes"], stats["evictions"]) == (3, 3 * ENTRY, 1)


async def test_one_big_value_evicts_several_small_ones() -> None:
    store = MemoryStore(max_bytes=3 * ENTRY)
    for index in range(3):
        await store.put(f"k{index}", value())
    await store.put("k9", value(size=2 * PAYLOAD))
    assert [await store.contains(f"k{i}") for i in (0, 1, 2, 9)] == [False, False, True, True]
    assert int(store.stats()["bytes"]) <= store.max_bytes


async def test_replacing_a_key_charges_only_the_new_value() -> None:
    store = MemoryStore(max_bytes=10 * ENTRY)
    await store.put("k0", value())
    await store.put("k0", value(size=10, fill=7))
    assert store.stats()["bytes"] == 10 + KEY_LENGTH + ENTRY_OVERHEAD_BYTES
    stored = await store.get("k0")
    assert stored is not None
    assert stored.data == bytes([7]) * 10


async def test_a_value_larger_than_the_budget_is_not_stored() -> None:
    store = MemoryStore(max_bytes=ENTRY)
    await store.put("k0", value())
    await store.put("k1", value(size=PAYLOAD + 1))
    assert await store.contains("k0")
    assert not await store.contains("k1")
    assert store.stats()["rejected"] == 1


async def test_hits_misses_and_deletes_are_counted() -> None:
    store = MemoryStore()
    await store.put("k0", value())
    assert await store.get("k0") is not None
    assert await store.get("k1") is None
    assert await store.delete("k0")
    assert not await store.delete("k0")
    stats = store.stats()
    assert (stats["hits"], stats["misses"], stats["deletes"], stats["bytes"]) == (1, 1, 1, 0)


def test_concurrent_threads_keep_the_accounting_exact() -> None:
    store = MemoryStore(max_bytes=50 * ENTRY)

    async def hammer(thread: int) -> None:
        for index in range(2000):
            await store.put(f"k{(thread * 7 + index) % 100:02d}", value(size=PAYLOAD - 1))

    threads = [threading.Thread(target=asyncio.run, args=(hammer(n),)) for n in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    stats = store.stats()
    assert stats["entries"] == 50
    assert stats["bytes"] == 50 * (PAYLOAD - 1 + 3 + ENTRY_OVERHEAD_BYTES)
