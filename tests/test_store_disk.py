"""DiskStore on a real diskcache directory: restarts, damage, several processes, eviction."""

from __future__ import annotations

import asyncio
import hashlib
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import diskcache
import pytest

from worldgen.errors import StoreBusy, StoreError
from worldgen.store import BreakerState, DiskStore, MemoryStore, StoredValue, TieredStore

pytestmark = pytest.mark.anyio
SMALL_FILES = 1024  # min_file_size that puts the test's 20 KB values into separate files
VALUE_BYTES = 20_000
T = TypeVar("T")


def payload_of(key: str) -> bytes:
    """Deterministic bytes for ``key``, like a chunk: every writer writes the same value."""
    return hashlib.blake2b(key.encode()).digest() * (VALUE_BYTES // 64)


def value_of(key: str) -> StoredValue:
    return StoredValue(payload_of(key), "application/octet-stream", '"e"', 1.0, created_at=0.0)


def flip_byte(path: Path, offset: int) -> None:
    data = bytearray(path.read_bytes())
    data[offset] ^= 0xFF
    path.write_bytes(bytes(data))


async def test_values_survive_a_restart(tmp_path: Path) -> None:
    store = DiskStore(tmp_path)
    await store.put("k", value_of("k"))
    await store.close()
    reopened = DiskStore(tmp_path)
    stored = await reopened.get("k")
    await reopened.close()
    assert stored == value_of("k")


@pytest.mark.parametrize("damage", ["flip", "truncate"])
async def test_damaged_value_files_are_detected_and_deleted(tmp_path: Path, damage: str) -> None:
    store = DiskStore(tmp_path, min_file_size=SMALL_FILES)
    await store.put("k", value_of("k"))
    (value_file,) = tmp_path.rglob("*.val")
    if damage == "flip":
        flip_byte(value_file, value_file.stat().st_size // 2)
    else:
        os.truncate(value_file, value_file.stat().st_size - 1)
    assert await store.get("k") is None
    assert not await store.contains("k")
    assert store.stats()["corrupt"] == 1
    await store.close()


async def test_flipped_bytes_in_the_database_values_are_detected(tmp_path: Path) -> None:
    store = DiskStore(tmp_path)
    await store.put("k", value_of("k"))
    await store.close()  # the last connection checkpoints the WAL into cache.db
    database = tmp_path / "cache.db"
    offset = database.read_bytes().find(payload_of("k")[:64])
    assert offset > 0
    flip_byte(database, offset + 10)
    reopened = DiskStore(tmp_path)
    assert await reopened.get("k") is None
    assert reopened.stats()["corrupt"] == 1
    await reopened.close()


async def test_a_wrecked_database_fails_and_the_tiered_store_goes_on(tmp_path: Path) -> None:
    store = DiskStore(tmp_path)
    await store.put("k", value_of("k"))
    await store.close()
    database = tmp_path / "cache.db"
    database.write_bytes(b"\xa5" * 4096 + database.read_bytes()[4096:])  # header and page 1
    disk = DiskStore(tmp_path)
    with pytest.raises(StoreError):
        await disk.get("k")
    tiered = TieredStore(memory=MemoryStore(), disk=disk, failure_threshold=1)
    assert (await tiered.lookup("k")).answered_by == "miss"
    await tiered.put("k", value_of("k"))
    assert (await tiered.lookup("k")).answered_by == "memory"
    assert tiered.stats()["disk"]["breaker_state"] == "open"
    assert int(disk.stats()["errors"]) >= 2
    await tiered.close()


async def test_eviction_keeps_the_volume_near_the_size_limit(tmp_path: Path) -> None:
    limit = 400_000
    store = DiskStore(tmp_path, size_limit=limit, min_file_size=SMALL_FILES)
    keys = [f"k{index}" for index in range(60)]  # 1.2 MB written in all
    for key in keys:
        await store.put(key, value_of(key))
    present = [await store.contains(key) for key in keys]
    volume = store.stats()["volume"]
    await store.close()
    assert isinstance(volume, int)
    assert volume <= limit + VALUE_BYTES  # diskcache culls after each write
    assert not present[0]
    assert all(present[-10:])


def write_keys(directory: str, keys: list[str]) -> None:
    """Child process body: write every key, deterministic values."""

    async def run() -> None:
        store = DiskStore(directory, min_file_size=SMALL_FILES)
        for key in keys:
            await store.put(key, value_of(key))
        await store.close()

    asyncio.run(run())


def write_forever(directory: str) -> None:
    """Child process body: write k0, k1, ... until killed."""

    async def run() -> None:
        store = DiskStore(directory, min_file_size=SMALL_FILES)
        for index in range(10**9):
            await store.put(f"k{index}", value_of(f"k{index}"))

    asyncio.run(run())


async def test_two_processes_write_the_same_cache_at_once(tmp_path: Path) -> None:
    shared = [f"shared{index}" for index in range(40)]
    own = [[f"p{p}-{index}" for index in range(40)] for p in range(2)]
    context = multiprocessing.get_context("spawn")
    processes = [
        context.Process(target=write_keys, args=(str(tmp_path), shared + own[p])) for p in range(2)
    ]
    for process in processes:
        process.start()
    for process in processes:
        process.join(timeout=60)
    assert [process.exitcode for process in processes] == [0, 0]
    store = DiskStore(tmp_path)
    values = {key: await store.get(key) for key in shared + own[0] + own[1]}
    await store.close()
    assert all(value == value_of(key) for key, value in values.items())


async def test_a_writer_killed_mid_write_leaves_entries_absent_or_intact(tmp_path: Path) -> None:
    process = multiprocessing.get_context("spawn").Process(
        target=write_forever, args=(str(tmp_path),)
    )
    process.start()
    store = DiskStore(tmp_path)
    deadline = time.monotonic() + 60
    while not await store.contains("k30") and time.monotonic() < deadline:
        await asyncio.sleep(0.01)
    assert process.pid is not None
    os.kill(process.pid, signal.SIGKILL)
    process.join()
    await store.close()
    reopened = DiskStore(tmp_path)
    found = {index: await reopened.get(f"k{index}") for index in range(5000)}
    stats = reopened.stats()
    await reopened.close()
    assert all(v is None or v == value_of(f"k{i}") for i, v in found.items())
    assert sum(v is not None for v in found.values()) > 30
    assert (stats["corrupt"], stats["errors"]) == (0, 0)


# --- a busy disk is not a broken one --------------------------------------------------------

BUSY_WRITE_SECONDS = 0.004
"""Extra time each write takes on the busy disk (a device shared with heavy writers)."""
BURST = 512
"""Write-behind puts in the burst: as many as the tiered store keeps in the background."""


class BusyDisk(DiskStore):
    """A real DiskStore whose every call on its writer thread takes 4 ms longer."""

    def _on_cache(self, operation: Callable[[diskcache.Cache], T]) -> T:
        if threading.current_thread() is not threading.main_thread():
            time.sleep(BUSY_WRITE_SECONDS)
        return super()._on_cache(operation)


@pytest.mark.slow
async def test_a_burst_of_write_behind_puts_on_a_busy_disk_is_written_whole(
    tmp_path: Path,
) -> None:
    # 512 writes of 4 ms queue for 2 s: longer than a write's deadline, though none is slow.
    disk = BusyDisk(tmp_path)
    tiered = TieredStore(memory=MemoryStore(), disk=disk)
    for index in range(BURST):
        await tiered.put(f"k{index}", value_of(f"k{index}"), behind=True)
    await tiered.flush()
    stats = tiered.stats()["disk"]
    assert (stats["errors"], stats["puts"]) == (0, BURST)
    assert tiered.breaker("disk", "read").state is BreakerState.CLOSED
    assert tiered.breaker("disk", "write").state is BreakerState.CLOSED
    await tiered.close()
    reopened = DiskStore(tmp_path)
    last = f"k{BURST - 1}"
    assert [await reopened.get(key) for key in ("k0", last)] == [value_of("k0"), value_of(last)]
    await reopened.close()


async def test_a_full_write_queue_refuses_puts_as_busy_and_counts_them(tmp_path: Path) -> None:
    disk = BusyDisk(tmp_path, max_queued_writes=4)
    outcomes = await asyncio.gather(
        *(disk.put(f"k{index}", value_of(f"k{index}")) for index in range(10)),
        return_exceptions=True,
    )
    refused = [outcome for outcome in outcomes if isinstance(outcome, StoreBusy)]
    assert len(refused) == 6
    assert outcomes[:4] == [None] * 4
    stats = disk.stats()
    assert (stats["puts"], stats["busy"], stats["errors"]) == (4, 6, 0)
    tiered = TieredStore(disk=disk, failure_threshold=1)
    await asyncio.gather(*(tiered.put(f"t{index}", value_of("t")) for index in range(10)))
    assert tiered.breaker("disk", "write").state is BreakerState.CLOSED  # busy is not broken
    await tiered.close()


async def test_a_queued_write_whose_caller_goes_away_is_still_written(tmp_path: Path) -> None:
    disk = BusyDisk(tmp_path)
    writes = [asyncio.create_task(disk.put(f"k{i}", value_of(f"k{i}"))) for i in range(3)]
    await asyncio.sleep(0)  # all three are queued on the writer thread
    writes[2].cancel()
    await asyncio.gather(*writes[:2])
    await disk.close()  # finishes the writer's queue
    reopened = DiskStore(tmp_path)
    assert await reopened.get("k2") == value_of("k2")
    await reopened.close()
