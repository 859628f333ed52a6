"""One place that builds the tiered store: the server, pre-generation and the benchmarks.

:class:`TierOptions` says which tiers to stack and how big; :func:`build_store` makes them.
A tier is left out when its option says so: ``memory_bytes=0``, ``disk_dir=None``,
``redis_url=None``, ``postgres_url=None``. Example, the server's defaults with a shared Redis::

    build_store(TierOptions(disk_dir=default_cache_dir(), redis_url="redis://redis:6379/0"))
"""

from __future__ import annotations

import dataclasses
import os

from worldgen.store.breaker import DEFAULT_COOLDOWN_SECONDS, DEFAULT_FAILURE_THRESHOLD
from worldgen.store.disk import DEFAULT_SIZE_LIMIT, DiskStore
from worldgen.store.memory import DEFAULT_MAX_BYTES, MemoryStore
from worldgen.store.postgres import PostgresStore
from worldgen.store.redis import RedisStore
from worldgen.store.tiered import TieredStore


@dataclasses.dataclass(frozen=True, slots=True)
class TierOptions:
    """Which tiers to stack, fastest first, and their bounds.

    Attributes
    ----------
    memory_bytes : int
        Budget of the in-process LRU in bytes; 0 leaves the memory tier out.
    disk_dir : str, os.PathLike or None
        Directory of the disk cache; None leaves the disk tier out.
    disk_bytes : int
        Bound on the disk cache's volume in bytes.
    redis_url : str or None
        URL of the shared Redis; None leaves the Redis tier out.
    redis_key_prefix : str
        Prepended to every Redis key.
    redis_ttl_seconds : int or None
        Expiry of Redis entries; None keeps them until Redis evicts them.
    postgres_url : str or None
        URL of the durable PostgreSQL tier, read after Redis; None leaves it out.
    failure_threshold : int
        Consecutive failures of one kind (reads or writes) that open a tier's breaker.
    cooldown_seconds : float
        Seconds before an open breaker lets a probe through.
    """

    memory_bytes: int = DEFAULT_MAX_BYTES
    disk_dir: str | os.PathLike[str] | None = None
    disk_bytes: int = DEFAULT_SIZE_LIMIT
    redis_url: str | None = None
    redis_key_prefix: str = ""
    redis_ttl_seconds: int | None = None
    postgres_url: str | None = None
    failure_threshold: int = DEFAULT_FAILURE_THRESHOLD
    cooldown_seconds: float = DEFAULT_COOLDOWN_SECONDS


def build_store(options: TierOptions) -> TieredStore:
    """The tiered store ``options`` describe; no connection or file is opened yet."""
    memory = MemoryStore(options.memory_bytes) if options.memory_bytes else None
    disk = (
        DiskStore(options.disk_dir, size_limit=options.disk_bytes)
        if options.disk_dir is not None
        else None
    )
    redis = (
        RedisStore(
            options.redis_url,
            key_prefix=options.redis_key_prefix,
            ttl_seconds=options.redis_ttl_seconds,
        )
        if options.redis_url is not None
        else None
    )
    postgres = PostgresStore(options.postgres_url) if options.postgres_url is not None else None
    return TieredStore(
        memory=memory,
        disk=disk,
        redis=redis,
        postgres=postgres,
        failure_threshold=options.failure_threshold,
        cooldown_seconds=options.cooldown_seconds,
    )
