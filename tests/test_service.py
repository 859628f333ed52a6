"""The chunk service facade: single flight, overload, keys, compression and the fleet lock."""

from __future__ import annotations

import asyncio
import gc
import gzip
import json
import logging
from collections.abc import AsyncIterator, Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import redis.asyncio
from conftest import RedisServer

from worldgen import GENERATOR_VERSION, World
from worldgen.errors import (
    ChunkOutOfBounds,
    InvalidArgumentType,
    InvalidArgumentValue,
    Overloaded,
    UnknownFormat,
    UnknownPreset,
)
from worldgen.formats import voxels
from worldgen.service import ChunkRequest, ChunkService, MapRequest, prepare_chunk
from worldgen.service.request import PREPARED_CACHE_SIZE, WORLD_CACHE_SIZE
from worldgen.service.tiles import TileRequest, prepare_tile
from worldgen.store import (
    ChunkStore,
    DiskStore,
    MemoryStore,
    RedisStore,
    StoredValue,
    TieredStore,
)
from worldgen.store.lock import FleetLock

pytestmark = pytest.mark.anyio


@pytest.fixture
async def service(tmp_path: Path) -> AsyncIterator[ChunkService]:
    service = ChunkService(TieredStore(memory=MemoryStore(), disk=DiskStore(tmp_path)), workers=2)
    yield service
    await service.close()


async def test_fifty_concurrent_identical_requests_generate_once(service: ChunkService) -> None:
    request = ChunkRequest(seed=5, cx=1, cy=0, cz=-2, fmt="voxels")
    results = await asyncio.gather(*(service.get(request) for _ in range(50)))
    assert service.counters.generations == 1
    assert service.board.counters.joined == 49
    assert len({r.data for r in results}) == 1
    expected = World(5).chunk(1, 0, -2).materials
    assert np.array_equal(voxels.decode_raw(results[0].data, 32), expected)
    again = await service.get(request)
    assert again.cache == "memory"
    assert service.counters.generations == 1


async def test_a_miss_reports_its_stages_and_a_hit_reports_its_tier(service: ChunkService) -> None:
    request = ChunkRequest(seed=5, cx=0, cy=0, cz=0, fmt="glb")
    miss = await service.get(request)
    assert miss.cache == "miss"
    assert set(miss.timings) == {"generate", "mesh", "encode", "compress"}
    assert miss.data[:4] == b"glTF"
    assert miss.content_type == "model/gltf-binary"
    hit = await service.get(request)
    assert (hit.cache, hit.data, hit.etag, hit.timings) == ("memory", miss.data, miss.etag, {})


async def test_a_restarted_service_answers_from_disk(tmp_path: Path) -> None:
    request = ChunkRequest(seed=9, cx=2, cy=0, cz=2, fmt="rle")
    first = ChunkService(TieredStore(memory=MemoryStore(), disk=DiskStore(tmp_path)), workers=1)
    body = (await first.get(request)).data
    await first.close()
    second = ChunkService(TieredStore(memory=MemoryStore(), disk=DiskStore(tmp_path)), workers=1)
    result = await second.get(request)
    await second.close()
    assert (result.cache, result.data) == ("disk", body)
    assert second.counters.generations == 0


async def test_a_full_queue_raises_overloaded(tmp_path: Path) -> None:
    service = ChunkService(TieredStore(memory=MemoryStore()), workers=1, queue_limit=2)
    requests = [ChunkRequest(seed=1, cx=i, cy=0, cz=0, fmt="voxels") for i in range(6)]
    outcomes = await asyncio.gather(*(service.get(r) for r in requests), return_exceptions=True)
    await service.close()
    rejected = [o for o in outcomes if isinstance(o, Overloaded)]
    assert len(rejected) == 4
    assert all(o.retry_after > 0 for o in rejected)
    assert service.overloaded == 4
    assert service.queue_depth == 0


