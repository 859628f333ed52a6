"""RedisStore on a real redis-server: values, TTL, corrupt entries, dead and stalled servers."""

from __future__ import annotations

import time

import pytest
import redis.asyncio
from conftest import RedisServer

from worldgen.errors import StoreError
from worldgen.store import RedisStore, StoredValue
from worldgen.store.integrity import encode_envelope

pytestmark = pytest.mark.anyio
VALUE = StoredValue(bytes(range(256)) * 128, "model/gltf-binary", '"e"', 2.5, created_at=0.0)
FAST_TIMEOUT = 0.2  # seconds; the stalled-server tests must fail this quickly


def fast_store(url: str, prefix: str = "") -> RedisStore:
    return RedisStore(
        url,
        key_prefix=prefix,
        socket_timeout=FAST_TIMEOUT,
        connect_timeout=FAST_TIMEOUT,
        pool_timeout=FAST_TIMEOUT,
    )


async def test_round_trip_under_the_prefix_with_ttl(redis_url: str, key_prefix: str) -> None:
    store = RedisStore(redis_url, key_prefix=key_prefix, ttl_seconds=60)
    raw = redis.asyncio.Redis.from_url(redis_url)
    try:
        await store.put("k", VALUE)
        assert await store.get("k") == VALUE
        assert await raw.get(key_prefix + "k") == encode_envelope("k", VALUE)
        assert 0 < await raw.ttl(key_prefix + "k") <= 60
        assert await store.delete("k")
        assert not await store.contains("k")
        assert store.stats()["hits"] == 1
    finally:
        await raw.aclose()
        await store.close()


@pytest.mark.parametrize("damage", ["truncate", "flip", "foreign"])
async def test_corrupt_values_are_counted_deleted_and_missed(
    redis_url: str, key_prefix: str, damage: str
) -> None:
    store = RedisStore(redis_url, key_prefix=key_prefix)
    raw = redis.asyncio.Redis.from_url(redis_url)
    envelope = encode_envelope("k", VALUE)
    damaged = {
        "truncate": envelope[:-100],
        "flip": envelope[:500] + bytes([envelope[500] ^ 1]) + envelope[501:],
        "foreign": b"not an envelope",
    }[damage]
    try:
        await raw.set(key_prefix + "k", damaged)
        assert await store.get("k") is None
        assert await raw.exists(key_prefix + "k") == 0
        assert store.stats()["corrupt"] == 1
    finally:
        await raw.aclose()
        await store.close()


async def test_a_dead_server_fails_fast(redis_server: RedisServer) -> None:
    store = fast_store(redis_server.url)
    await store.put("k", VALUE)
    redis_server.kill()
    started = time.monotonic()
    with pytest.raises(StoreError):
        await store.get("k")
    with pytest.raises(StoreError):
        await store.put("k", VALUE)
    assert time.monotonic() - started < 2 * FAST_TIMEOUT
    assert store.stats()["errors"] == 2
    await store.close()


async def test_a_stalled_server_times_out_instead_of_hanging(redis_server: RedisServer) -> None:
    store = fast_store(redis_server.url)
    await store.put("k", VALUE)  # opens a pooled connection before the stall
    redis_server.pause()
    try:
        for _ in range(2):  # the pooled connection, then a new one to the frozen server
            started = time.monotonic()
            with pytest.raises(StoreError):
                await store.get("k")
            assert time.monotonic() - started < 4 * FAST_TIMEOUT
    finally:
        redis_server.resume()
    assert await store.get("k") == VALUE  # after the stall the store works again
    await store.close()
