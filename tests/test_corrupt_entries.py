"""A corrupt stored chunk over HTTP: the service serves the right bytes and stores them again.

The store tests (``test_store_disk.py``, ``test_store_redis.py``) show that a tier finds a
damaged envelope, deletes it and answers a miss. Here the whole service does it: a chunk is
generated and written to the disk tier or to a real Redis (a private redis-server), the stored
entry is damaged behind the service's back, and a new service (its memory tier empty) is asked
for the chunk: it must answer the chunk the library makes, count the corrupt entry, and leave a
sound entry with those bytes in the tier.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import diskcache
import pytest
import redis
from conftest import RedisServer
from fastapi.testclient import TestClient
from prometheus_client.parser import text_string_to_metric_families
from urls import world_url

from app.main import create_app
from app.settings import Settings
from worldgen import World
from worldgen.formats.chunk import encode_chunk, get_format
from worldgen.service import ChunkRequest
from worldgen.service.request import prepare_chunk
from worldgen.store.integrity import HEADER_SIZE, decode_envelope

PATH = f"{world_url(42)}/chunks/3/0/-7.glb"
PREFIX = "corrupt-test:"
PLAIN = {"Accept-Encoding": "identity"}


class Tier:
    """Raw access to one tier's entries, bypassing the service (as a damaged disk would)."""

    def __init__(self, name: str, cache_dir: Path, redis_url: str | None) -> None:
        self.name = name
        self.cache_dir = cache_dir
        self.redis_url = redis_url

    def settings(self) -> dict[str, Any]:
        if self.name == "disk":
            return {}
        return {"redis_url": self.redis_url, "redis_key_prefix": PREFIX, "disk_cache_mb": 0}

    def read(self, key: str) -> bytes:
        if self.name == "disk":
            with diskcache.Cache(str(self.cache_dir)) as cache:
                raw = cache.get(key)
        else:
            with redis.Redis.from_url(str(self.redis_url)) as client:
                raw = client.get(PREFIX + key)
        assert isinstance(raw, bytes), f"no entry {key!r} in {self.name}"
        return raw

    def write(self, key: str, raw: bytes) -> None:
        if self.name == "disk":
            with diskcache.Cache(str(self.cache_dir)) as cache:
                cache.set(key, raw)
        else:
            with redis.Redis.from_url(str(self.redis_url)) as client:
                client.set(PREFIX + key, raw)


@pytest.fixture(params=["disk", "redis"])
def tier(request: pytest.FixtureRequest, tmp_path: Path) -> Tier:
    url = None
    if request.param == "redis":
        server: RedisServer = request.getfixturevalue("redis_server")
        url = server.url
    return Tier(request.param, tmp_path / "cache", url)


def client_of(tier: Tier) -> TestClient:
    """A new service (empty memory tier) on the tier's entries."""
    return TestClient(
        create_app(Settings(cache_dir=tier.cache_dir, warmup=False, **tier.settings()))
    )


def corrupt_count(client: TestClient, name: str) -> float:
    for family in text_string_to_metric_families(client.get("/metrics").text):
        for sample in family.samples:
            if sample.name == "worldgen_store_corrupt_total" and sample.labels["tier"] == name:
                return sample.value
    raise AssertionError(f"no corrupt count of tier {name}")


@pytest.mark.parametrize("damage", ["payload", "header", "truncated"])
def test_a_corrupt_entry_is_regenerated_served_right_and_rewritten(tier: Tier, damage: str) -> None:
    prepared = prepare_chunk(ChunkRequest(42, 3, 0, -7, "glb", preset="default@2"))
    key = prepared.key.key
    expected = encode_chunk(
        World(42, "default@2"), World(42, "default@2").chunk(3, 0, -7), get_format("glb")
    ).data
    with client_of(tier) as client:
        first = client.get(PATH, headers=PLAIN)
        assert (first.status_code, first.headers["x-cache"]) == (200, "miss")
        assert first.headers["etag"] == prepared.etag
        assert first.content == expected
    # closed: the write-behind is done
    sound = tier.read(key)
    assert decode_envelope(key, sound).data == expected
    broken = bytearray(sound)
    if damage == "payload":
        broken[len(broken) // 2] ^= 0x01  # one bit of the GLB
    elif damage == "header":
        broken[HEADER_SIZE - 1] ^= 0x80  # the checksum itself
    else:
        del broken[-1000:]  # a torn write
    tier.write(key, bytes(broken))

    with client_of(tier) as client:
        again = client.get(PATH, headers=PLAIN)
        assert (again.status_code, again.headers["x-cache"]) == (200, "miss")
        assert again.headers["etag"] == prepared.etag
        assert again.content == expected
        assert corrupt_count(client, tier.name) == 1.0
    rewritten = tier.read(key)
    assert decode_envelope(key, rewritten).data == expected
    with client_of(tier) as client:  # and the next service finds it sound
        hit = client.get(PATH, headers=PLAIN)
        assert (hit.headers["x-cache"], hit.content) == (tier.name, expected)
        assert corrupt_count(client, tier.name) == 0.0