async def test_a_caller_that_goes_away_does_not_cancel_generation(service: ChunkService) -> None:
    request = ChunkRequest(seed=3, cx=4, cy=0, cz=4, fmt="voxels")
    waiting = asyncio.create_task(service.get(request))
    await asyncio.sleep(0)
    waiting.cancel()
    with pytest.raises(asyncio.CancelledError):
        await waiting
    await service.drain()  # the generation goes on without its caller
    assert (await service.get(request)).cache == "memory"
    assert service.counters.generations == 1


async def test_keys_and_etags_depend_on_everything_that_changes_bytes(
    service: ChunkService,
) -> None:
    base = ChunkRequest(seed=1, cx=0, cy=0, cz=0, fmt="glb")
    variants = [
        base,
        ChunkRequest(seed=2, cx=0, cy=0, cz=0, fmt="glb"),
        ChunkRequest(seed=1, cx=1, cy=0, cz=0, fmt="glb"),
        ChunkRequest(seed=1, cx=0, cy=0, cz=0, fmt="glb", quantize=True),
        ChunkRequest(seed=1, cx=0, cy=0, cz=0, fmt="glb", preset="islands"),
        ChunkRequest(seed=1, cx=0, cy=0, cz=0, fmt="glb", encoding="gzip"),
        ChunkRequest(seed=1, cx=0, cy=0, cz=0, fmt="rle"),
    ]
    etags = [service.prepare(r).etag for r in variants]
    assert len(set(etags)) == len(etags)
    assert service.prepare(base).etag == service.prepare(ChunkRequest(1, 0, 0, 0)).etag
    # quantize means nothing for voxels: same bytes, same key.
    voxel = ChunkRequest(seed=1, cx=0, cy=0, cz=0, fmt="voxels")
    assert (
        service.prepare(voxel).etag
        == service.prepare(ChunkRequest(seed=1, cx=0, cy=0, cz=0, fmt="voxels", quantize=True)).etag
    )
    assert service.prepare(ChunkRequest(1, 0, 0, 0, fmt="json")).etag.startswith('"')


async def test_gzip_bodies_are_stored_compressed(service: ChunkService) -> None:
    plain = await service.get(ChunkRequest(seed=4, cx=0, cy=0, cz=0, fmt="npy"))
    packed = await service.get(ChunkRequest(seed=4, cx=0, cy=0, cz=0, fmt="npy", encoding="gzip"))
    assert packed.encoding == "gzip"
    assert gzip.decompress(packed.data) == plain.data
    assert len(packed.data) < len(plain.data)
    assert (
        await service.get(ChunkRequest(4, 0, 0, 0, fmt="npy", encoding="gzip"))
    ).cache == "memory"


async def test_json_metadata(service: ChunkService) -> None:
    # (0, -1, 0): at y 0..31 above the origin every default@2 world has a river's air
    result = await service.get(ChunkRequest(seed=4, cx=0, cy=-1, cz=0, fmt="json"))
    document = json.loads(result.data)
    assert document["origin"] == [0, -32, 0]
    assert document["size"] == 32
    assert sum(document["materials"].values()) == 32**3
    assert document["bytes"]["voxels"] == 32**3
    assert document["bytes"]["glb_quantized"] < document["bytes"]["glb"]
    assert document["generator_version"] == str(GENERATOR_VERSION)
    assert "generation_ms" not in document  # measured times travel in Server-Timing


