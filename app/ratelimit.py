"""Per-client token buckets: ``rate`` requests a second on average, ``burst`` at once; a refused
request learns how long until its next token (``Retry-After``).

Two stores of buckets, one behaviour:

- :class:`RateLimiter`, in process: one (tokens, last time) pair per client, at most
  ``max_clients`` of them; past that the least recently seen client is forgotten (it comes back
  with a full bucket, which is what an idle client would have anyway after ``burst / rate``
  seconds). A server of W worker processes behind one port allows a client up to W times the
  rate this way.
- :class:`RedisRateLimiter`, fleet-wide: the same bucket as a Redis hash per client, updated by
  one Lua script (:data:`TAKE_SCRIPT`) on Redis's own clock, so every process and replica of
  the fleet spends from one bucket and two of them taking at once never both get the last
  token. A bucket expires once it would be full again.

:class:`SharedRateLimiter` is what the service uses: Redis when there is one, behind a circuit
breaker; while Redis fails, each process falls back to its own in-process buckets (a client
may then get up to one more burst per process), and a request is never failed for it.
"""

from __future__ import annotations

import asyncio
import collections
import logging
import math
import threading
import time
from collections.abc import Callable

import redis.asyncio
import redis.exceptions
from redis.asyncio.retry import Retry
from redis.backoff import NoBackoff

from worldgen.errors import StoreError
from worldgen.store.breaker import CircuitBreaker
from worldgen.store.urls import redact, scrub

log = logging.getLogger("app.ratelimit")

DEFAULT_MAX_CLIENTS = 100_000
"""Clients remembered at most in process: ~100 bytes each, ~10 MB."""
REDIS_TIMEOUT_SECONDS = 0.25
"""Socket timeout of one call to Redis: a loopback or LAN round trip takes well under a
millisecond; past this the request is limited in process instead of waiting."""
REDIS_DEADLINE_SECONDS = 3 * REDIS_TIMEOUT_SECONDS
"""What one take may wait for Redis in all: connecting, EVALSHA, and EVAL if Redis does not
know the script yet, each within the socket timeout."""
TAKE_SCRIPT = """
local now = redis.call('TIME')
now = tonumber(now[1]) + tonumber(now[2]) / 1000000
local rate, burst = tonumber(ARGV[1]), tonumber(ARGV[2])
local bucket = redis.call('HMGET', KEYS[1], 'tokens', 'at')
local tokens = tonumber(bucket[1]) or burst
local at = tonumber(bucket[2]) or now
tokens = math.min(burst, tokens + math.max(0, now - at) * rate)
local wait = 0
if tokens >= 1 then
  tokens = tokens - 1
else
  wait = (1 - tokens) / rate
end
redis.call('HSET', KEYS[1], 'tokens', tostring(tokens), 'at', tostring(now))
redis.call('PEXPIRE', KEYS[1], math.ceil((burst - tokens) / rate * 1000) + 1000)
return tostring(wait)
"""
"""Refill ``KEYS[1]``'s bucket for the time since its last use, spend a token if there is one,
and answer the seconds until the next (0: spent), as a string (a Lua number would reach the
client truncated to an integer). Redis's clock: the replicas' clocks may differ."""


class RateLimiter:
    """Token buckets by client key in this process; ``clock`` is monotonic seconds (tests pass
    a fake one)."""

    def __init__(
        self,
        rate: float,
        burst: int,
        *,
        max_clients: int = DEFAULT_MAX_CLIENTS,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        _check(rate, burst)
        if max_clients < 1:
            raise ValueError(f"need max_clients >= 1, got {max_clients}")
        self.rate = rate
        self.burst = burst
        self.max_clients = max_clients
        self._clock = clock
        self._buckets: collections.OrderedDict[str, tuple[float, float]] = collections.OrderedDict()
        self._lock = threading.Lock()

    def take(self, client: str) -> float:
        """Spend one of ``client``'s tokens and return 0.0, or return the seconds until it has
        one (nothing spent)."""
        now = self._clock()
        with self._lock:
            tokens, then = self._buckets.pop(client, (float(self.burst), now))
            tokens = min(float(self.burst), tokens + (now - then) * self.rate)
            wait = 0.0
            if tokens >= 1.0:
                tokens -= 1.0
            else:
                wait = (1.0 - tokens) / self.rate
            self._buckets[client] = (tokens, now)
            while len(self._buckets) > self.max_clients:
                self._buckets.popitem(last=False)
            return wait


class RedisRateLimiter:
    """Token buckets by client key in Redis, shared by every process using the same ``url``
    and ``key_prefix``: the bucket of client ``c`` is the hash ``<key_prefix><c>``.

    Failures (a refused connection, a timeout, an error reply) are ``StoreError`` with the
    URL redacted.
    """

    def __init__(self, url: str, rate: float, burst: int, *, key_prefix: str = "") -> None:
        _check(rate, burst)
        self.rate = rate
        self.burst = burst
        self.url = redact(url)
        self._secret_url = url  # only to scrub the password out of client errors
        self._prefix = key_prefix
        self._client = redis.asyncio.Redis.from_url(
            url,
            socket_timeout=REDIS_TIMEOUT_SECONDS,
            socket_connect_timeout=REDIS_TIMEOUT_SECONDS,
            retry=Retry(NoBackoff(), retries=0),
        )
        self._script = self._client.register_script(TAKE_SCRIPT)

    async def take(self, client: str) -> float:
        """Spend one of ``client``'s tokens and return 0.0, or return the seconds until it has
        one (nothing spent)."""
        try:
            async with asyncio.timeout(REDIS_DEADLINE_SECONDS):
                answer = await self._script(
                    keys=[self._prefix + client], args=[self.rate, self.burst]
                )
            return max(0.0, float(answer))
        except (redis.exceptions.RedisError, OSError, TimeoutError, ValueError) as error:
            detail = scrub(repr(error), self._secret_url)
            raise StoreError(f"rate limiter on {self.url}: {detail}") from error

    async def close(self) -> None:
        """Close the client and its connections."""
        await self._client.aclose()


class SharedRateLimiter:
    """The fleet's buckets in Redis when ``redis_url`` is given, else this process's; while
    Redis fails (its breaker open), this process's (see the module docstring)."""

    def __init__(
        self,
        rate: float,
        burst: int,
        *,
        redis_url: str | None = None,
        key_prefix: str = "",
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.rate = rate
        self.burst = burst
        self.local = RateLimiter(rate, burst, clock=clock)
        self.shared = (
            RedisRateLimiter(redis_url, rate, burst, key_prefix=key_prefix) if redis_url else None
        )
        self.breaker = CircuitBreaker("rate limiter (redis)", clock=clock)

    async def take(self, client: str) -> float:
        """Spend one of ``client``'s tokens and return 0.0, or the seconds until it has one."""
        if self.shared is None:
            return self.local.take(client)
        permit = self.breaker.allow()
        if permit is None:
            return self.local.take(client)
        try:
            wait = await self.shared.take(client)
        except StoreError as error:
            self.breaker.record_failure(error, permit)  # its log says so, once per opening
            log.debug("limiting in process: %s", error)
            return self.local.take(client)
        self.breaker.record_success(permit)
        return wait

    async def close(self) -> None:
        """Close the Redis client, if any."""
        if self.shared is not None:
            await self.shared.close()


def _check(rate: float, burst: int) -> None:
    if not (rate > 0 and math.isfinite(rate)) or burst < 1:
        raise ValueError(f"need rate > 0 and burst >= 1: {rate}, {burst}")
