"""RedisStore on a real redis-server: values, TTL, corrupt entries, dead and stalled servers."""

from __future__ import annotations

import asyncio
import time

import pytest
import redis.asyncio
import redis.asyncio.connection
import redis.exceptions
from conftest import RedisServer

from worldgen.errors import StoreError
from worldgen.store import RedisStore, StoredValue
from worldgen.store.integrity import encode_envelope

pytestmark = pytest.mark.anyio
VALUE = StoredValue(bytes(range(256)) * 128, "model/gltf-binary", '"e"', 2.5, created_at=0.0)
FAST_TIMEOUT = 0.2  # seconds; the stalled-server tests must fail this quickly
STALLED_CALL_BOUND_SECONDS = 10 * FAST_TIMEOUT
"""A call to a stalled server ends at its socket timeout (at most the sum of the three, its
overall deadline): ten times the socket timeout is far past what load adds to a timer, so a
call that takes that long was not ended by its timeouts."""
HANG_SECONDS = 60.0
"""A call still running after this hangs: the test fails it instead of waiting forever."""


def count_connection_attempts(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """From now on, the port of every connection redis-py's asyncio client tries to open."""
    attempts: list[int] = []
    connect = redis.asyncio.connection.Connection._connect

    async def counted(self: redis.asyncio.connection.Connection) -> None:
        attempts.append(self.port)
        await connect(self)

    monkeypatch.setattr(redis.asyncio.connection.Connection, "_connect", counted)
    return attempts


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


async def test_a_dead_server_fails_fast(
    redis_server: RedisServer, monkeypatch: pytest.MonkeyPatch
) -> None:
    store = fast_store(redis_server.url)
    await store.put("k", VALUE)
    attempts = count_connection_attempts(monkeypatch)
    redis_server.kill()
    # Fast: each call fails on the refusal itself, once: it neither waits for a timeout nor
    # tries again (redis-py's default is retries with back-off, seconds on a dead server).
    for call in (store.get("k"), store.put("k", VALUE)):
        with pytest.raises(StoreError) as failed:
            async with asyncio.timeout(HANG_SECONDS):
                await call
        assert isinstance(failed.value.__cause__, redis.exceptions.ConnectionError)
        assert not isinstance(failed.value.__cause__, redis.exceptions.TimeoutError)
    # The get finds its pooled connection closed by the dead server; the put opens one.
    assert attempts == [redis_server.port]
    assert store.stats()["errors"] == 2
    await store.close()


async def test_a_stalled_server_times_out_instead_of_hanging(redis_server: RedisServer) -> None:
    store = fast_store(redis_server.url)
    await store.put("k", VALUE)  # opens a pooled connection before the stall
    redis_server.pause()
    try:
        for _ in range(2):  # the pooled connection, then a new one to the frozen server
            started = time.monotonic()
            with pytest.raises(StoreError) as failed:
                async with asyncio.timeout(HANG_SECONDS):
                    await store.get("k")
            elapsed = time.monotonic() - started
            # It ended by its own timeout: no sooner (nothing else failed), and not so late
            # that the timeout was not what ended it (load delays a timer, not 10 times).
            assert isinstance(failed.value.__cause__, TimeoutError | redis.exceptions.TimeoutError)
            assert FAST_TIMEOUT <= elapsed < STALLED_CALL_BOUND_SECONDS, elapsed
    finally:
        redis_server.resume()
    assert await store.get("k") == VALUE  # after the stall the store works again
    await store.close()