@pytest.mark.parametrize(
    ("request_", "error", "parameter"),
    [
        (ChunkRequest(1, 0, 0, 0, fmt="gif"), UnknownFormat, "format"),
        (ChunkRequest(1, 0, 0, 0, preset="mars"), UnknownPreset, "preset"),
        (ChunkRequest(1, 0, 99, 0), ChunkOutOfBounds, "cy"),
        (ChunkRequest(1, 2**21, 0, 0), ChunkOutOfBounds, "cx"),
        (ChunkRequest(1, 0.5, 0, 0), InvalidArgumentType, "cx"),  # type: ignore[arg-type]
        (ChunkRequest(1.5, 0, 0, 0), InvalidArgumentType, "seed"),  # type: ignore[arg-type]
        (ChunkRequest(2**64, 0, 0, 0), InvalidArgumentValue, "seed"),
        (ChunkRequest(1, 0, 0, 0, quantize="yes"), InvalidArgumentType, "quantize"),  # type: ignore[arg-type]
        (ChunkRequest(1, 0, 0, 0, encoding="lzma"), InvalidArgumentValue, "encoding"),
    ],
)
async def test_bad_requests_raise_library_errors_naming_the_parameter(
    service: ChunkService, request_: ChunkRequest, error: type, parameter: str
) -> None:
    with pytest.raises(error) as info:
        await service.get(request_)
    assert info.value.parameter == parameter  # type: ignore[attr-defined]
    assert service.counters.generations == 0


async def test_cached_preparation_still_rejects_look_alike_types(service: ChunkService) -> None:
    service.prepare(ChunkRequest(1, 1, 0, 1))  # now cached
    look_alikes: list[Any] = [(1, 1.0, 0, 1), (1, True, 0, 1), (1.0, 1, 0, 1), (True, 1, 0, 1)]
    for fields in look_alikes:
        with pytest.raises(InvalidArgumentType):
            service.prepare(ChunkRequest(*fields))
    with pytest.raises(InvalidArgumentType, match="quantize"):
        service.prepare(ChunkRequest(1, 1, 0, 1, quantize=1))  # type: ignore[arg-type]


# --- fleet lock --------------------------------------------------------------------------


PATIENT_TIMEOUT_SECONDS = 5.0
"""Redis call timeouts of the replicas in the tests that are not about timeouts. A loopback
reply takes well under a millisecond, but a loaded machine or a GC pause can hold it past the
0.1 s defaults, and a lock call that times out takes another path than the one under test
(generating without the lock, counted in ``lock_errors``)."""
HANG_SECONDS = 60.0
"""What a test waits for a request at most before it fails it as hanging: far beyond any
bound of the service (the lock wait, the Redis timeouts), so only a request that ignores its
bounds reaches it."""
NEVER_SECONDS = 3600.0
"""A breaker cool-down or a lock expiry that no test outlasts: what they would otherwise do
part-way through a slow run (a probe, an expired lock) is not what the test is about."""


def _replica(
    tmp_path: Path,
    name: str,
    url: str,
    *,
    timeout: float | None = PATIENT_TIMEOUT_SECONDS,
    cooldown_seconds: float = NEVER_SECONDS,
    **kwargs: float,
) -> ChunkService:
    """A replica on the Redis at ``url``; ``timeout=None`` keeps the store's and the lock's
    default timeouts (as the server runs them)."""
    if timeout is None:
        redis_tier, lock = RedisStore(url), FleetLock(url)
    else:
        redis_tier = RedisStore(
            url, socket_timeout=timeout, connect_timeout=timeout, pool_timeout=timeout
        )
        lock = FleetLock(url, timeout_seconds=timeout)
    store = TieredStore(
        memory=MemoryStore(),
        disk=DiskStore(tmp_path / name),
        redis=redis_tier,
        cooldown_seconds=cooldown_seconds,
    )
    return ChunkService(store, workers=1, fleet_lock=lock, **kwargs)  # type: ignore[arg-type]


async def test_two_replicas_generate_a_chunk_once(
    tmp_path: Path, redis_server: RedisServer
) -> None:
    # The waiter's patience is not what this is about (the next test's): the holder's first
    # generation loads the kernels, seconds on a loaded machine, past the default 2 s wait.
    a = _replica(tmp_path, "a", redis_server.url, lock_wait_seconds=HANG_SECONDS)
    b = _replica(tmp_path, "b", redis_server.url, lock_wait_seconds=HANG_SECONDS)
    request = ChunkRequest(seed=11, cx=3, cy=0, cz=-1, fmt="glb")
    first, second = await asyncio.gather(a.get(request), b.get(request))
    assert first.data == second.data
    assert a.counters.generations + b.counters.generations == 1
    assert a.counters.lock_served + b.counters.lock_served == 1
    await a.close()
    await b.close()


