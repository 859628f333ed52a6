"""Every kind of work the service does goes through one board: maps, tiles, textures and column
batches are shared, admitted by cost on their own lane, and cancelled when nobody waits."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from pathlib import Path

import pytest
from conftest import RedisServer

from worldgen.errors import Overloaded
from worldgen.noise import texture
from worldgen.service import ChunkRequest, ChunkService, MapRequest
from worldgen.service.columns import (
    ColumnRequest,
    fetch_column_batch,
    prepare_columns,
)
from worldgen.service.textures import TextureRequest, fetch_texture, prepare_texture
from worldgen.service.tiles import TileRequest, prepare_tile
from worldgen.service.worlds import MemoryWorldIndex, WorldRegistry
from worldgen.store import MemoryStore, RedisStore, TieredStore
from worldgen.terrain import presets
from worldgen.terrain.config import WorldConfig

pytestmark = pytest.mark.anyio

COLUMNS_PER_BATCH = 256
COLUMN_BATCHES = 9
"""The issue's case: nine batches of 256 LOD-3 columns at once, all of which got 503."""


@pytest.fixture
async def service(tmp_path: Path) -> AsyncIterator[ChunkService]:
    service = ChunkService(TieredStore(memory=MemoryStore()), workers=1)
    yield service
    await service.close()


async def test_identical_maps_at_once_are_rendered_once(service: ChunkService) -> None:
    prepared = service.prepare_map(MapRequest(seed=3, x=0, z=0, size=256, scale=4))
    results = await asyncio.gather(*(service.fetch_map(prepared) for _ in range(3)))
    assert len({result.data for result in results}) == 1
    assert results[0].data[:8] == b"\x89PNG\r\n\x1a\n"
    assert (service.board.counters.started, service.board.counters.joined) == (1, 2)
    assert service.overloaded == 0


async def test_identical_textures_at_once_are_rendered_once(service: ChunkService) -> None:
    request = TextureRequest("opensimplex2s", seed=11, size=512, octaves=4)
    prepared = prepare_texture(request)
    results = await asyncio.gather(*(fetch_texture(service, prepared) for _ in range(6)))
    assert {result.data for result in results} == {texture.texture_png(prepared.spec)}
    assert (service.board.counters.started, service.board.counters.joined) == (1, 5)
    assert service.background_lane.counters.admitted == 1
    assert service.chunk_lane.counters.admitted == 0  # a texture is background work


async def test_chunks_are_generated_while_a_coarse_tile_renders(service: ChunkService) -> None:
    tile = prepare_tile(TileRequest(seed=4, z=2, x=0, y=0))
    rendering = asyncio.create_task(service.fetch_tile(tile))
    await asyncio.sleep(0.05)
    chunks = [ChunkRequest(seed=4, cx=i, cy=0, cz=9, fmt="rle") for i in range(8)]
    answered = await asyncio.gather(*(service.get(chunk) for chunk in chunks))
    assert not rendering.done(), "the chunks waited for the tile"
    assert [result.cache for result in answered] == ["miss"] * len(chunks)
    assert (await rendering).data[:8] == b"\x89PNG\r\n\x1a\n"
    # The tile's measured cost, hundreds of chunks' worth, is what it now takes of its lane.
    model = service.board.model
    chunk_ms = model.estimate(service.chunk_cost(service.prepare(chunks[0])))
    assert model.estimate(service.tile_cost(tile)) > 20 * chunk_ms


async def test_a_second_coarse_tile_is_refused_while_the_lane_holds_the_first(
    service: ChunkService,
) -> None:
    first = prepare_tile(TileRequest(seed=4, z=2, x=0, y=0))
    await service.fetch_tile(first)  # measured: the cost of a zoom-2 tile of this world
    service.background_lane.budget_ms = 1.5 * service.board.model.estimate(service.tile_cost(first))
    service.background_lane.line_budget_ms = 0.0  # no line: what does not fit is refused
    tiles = [prepare_tile(TileRequest(seed=4, z=2, x=x, y=1)) for x in range(2)]
    outcomes = await asyncio.gather(
        *(service.fetch_tile(tile) for tile in tiles), return_exceptions=True
    )
    refused = [outcome for outcome in outcomes if isinstance(outcome, Overloaded)]
    assert len(refused) == 1  # by cost: the lane had room for 31 more items
    assert refused[0].retry_after >= 1
    assert service.overloaded == 1


async def test_nine_column_batches_at_once_all_complete(service: ChunkService) -> None:
    batches = [
        [
            prepare_columns(ColumnRequest(seed, 3, x, z))
            for x in range(16)
            for z in range(COLUMNS_PER_BATCH // 16)
        ]
        for seed in range(COLUMN_BATCHES)
    ]
    documents = await asyncio.gather(*(fetch_column_batch(service, b) for b in batches))
    assert all(doc.startswith(b'{"columns":[') for doc in documents)
    assert service.overloaded == 0
    assert service.background_lane.counters.waited > 0  # they took turns in line
    assert service.board.counters.started == COLUMN_BATCHES * COLUMNS_PER_BATCH


async def test_a_column_batch_nobody_waits_for_stops_computing(service: ChunkService) -> None:
    batch = [prepare_columns(ColumnRequest(21, 3, x, 0)) for x in range(COLUMNS_PER_BATCH)]
    caller = asyncio.create_task(fetch_column_batch(service, batch))
    await asyncio.sleep(0.2)
    caller.cancel()
    with pytest.raises(asyncio.CancelledError):
        await caller
    await service.drain()
    counters = service.board.counters
    assert counters.cancelled > 0
    assert counters.started - counters.cancelled < COLUMNS_PER_BATCH // 2
    assert service.column_batches.active == 0
    assert service.background_lane.items == 0


async def test_concurrent_first_lookups_of_a_world_read_it_once(
    redis_server: RedisServer,
) -> None:
    store = TieredStore(redis=RedisStore(redis_server.url))  # a lookup that waits for a reply
    config = WorldConfig.from_json({**presets.get("default").to_json(), "name": "looked-up"})
    created = await WorldRegistry(store, MemoryWorldIndex()).create(config)
    fresh = WorldRegistry(store, MemoryWorldIndex())  # nothing parsed yet, as in a new worker
    before = _redis_answers(store)
    worlds = await asyncio.gather(*(fresh.get(created.world.world_id) for _ in range(20)))
    assert {world.config for world in worlds} == {config}
    assert _redis_answers(store) - before == 1
    await store.close()


def _redis_answers(store: TieredStore) -> int:
    answered = store.stats()["answered"]
    assert isinstance(answered, dict)
    count = answered["redis"]
    assert isinstance(count, int)
    return count
