"""Chunk stores: memory, disk (diskcache), Redis, and the tiered stack of them.

See :mod:`worldgen.store.base` for the protocol, :mod:`worldgen.store.integrity` for the stored
format and :mod:`worldgen.store.tiered` for how tiers degrade.
"""

from worldgen.store.base import ChunkStore, Stats, StoredValue
from worldgen.store.breaker import BreakerState, CircuitBreaker, Permit
from worldgen.store.build import TierOptions, build_store
from worldgen.store.disk import DiskStore
from worldgen.store.memory import MemoryStore
from worldgen.store.redis import RedisStore
from worldgen.store.tiered import Lookup, TieredStore

__all__ = [
    "BreakerState",
    "ChunkStore",
    "CircuitBreaker",
    "DiskStore",
    "Lookup",
    "MemoryStore",
    "Permit",
    "RedisStore",
    "Stats",
    "StoredValue",
    "TierOptions",
    "TieredStore",
    "build_store",
]