async def test_a_dead_lock_holder_is_waited_for_boundedly(
    tmp_path: Path, redis_server: RedisServer
) -> None:
    wait = 0.3
    service = _replica(tmp_path, "a", redis_server.url, lock_wait_seconds=wait)
    request = ChunkRequest(seed=12, cx=0, cy=0, cz=0, fmt="voxels")
    key = service.prepare(request).key.key
    # The holder "dies" holding the lock, which outlives the test: a waiter that is still
    # waiting when it returns waited for its own bound, not for the lock to expire.
    holder = FleetLock(redis_server.url, ttl_seconds=NEVER_SECONDS)
    raw = redis.asyncio.Redis.from_url(redis_server.url)
    try:
        assert await holder.acquire(key) is not None
        started = asyncio.get_running_loop().time()
        async with asyncio.timeout(HANG_SECONDS):  # waiting for the holder would hang
            result = await service.get(request)
        # A lower bound only: it waited for the holder at least its bound (load lengthens it).
        assert asyncio.get_running_loop().time() - started >= wait
        assert result.cache == "miss"
        assert (service.counters.lock_waits, service.counters.lock_timeouts) == (1, 1)
        assert (service.counters.lock_served, service.counters.generations) == (0, 1)
        assert await raw.exists(holder.prefix + key) == 1  # given up on, not expired
        assert service.store.stats()["answered"]["miss"] == 1  # the polls are not counted
    finally:
        await raw.aclose()
        await holder.close()
        await service.close()


async def test_generation_goes_on_when_redis_is_down(
    tmp_path: Path, redis_server: RedisServer
) -> None:
    service = _replica(tmp_path, "a", redis_server.url)
    redis_server.kill()
    result = await service.get(ChunkRequest(seed=13, cx=0, cy=0, cz=0, fmt="rle"))
    assert result.cache == "miss"
    assert service.counters.lock_errors >= 1
    assert (await service.get(ChunkRequest(seed=13, cx=0, cy=0, cz=0, fmt="rle"))).cache == "memory"
    await service.close()


async def test_a_stalled_redis_is_not_asked_for_the_fleet_lock_once_its_reads_fail(
    tmp_path: Path, redis_server: RedisServer
) -> None:
    # The default timeouts, as the server runs them; no probe during the test, however slow.
    service = _replica(tmp_path, "a", redis_server.url, timeout=None)
    assert service.fleet_lock is not None
    reads, lock = service.store.breaker("redis"), service.fleet_lock.breaker

    def tally() -> dict[str, int]:
        """Redis calls that failed (each waited for its timeout), and calls not made."""
        return {
            "lookup failed": int(reads.stats()["breaker_failures"]),
            "lock failed": int(lock.stats()["breaker_failures"]),
            "lookup refused": int(reads.stats()["breaker_rejections"]),
            "lock skipped": service.counters.lock_skipped,
        }

    redis_server.pause()
    try:
        misses = []  # per miss: what its calls to the stalled Redis did
        for i in range(8):
            before = tally()
            async with asyncio.timeout(HANG_SECONDS):
                result = await service.get(ChunkRequest(seed=14, cx=i, cy=0, cz=0, fmt="voxels"))
            assert result.cache == "miss"
            misses.append({name: n - before[name] for name, n in tally().items()})
        # The store's read breaker opens on the third failed lookup: from then on a miss
        # waits for no Redis timeout, neither its lookup's (refused by the breaker) nor the
        # fleet lock's on the same Redis (not tried). Only the first two wait for both.
        assert reads.state.value == "open"
        column = {name: [miss[name] for miss in misses] for name in misses[0]}
        assert column == {
            "lookup failed": [1, 1, 1, 0, 0, 0, 0, 0],
            "lock failed": [1, 1, 0, 0, 0, 0, 0, 0],
            "lookup refused": [0, 0, 0, 1, 1, 1, 1, 1],
            "lock skipped": [0, 0, 1, 1, 1, 1, 1, 1],
        }, misses
        assert service.counters.lock_errors == 2
    finally:
        redis_server.resume()
        await service.close()


