"""Get latency of each store tier, alone and through the TieredStore, for typical payloads.

Run ``python bench/store.py``. Redis is a private ``redis-server`` on a free loopback port
(started and stopped by the script) unless ``WORLDGEN_BENCH_REDIS_URL`` names one. One thread,
one event loop; each get is timed on its own and the table shows the median of ``REPEATS``.
A "tiered" disk or Redis hit first removes the key from the faster tiers (untimed), so it
includes the promotion into them, as a real first hit does.

Targets (from the store's issue): memory hit <= 20 us, disk hit <= 300 us, Redis hit on loopback
<= 1 ms; PostgreSQL hit on loopback <= 1.5 ms (a table of the script's own in the database at
``WORLDGEN_BENCH_POSTGRES_URL``, default the local server's ``postgres`` database, dropped at
the end; left out when no server answers). For comparison, the "generate" rows time producing
the same kind of payload without any store: generating a ``default`` surface chunk and
encoding it (GLB, or raw voxels), the median over ``GENERATED_CHUNKS`` distinct chunks.
"""

from __future__ import annotations

import os

os.environ["NUMBA_NUM_THREADS"] = "1"  # before numba is imported: one thread

import asyncio
import contextlib
import functools
import shutil
import statistics
import tempfile
import time
from collections.abc import Awaitable, Callable, Iterator
from pathlib import Path

import asyncpg

import worldgen
from worldgen import World
from worldgen.errors import StoreError
from worldgen.formats.chunk import encode_chunk, get_format
from worldgen.store import ChunkStore, StoredValue, TieredStore, TierOptions, build_store
from worldgen.store.postgres import PostgresStore
from worldgen.tools.servers import free_port, redis_process

REPEATS = 2000
PAYLOADS = {
    "glb 100 KB": os.urandom(100 * 1024),  # random bytes: no help from any compression
    "voxels 32 KB": os.urandom(32**3),  # one byte per voxel of a 32^3 chunk
}
TARGETS_US = {"memory": 20.0, "disk": 300.0, "redis": 1000.0, "postgres": 1500.0}
POSTGRES_URL = os.environ.get(
    "WORLDGEN_BENCH_POSTGRES_URL", "postgresql://postgres@127.0.0.1:5432/postgres"
)
POSTGRES_TABLE = "worldgen_bench_chunks"
GENERATED_CHUNKS = 50
GENERATED_FORMATS = {"glb 100 KB": "glb", "voxels 32 KB": "voxels"}
REDIS_BINARY = "/usr/bin/redis-server"


async def median_us(
    get: Callable[[], Awaitable[object]], before: Callable[[], Awaitable[object]]
) -> float:
    """Median microseconds of ``get``, each call preceded by an untimed ``before``."""
    times = []
    for _ in range(REPEATS):
        await before()
        start = time.perf_counter_ns()
        await get()
        times.append(time.perf_counter_ns() - start)
    return statistics.median(times) / 1000


async def nothing() -> None:
    """An empty ``before`` step."""


async def bench_payload(
    label: str, data: bytes, tiered: TieredStore
) -> list[tuple[str, str, str, float]]:
    key = f"bench:{label}"
    value = StoredValue(data, "application/octet-stream", '"bench"', 1.0)
    tiers: dict[str, ChunkStore] = {name: tiered.tier(name) for name in tiered.tier_names}
    await tiered.put(key, value)
    rows = []
    for name, store in tiers.items():
        rows.append(
            (label, name, "alone", await median_us(functools.partial(store.get, key), nothing))
        )
    names = list(tiers)
    for depth, name in enumerate(names):
        faster = [tiers[n] for n in names[:depth]]

        async def forget(stores: list[ChunkStore] = faster) -> None:
            await tiered.flush()  # the previous hit's background promotions, untimed
            for store in stores:
                await store.delete(key)

        rows.append((label, name, "tiered", await median_us(lambda: tiered.lookup(key), forget)))
    return rows


@contextlib.contextmanager
def redis_url() -> Iterator[str]:
    """The URL of the Redis to measure: the environment's, or a private server's."""
    url = os.environ.get("WORLDGEN_BENCH_REDIS_URL")
    if url:
        yield url
        return
    if shutil.which(REDIS_BINARY) is None:
        raise SystemExit(f"no {REDIS_BINARY}; set WORLDGEN_BENCH_REDIS_URL")
    with tempfile.TemporaryDirectory() as directory:
        root = Path(directory)
        with redis_process(REDIS_BINARY, free_port(), root, log=root / "redis.log") as server:
            yield f"{server.url}/0"


async def bench_postgres() -> list[tuple[str, str, str, float]]:
    """PostgreSQL hits of each payload, alone; no rows when no server answers."""
    store = PostgresStore(POSTGRES_URL, table=POSTGRES_TABLE)
    rows = []
    try:
        for label, data in PAYLOADS.items():
            key = f"bench:{label}"
            await store.put(key, StoredValue(data, "application/octet-stream", '"bench"', 1.0))
            hit = await median_us(functools.partial(store.get, key), nothing)
            rows.append((label, "postgres", "alone", hit))
    except StoreError as error:
        print(f"postgres: left out ({error})")
        return []
    finally:
        await store.close()
    connection = await asyncpg.connect(POSTGRES_URL)
    try:
        await connection.execute(f"DROP TABLE IF EXISTS {POSTGRES_TABLE}")
    finally:
        await connection.close()
    return rows


def generation_us(fmt: str) -> float:
    """Median microseconds to generate and encode a distinct surface chunk as ``fmt``."""
    world = World(7, "default")
    encoder = get_format(fmt)
    times = []
    for index in range(GENERATED_CHUNKS):
        start = time.perf_counter_ns()
        chunk = world.chunk(index, 0, -index)
        encode_chunk(world, chunk, encoder)
        times.append(time.perf_counter_ns() - start)
    return statistics.median(times) / 1000


async def main(url: str, directory: str) -> None:
    tiered = build_store(
        TierOptions(disk_dir=directory, redis_url=url, redis_key_prefix="worldgen-bench:")
    )
    rows = []
    for label, data in PAYLOADS.items():
        rows += await bench_payload(label, data, tiered)
    await tiered.close()
    rows += await bench_postgres()
    worldgen.warmup()
    generated = {label: generation_us(fmt) for label, fmt in GENERATED_FORMATS.items()}
    print("| payload | tier | path | median us | target us | met | x faster than generating |")
    print("|---|---|---|---:|---:|---|---:|")
    for label, tier, path, us in rows:
        target = TARGETS_US[tier]
        verdict = "yes" if us <= target else "NO"
        speedup = generated[label] / us
        print(
            f"| {label} | {tier} | {path} | {us:.1f} | {target:.0f} | {verdict} | {speedup:.0f} |"
        )
    for label, us in generated.items():
        print(f"| {label} | generate + encode | - | {us:.1f} | | | 1 |")


if __name__ == "__main__":
    with redis_url() as url, tempfile.TemporaryDirectory() as directory:
        asyncio.run(main(url, directory))
