"""A fleet-wide generation lock on Redis, so a chunk is generated once for every replica.

``acquire`` is ``SET <prefix><key> <token> NX PX <ttl>``: exactly one caller gets the lock; the
expiry frees it if the holder dies. ``release`` deletes it only if the token is still ours (a
compare-and-delete script), so a holder that outlived its expiry cannot free someone else's
lock. Every call has a short timeout; a Redis that fails raises ``StoreError`` and the caller
generates locally: the lock saves work, it is never needed for correctness.
"""

from __future__ import annotations

import asyncio
import secrets
from collections.abc import Awaitable, Callable

import redis.asyncio
import redis.exceptions
from redis.asyncio.retry import Retry
from redis.backoff import NoBackoff

from worldgen.errors import StoreError
from worldgen.store.breaker import CircuitBreaker
from worldgen.store.urls import redact, scrub

DEFAULT_TTL_SECONDS = 10.0
"""Longer than any generation takes (milliseconds), short enough that a dead holder's chunk
waits little: waiters also give up after their own, shorter bound."""
DEFAULT_TIMEOUT_SECONDS = 0.1
"""Per Redis call; on loopback or a LAN a lock round trip takes well under a millisecond. A
miss during a Redis stall waits for this on top of its lookup's timeout, so it is as short as
the store's (``worldgen.store.redis.DEFAULT_SOCKET_TIMEOUT``)."""

_RELEASE = """
if redis.call('get', KEYS[1]) == ARGV[1] then
    return redis.call('del', KEYS[1])
end
return 0
"""


class FleetLock:
    """Per-key generation locks shared by every replica that uses the same Redis.

    Parameters
    ----------
    url : str
        redis-py URL; ``self.url`` keeps it without its password, as messages show it.
    prefix : str
        Prepended to the chunk key.
    ttl_seconds : float
        Lock expiry.
    timeout_seconds : float
        Socket, connect and pool timeout of every call.
    """

    def __init__(
        self,
        url: str,
        *,
        prefix: str = "wg-lock:",
        ttl_seconds: float = DEFAULT_TTL_SECONDS,
        timeout_seconds: float = DEFAULT_TIMEOUT_SECONDS,
    ) -> None:
        self.url = redact(url)
        self._secret_url = url  # only to scrub the password out of client errors
        self.prefix = prefix
        self.ttl_ms = int(ttl_seconds * 1000)
        self._deadline = 3 * timeout_seconds
        pool = redis.asyncio.BlockingConnectionPool.from_url(
            url,
            timeout=timeout_seconds,
            socket_timeout=timeout_seconds,
            socket_connect_timeout=timeout_seconds,
            retry=Retry(NoBackoff(), retries=0),
        )
        self._client = redis.asyncio.Redis.from_pool(pool)
        # A stalled Redis would cost every miss a timeout; past a few failures the lock is
        # skipped outright until a probe gets through.
        self.breaker = CircuitBreaker("fleet-lock")

    async def acquire(self, key: str) -> str | None:
        """A token if we now hold the lock of ``key``, None if another holder has it."""
        token = secrets.token_hex(16)
        acquired = await self._call(
            lambda: self._client.set(self.prefix + key, token, nx=True, px=self.ttl_ms)
        )
        return token if acquired else None

    async def release(self, key: str, token: str) -> None:
        """Free the lock of ``key`` if ``token`` still holds it."""
        await self._call(lambda: self._client.eval(_RELEASE, 1, self.prefix + key, token))

    async def close(self) -> None:
        """Close the connection pool."""
        await self._client.aclose()

    async def _call(self, command: Callable[[], Awaitable[object]]) -> object:
        permit = self.breaker.allow()
        if permit is None:
            raise StoreError("fleet lock bypassed while Redis keeps failing")
        try:
            result = await asyncio.wait_for(command(), self._deadline)
        except (redis.exceptions.RedisError, OSError, TimeoutError) as error:
            failure = StoreError(
                f"fleet lock on {self.url} unavailable: {scrub(repr(error), self._secret_url)}"
            )
            self.breaker.record_failure(failure, permit)  # its log shows the failure
            raise failure from error
        self.breaker.record_success(permit)
        return result