# --- single flight across the store lookup ----------------------------------------------


class SlowLink:
    """A real store behind a link the test controls: while a direction is held, its calls
    wait until the test lets them through (a remote tier 20 ms away, without the clock)."""

    def __init__(self, inner: ChunkStore) -> None:
        self.inner = inner
        self.held = {"get": False, "put": False}
        self._parked: dict[str, list[asyncio.Future[None]]] = {"get": [], "put": []}
        self.get_parked = asyncio.Event()

    def let_through(self, direction: str, *, keep_holding: bool = True) -> None:
        """Release the calls waiting now; later ones wait too unless ``keep_holding`` is off."""
        self.held[direction] = keep_holding
        for parked in self._parked[direction]:
            parked.set_result(None)
        self._parked[direction].clear()

    async def _wait(self, direction: str) -> None:
        if self.held[direction]:
            parked = asyncio.get_running_loop().create_future()
            self._parked[direction].append(parked)
            if direction == "get":
                self.get_parked.set()
            await parked

    async def get(self, key: str) -> StoredValue | None:
        await self._wait("get")
        return await self.inner.get(key)

    async def put(self, key: str, value: StoredValue) -> None:
        await self._wait("put")
        await self.inner.put(key, value)

    async def delete(self, key: str) -> bool:
        return await self.inner.delete(key)

    async def contains(self, key: str) -> bool:
        return await self.inner.contains(key)

    def stats(self) -> Mapping[str, object]:
        return self.inner.stats()

    async def close(self) -> None:
        await self.inner.close()


async def test_a_generation_that_ends_during_a_slow_lookup_is_not_repeated(
    redis_url: str, key_prefix: str
) -> None:
    remote = SlowLink(RedisStore(redis_url, key_prefix=key_prefix))
    service = ChunkService(TieredStore(memory=MemoryStore(), redis=remote), workers=1)
    request = ChunkRequest(seed=15, cx=1, cy=0, cz=1, fmt="voxels")
    remote.held = {"get": True, "put": True}
    first = asyncio.create_task(service.get(request))
    await remote.get_parked.wait()
    remote.get_parked.clear()
    remote.let_through("get")  # the first request misses Redis and starts generating ...
    second = asyncio.create_task(service.get(request))  # ... as the second one looks it up
    first_result = await first  # generated and in memory; Redis has it only later
    remote.let_through("get", keep_holding=False)  # the second's Redis lookup misses now
    second_result = await second
    remote.let_through("put", keep_holding=False)
    await service.close()
    assert service.counters.generations == 1
    assert second_result.data == first_result.data


async def test_the_fleet_lock_is_held_until_the_shared_tier_has_the_chunk(
    redis_url: str, key_prefix: str
) -> None:
    # Patient timeouts: a lock call or write that timed out (a GC pause, a loaded machine)
    # would leave no lock to see, or a lock to expire instead of being released.
    remote = SlowLink(
        RedisStore(
            redis_url,
            key_prefix=key_prefix,
            socket_timeout=PATIENT_TIMEOUT_SECONDS,
            connect_timeout=PATIENT_TIMEOUT_SECONDS,
            pool_timeout=PATIENT_TIMEOUT_SECONDS,
        )
    )
    lock = FleetLock(
        redis_url, prefix=key_prefix + "lock:", timeout_seconds=PATIENT_TIMEOUT_SECONDS
    )
    service = ChunkService(
        TieredStore(memory=MemoryStore(), redis=remote), workers=1, fleet_lock=lock
    )
    request = ChunkRequest(seed=16, cx=0, cy=0, cz=2, fmt="voxels")
    key = service.prepare(request).key.key
    raw = redis.asyncio.Redis.from_url(redis_url)
    try:
        remote.held["put"] = True
        assert (await service.get(request)).cache == "miss"  # memory has it, Redis not yet
        assert await raw.exists(key_prefix + "lock:" + key) == 1  # so another replica waits
        remote.let_through("put", keep_holding=False)
        await service.drain()
        assert await raw.exists(key_prefix + "lock:" + key) == 0
        assert await raw.exists(key_prefix + key) == 1
    finally:
        remote.let_through("put", keep_holding=False)
        await raw.aclose()
        await service.close()


# --- failures nobody waits for, and what prepared requests keep alive ---------------------


class BrokenTier(MemoryStore):
    """A memory tier with a bug: every put raises an exception that is no library error."""

    async def put(self, key: str, value: StoredValue) -> None:
        raise RuntimeError("tier bug")


@pytest.mark.parametrize("what", ["chunk", "map"])
async def test_a_failed_generation_with_no_caller_left_is_logged_once(
    caplog: pytest.LogCaptureFixture, what: str
) -> None:
    service = ChunkService(TieredStore(memory=BrokenTier()), workers=1)
    if what == "chunk":
        asking = service.get(ChunkRequest(seed=17, cx=0, cy=0, cz=0))
    else:
        asking = service.fetch_map(service.prepare_map(MapRequest(seed=17, x=0, z=0, size=8)))
    waiting = asyncio.create_task(asking)
    await asyncio.sleep(0)  # the generation has started
    waiting.cancel()
    with caplog.at_level(logging.ERROR, logger="worldgen.service"):
        await service.drain()
    await service.close()
    errors = [r for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(errors) == 1
    exc_info = errors[0].exc_info
    assert isinstance(exc_info, tuple)
    assert isinstance(exc_info[1], RuntimeError)


async def test_a_failed_generation_is_raised_to_its_callers_not_logged(
    caplog: pytest.LogCaptureFixture,
) -> None:
    service = ChunkService(TieredStore(memory=BrokenTier()), workers=1)
    with caplog.at_level(logging.ERROR, logger="worldgen.service"):
        outcomes = await asyncio.gather(
            *(service.get(ChunkRequest(seed=17, cx=1, cy=0, cz=0)) for _ in range(2)),
            return_exceptions=True,
        )
    await service.close()
    assert [type(outcome) for outcome in outcomes] == [RuntimeError, RuntimeError]
    assert not [r for r in caplog.records if r.levelno >= logging.ERROR]


@pytest.mark.parametrize(
    ("first_seed", "prepare"),
    [
        (10_000_000, lambda seed: prepare_chunk(ChunkRequest(seed=seed, cx=0, cy=0, cz=0))),
        (20_000_000, lambda seed: prepare_tile(TileRequest(seed=seed, z=6, x=0, y=0))),
    ],
    ids=["chunks", "tiles"],
)
def test_prepared_requests_keep_no_more_worlds_alive_than_the_world_cache(
    first_seed: int, prepare: Callable[[int], object]
) -> None:
    seeds = range(first_seed, first_seed + 2 * WORLD_CACHE_SIZE)  # seeds no other test uses
    prepared = [prepare(seed) for seed in seeds]
    assert len(prepared) < PREPARED_CACHE_SIZE  # every one of them stays cached
    del prepared
    gc.collect()
    # type(), not isinstance(): a dead weakref.proxy among the objects raises on isinstance
    alive = sum(type(o) is World and o.seed in seeds for o in gc.get_objects())
    assert alive <= WORLD_CACHE_SIZE
