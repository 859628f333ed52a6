"""The column index against generated chunks (LOD 0 and LOD k), the region form, the bounds."""

from __future__ import annotations

import asyncio
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import pytest
from fastapi import FastAPI
from urls import world_url

from app.main import create_app
from app.settings import Settings
from worldgen import World
from worldgen.errors import ChunkOutOfBounds, InvalidArgumentType, LevelOutOfRange, Overloaded
from worldgen.formats.chunk_mesh import water_mesh
from worldgen.mesh import lod_mesh
from worldgen.service import ChunkService
from worldgen.service.columns import PRIOR_MS, ColumnRequest, fetch_columns, prepare_columns
from worldgen.store import MemoryStore, TieredStore
from worldgen.terrain import Chunk, materials, presets
from worldgen.terrain import world as world_module
from worldgen.terrain.columns import (
    REGION_COLUMNS,
    ColumnIndex,
    column_index,
    column_region,
)
from worldgen.terrain.lod import MAX_LOD
from worldgen.tools.servers import AppThread

COLUMNS = [
    ("default", 42, 0, 0),  # coast
    ("default", 42, -20, 11),  # deep sea
    ("default", 7, 100, -3),  # hills with cliffs
    ("islands", 7, 2, -5),
    ("caves", 3, -4, 9),  # huge caverns
    ("perlin", 5, -9, -2),
    ("flat", 1, -3, 4),
]


def cy_range(world: World, lod: int) -> range:
    """Every cy of the world at level ``lod`` (the chunks' own bounds)."""
    span = world.chunk_size << lod
    return range(world.config.min_y // span, -(-world.config.max_y // span))


def has_both_signs(chunk: Chunk) -> bool:
    """Whether the chunk's samples (face samples at s/2 included) hold solid and non-solid:
    true of every chunk with a terrain triangle, its transition parts' included."""
    samples = [chunk.density.ravel()]
    if chunk.face_density is not None:
        samples.append(chunk.face_density.ravel())
    values = np.concatenate(samples)
    return bool((values > 0).any() and (values <= 0).any())


def meshed(chunk: Chunk) -> bool:
    """Whether the chunk has triangles: terrain (or could, by its samples' signs) or water."""
    return has_both_signs(chunk) or water_mesh(chunk).triangle_count > 0


def inside(cy: int, bounds: tuple[int, int]) -> bool:
    return bounds[0] <= cy <= bounds[1]


@pytest.mark.parametrize(("preset", "seed", "cx", "cz"), COLUMNS)
def test_every_lod0_chunk_with_triangles_is_listed(
    preset: str, seed: int, cx: int, cz: int
) -> None:
    world = World(seed, preset)
    index = column_index(world, 0, cx, cz)
    assert inside(index.surface[0], index.any_surface)
    assert inside(index.surface[1], index.any_surface)
    with_triangles = []
    for cy in cy_range(world, 0):
        chunk = world.chunk(cx, cy, cz)
        if chunk.mesh().triangle_count or meshed(chunk):
            with_triangles.append(cy)
            assert inside(cy, index.any_surface), (cy, index)
    assert with_triangles  # every column of these worlds has a surface
    # Not vacuous: the ends of the range are chunks with triangles, or at most one off.
    assert index.any_surface[1] - max(with_triangles) <= 1
    assert min(with_triangles) - index.any_surface[0] <= 1


@pytest.mark.parametrize("lod", [0, 3])
@pytest.mark.parametrize("preset", presets.names())
def test_every_preset_is_covered(preset: str, lod: int) -> None:
    # Every preset, those added later included: the proof reads the density's terms (terrain,
    # overhangs, caves, sea); content that adds others must extend it, or this fails.
    world = World(11, preset)
    for cx, cz in [(1, -2), (-6, 3)]:
        index = column_index(world, lod, cx, cz)
        for cy in cy_range(world, lod):
            if meshed(world.chunk(cx, cy, cz, lod=lod)):
                assert inside(cy, index.any_surface), (cy, index)


@pytest.mark.parametrize(("preset", "seed", "cx", "cz"), COLUMNS)
def test_the_top_surface_lies_in_the_surface_range(
    preset: str, seed: int, cx: int, cz: int
) -> None:
    # The top solid voxel of every column open to the sky (not stone under cave air), and the
    # water surface above it, lie in chunks of the surface range.
    world = World(seed, preset)
    index = column_index(world, 0, cx, cz)
    n = world.chunk_size
    top = np.full((n, n), world.config.min_y - 1)
    top_material = np.zeros((n, n), dtype=np.uint8)
    water = np.zeros((n, n), dtype=bool)
    for cy in cy_range(world, 0):
        chunk = world.chunk(cx, cy, cz)
        solid = chunk.density[:-1, :-1, :-1] > 0
        for j in range(n):
            top = np.where(solid[j], cy * n + j, top)
            top_material = np.where(solid[j], chunk.materials[j], top_material)
            water |= chunk.materials[j] == materials.WATER
    open_to_sky = top_material != materials.STONE
    for cy in np.unique(top[open_to_sky] // n):
        assert inside(int(cy), index.surface), (cy, index)
    if water.any():
        assert inside((world.config.sea_level - 1) // n, index.surface)


@pytest.mark.parametrize("lod", range(1, MAX_LOD + 1))
@pytest.mark.parametrize(
    ("preset", "seed", "cx", "cz"),
    [("default", 42, 0, 0), ("caves", 3, -1, 2), ("islands", 7, -1, -1)],
)
def test_every_lod_chunk_with_triangles_is_listed(
    preset: str, seed: int, cx: int, cz: int, lod: int
) -> None:
    world = World(seed, preset)
    index = column_index(world, lod, cx, cz)
    with_triangles = [cy for cy in cy_range(world, lod) if meshed(world.chunk(cx, cy, cz, lod=lod))]
    assert with_triangles
    for cy in with_triangles:
        assert inside(cy, index.any_surface), (cy, index)


@pytest.mark.parametrize("lod", range(1, MAX_LOD + 1))
@pytest.mark.parametrize(
    ("preset", "seed", "cx", "cz"), [("default", 9, 2, -3), ("caves", 3, -1, 1)]
)
def test_every_lod_mesh_with_triangles_is_listed(
    preset: str, seed: int, cx: int, cz: int, lod: int
) -> None:
    # The real meshes: body and all six transition parts of every chunk of the column.
    world = World(seed, preset)
    index = column_index(world, lod, cx, cz)
    for cy in cy_range(world, lod):
        chunk = world.chunk(cx, cy, cz, lod=lod)
        assert chunk.face_density is not None  # every level above 0 has face samples
        meshes = lod_mesh(chunk.density_halo, chunk.materials_halo, chunk.face_density, 1 << lod)
        parts = [meshes.body, *meshes.transitions, water_mesh(chunk)]
        if any(part.triangle_count for part in parts):
            assert inside(cy, index.any_surface), (cy, index)


@pytest.mark.parametrize("lod", range(1, MAX_LOD + 1))
@pytest.mark.parametrize(
    ("preset", "seed", "cx", "cz"),
    [("default", 42, -1, 0), ("caves", 3, 1, -2), ("islands", 7, 0, 1)],
)
def test_the_lod_top_surface_lies_in_the_surface_range(
    preset: str, seed: int, cx: int, cz: int, lod: int
) -> None:
    # The top solid sample of every LOD sample column open to the sky (its material is not
    # stone), and the water's top sample, lie in chunks of the surface range.
    world = World(seed, preset)
    index = column_index(world, lod, cx, cz)
    n = world.chunk_size
    span = n << lod
    top = np.full((n, n), np.iinfo(np.int64).min)
    top_material = np.zeros((n, n), dtype=np.uint8)
    water_chunks = set()
    for cy in cy_range(world, lod):
        chunk = world.chunk(cx, cy, cz, lod=lod)
        solid = chunk.density[:-1, :-1, :-1] > 0
        for j in range(n):
            top = np.where(solid[j], cy * span + j * chunk.spacing, top)
            top_material = np.where(solid[j], chunk.materials[j], top_material)
            if (chunk.materials[j] == materials.WATER).any():
                water_chunks.add(cy)
    open_to_sky = (top_material != materials.STONE) & (top > np.iinfo(np.int64).min)
    assert open_to_sky.any()
    for cy in np.unique(top[open_to_sky] // span):
        assert inside(int(cy), index.surface), (cy, index)
    if water_chunks:  # the highest water sample's chunk holds the water surface
        assert inside(max(water_chunks), index.surface)


@pytest.mark.parametrize("lod", [0, 2, 5])
@pytest.mark.parametrize(("rx", "rz"), [(0, 0), (-1, 2)])
def test_region_equals_its_columns(lod: int, rx: int, rz: int) -> None:
    world = World(42, "default")
    region = column_region(world, lod, rx, rz)
    assert region.surface_min.shape == (REGION_COLUMNS, REGION_COLUMNS)
    assert (region.any_min <= region.surface_min).all()
    assert (region.surface_min <= region.surface_max).all()
    assert (region.surface_max <= region.any_max).all()
    for j in range(0, REGION_COLUMNS, 5):
        for i in range(0, REGION_COLUMNS, 3):
            cx, cz = rx * REGION_COLUMNS + i, rz * REGION_COLUMNS + j
            assert region.column(i, j) == column_index(world, lod, cx, cz)


def test_flat_world_is_one_chunk() -> None:
    # Grass at y = 0 with air above: only chunk 0 (voxels 0..31) has triangles, at every level.
    world = World(1, "flat")
    for lod in range(MAX_LOD + 1):
        assert column_index(world, lod, -5, 7) == ColumnIndex(lod, -5, 7, (0, 0), (0, 0))


@pytest.mark.parametrize(
    ("lod", "cx", "cz", "error", "parameter"),
    [
        (7, 0, 0, LevelOutOfRange, "lod"),
        (-1, 0, 0, LevelOutOfRange, "lod"),
        (1.0, 0, 0, InvalidArgumentType, "lod"),
        (0, 2**20, 0, ChunkOutOfBounds, "cx"),
        (6, 0, -(2**25 // 2048) - 1, ChunkOutOfBounds, "cz"),
        (0, True, 0, InvalidArgumentType, "cx"),
    ],
)
def test_bad_columns(
    lod: object, cx: object, cz: object, error: type[Exception], parameter: str
) -> None:
    with pytest.raises(error) as caught:
        column_index(World(1, "default"), lod, cx, cz)
    assert getattr(caught.value, "parameter", None) == parameter


def test_column_bounds_scale_with_the_level() -> None:
    world = World(1, "default")
    limit = 2**25 // (32 << 6)
    column_index(world, 6, limit - 1, -limit)
    with pytest.raises(ChunkOutOfBounds, match=r"\[-16384, 16383\]"):
        column_index(world, 6, limit, 0)


@pytest.mark.parametrize(
    ("lod", "rx", "error", "parameter"),
    [
        (0, 2**25 // 32 // REGION_COLUMNS, ChunkOutOfBounds, "rx"),
        (6, -(2**25 // 2048 // REGION_COLUMNS) - 1, ChunkOutOfBounds, "rx"),
        (0, 0.5, InvalidArgumentType, "rx"),
        (9, 0, LevelOutOfRange, "lod"),
    ],
)
def test_bad_regions(lod: object, rx: object, error: type[Exception], parameter: str) -> None:
    with pytest.raises(error) as caught:
        column_region(World(1, "default"), lod, rx, 0)
    assert getattr(caught.value, "parameter", None) == parameter


# --- HTTP ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[AppThread]:
    cache_dir: Path = tmp_path_factory.mktemp("columns-cache")

    def make_app(port: int) -> FastAPI:
        return create_app(Settings(cache_dir=cache_dir, port=port, warmup=False))

    with AppThread(make_app) as running:
        yield running


def test_http_column_document(server: AppThread) -> None:
    url = f"{server.url}{world_url(42, 'caves@1')}/lod/3/columns/-1/2.json"
    with httpx.Client() as client:
        first = client.get(url)
        assert first.status_code == 200, first.text
        assert first.headers["content-type"] == "application/json"
        assert first.headers["cache-control"] == "public, max-age=31536000, immutable"
        index = column_index(World(42, "caves"), 3, -1, 2)
        assert first.json() == {
            "lod": 3,
            "cx": -1,
            "cz": 2,
            "chunk_size": 32,
            "spacing": 8,
            "exact": False,
            "surface": {"cy_min": index.surface[0], "cy_max": index.surface[1]},
            "any_surface": {"cy_min": index.any_surface[0], "cy_max": index.any_surface[1]},
        }
        etag = first.headers["etag"]
        assert client.get(url, headers={"If-None-Match": etag}).status_code == 304
        assert client.get(url).headers["x-cache"] == "memory"
        head = client.head(url)
        assert head.status_code == 200
        assert head.content == b""
        other = client.get(url.replace("caves@1", "default@2"))
        assert other.headers["etag"] != etag


def test_http_region_document(server: AppThread) -> None:
    url = f"{server.url}{world_url(7)}/lod/1/columns/regions/-1/0.json"
    response = httpx.get(url)
    assert response.status_code == 200, response.text
    head = httpx.head(url)
    assert head.status_code == 200
    assert head.content == b""
    assert head.headers["etag"] == response.headers["etag"]
    document = response.json()
    assert (document["cx_min"], document["cz_min"], document["columns"]) == (-16, 0, 16)
    region = column_region(World(7, "default@2"), 1, -1, 0)
    for name in ("surface_min", "surface_max", "any_min", "any_max"):
        assert document[name] == getattr(region, name).tolist()


def test_http_304_before_any_work(server: AppThread) -> None:
    # A revalidation with the right ETag is answered without computing: the ETag of a column
    # never requested before (taken from the library) gets a 304, and the column is still
    # not in the store afterwards (the next GET computes it).
    prepared = prepare_columns(ColumnRequest(11, 5, 3, -4, "column", "json", "islands"))
    url = f"{server.url}{world_url(11, 'islands@1')}/lod/5/columns/3/-4.json"
    with httpx.Client(headers={"Accept-Encoding": "identity"}) as client:
        revalidated = client.get(url, headers={"If-None-Match": prepared.etag})
        assert revalidated.status_code == 304
        assert revalidated.headers["etag"] == prepared.etag
        fetched = client.get(url)
    assert fetched.headers["x-cache"] == "miss"
    assert fetched.headers["etag"] == prepared.etag


@pytest.mark.parametrize(
    ("path", "status", "parameter"),
    [
        (f"{world_url(42)}/lod/7/columns/0/0.json", 422, "lod"),
        (f"{world_url(42)}/lod/-1/columns/0/0.json", 422, "lod"),
        (f"{world_url(42)}/lod/01/columns/0/0.json", 422, "lod"),
        (f"{world_url(42)}/lod/0/columns/1048576/0.json", 422, "cx"),
        (f"{world_url(42)}/lod/4/columns/0/-65537.json", 422, "cz"),
        (f"{world_url(42)}/lod/4/columns/0/1.5.json", 422, "cz"),
        (f"{world_url(42)}/lod/6/columns/regions/1024/0.json", 422, "rx"),
        (f"{world_url(42)}/lod/0/columns/regions/0/-65537.json", 422, "rz"),
        (f"{world_url(42)}/lod/9/columns/regions/0/0.json", 422, "lod"),
        (f"{world_url(42, 'nope')}/lod/0/columns/0/0.json", 404, "preset"),
    ],
)
def test_http_problems(server: AppThread, path: str, status: int, parameter: str) -> None:
    response = httpx.get(server.url + path)
    assert response.status_code == status, response.text
    assert response.headers["content-type"] == "application/problem+json"
    assert response.json().get("parameter") == parameter


BATCH_COLUMNS = [[0, 0, 0], [3, -1, 2], [5, 2, -3], [1, -7, 4], [0, 0, 0]]


def test_http_column_batch_is_each_columns_get(server: AppThread) -> None:
    url = f"{server.url}{world_url(42, 'caves@1')}/columns"
    with httpx.Client(headers={"Accept-Encoding": "br"}) as client:
        asked = [{"lod": lod, "cx": cx, "cz": cz} for lod, cx, cz in BATCH_COLUMNS]
        answer = client.post(url, json={"columns": asked})
        assert answer.status_code == 200, answer.text
        assert answer.headers["content-type"] == "application/json"
        assert answer.headers["content-encoding"] == "br"
        assert answer.headers["cache-control"] == "no-store"
        documents = answer.json()["columns"]
        assert len(documents) == len(BATCH_COLUMNS)
        for (lod, cx, cz), document in zip(BATCH_COLUMNS, documents, strict=True):
            single = client.get(
                f"{server.url}{world_url(42, 'caves@1')}/lod/{lod}/columns/{cx}/{cz}.json",
                headers={"Accept-Encoding": "identity"},
            )
            assert single.headers["x-cache"] == "memory"  # the batch stored it
            assert document == single.json()
            index = column_index(World(42, "caves"), lod, cx, cz)
            assert (document["lod"], document["cx"], document["cz"]) == (lod, cx, cz)
            assert document["surface"] == {"cy_min": index.surface[0], "cy_max": index.surface[1]}


def _columns(*columns: tuple[object, object, object]) -> list[dict[str, object]]:
    return [{"lod": lod, "cx": cx, "cz": cz} for lod, cx, cz in columns]


@pytest.mark.parametrize(
    ("body", "status", "parameter"),
    [
        ({"columns": _columns((0, 0, 0), (6, 16384, 0))}, 422, "columns[1].cx"),
        ({"columns": _columns((3, 0, -131073))}, 422, "columns[0].cz"),
        ({"columns": _columns((7, 0, 0))}, 422, "columns.0.lod"),
        ({"columns": _columns((0, 0, 0)), "preset": "nope"}, 404, "preset"),
        ({"columns": _columns((0, 0, 0)), "world": "w-unknown"}, 404, None),
        ({"columns": _columns((0, 0, 0)), "world": "w-unknown", "preset": "default"}, 422, "world"),
    ],
)
def test_http_column_batch_problems(
    server: AppThread, body: dict[str, object], status: int, parameter: str | None
) -> None:
    response = httpx.post(f"{server.url}/v1/worlds/42/columns", json=body)
    assert response.status_code == status, response.text
    assert response.headers["content-type"] == "application/problem+json"
    if parameter is not None:
        assert response.json().get("parameter") == parameter


@pytest.mark.parametrize(
    "body",
    [
        {"columns": []},
        {"columns": [[0, 0, 0]]},
        {"columns": [{"lod": 0, "cx": 0}]},
        {"columns": _columns((0, 0, 0.5))},
        {"columns": _columns((0, 0, "1"))},
        {"columns": _columns((True, 0, 0))},
        {"columns": _columns((0, 0, 0)) * 1025},
        {"columns": _columns((0, 0, 0)), "extra": 1},
        {"columns": [{"lod": 0, "cx": 0, "cz": 0, "cy": 0}]},
    ],
)
def test_http_column_batch_malformed(server: AppThread, body: dict[str, object]) -> None:
    response = httpx.post(f"{server.url}/v1/worlds/42/columns", json=body)
    assert response.status_code == 422, response.text
    assert response.headers["content-type"] == "application/problem+json"


def test_a_column_index_leaves_its_fields_to_the_chunks() -> None:
    # The index of a chunk column at level >= 1 computes its lattice columns in the world's
    # column cache; the column's chunks then compute none of them, and their bytes are those
    # of a cold chunk.
    world_module.clear_lod_caches()
    world = World(5, "default")
    index = column_index(world, 3, 2, -1)
    grid = world._column_grid((2 * 256, 0, -1 * 256), 8)
    filled = int(grid.done.sum())
    assert filled >= 65 * 65  # the index's columns, every 4 blocks over the chunk column
    chunk = world.chunk(2, index.surface[1], -1, lod=3)
    faces = chunk.face_density
    assert int(grid.done.sum()) - filled < 3 * 69 + 3 * 66  # the body's halo columns only
    world_module.clear_lod_caches()
    cold = World(5, "default").chunk(2, index.surface[1], -1, lod=3)
    assert chunk.digest() == cold.digest()
    cold_faces = cold.face_density
    assert faces is not None
    assert cold_faces is not None
    assert np.array_equal(faces, cold_faces)


# --- the service ----------------------------------------------------------------------------


@pytest.mark.anyio
async def test_concurrent_identical_requests_compute_once() -> None:
    service = ChunkService(TieredStore(memory=MemoryStore()), workers=1)
    prepared = prepare_columns(ColumnRequest(3, 2, -1, 0, "region", "json", "caves"))
    results = await asyncio.gather(*(fetch_columns(service, prepared) for _ in range(20)))
    assert len({id(result) for result in results}) == 1  # one computation's one result
    assert results[0].cache == "miss"
    again = await fetch_columns(service, prepared)
    await service.close()
    assert again.cache == "memory"
    assert again.data == results[0].data


@pytest.mark.anyio
async def test_regions_wait_their_turn_until_the_line_is_full() -> None:
    service = ChunkService(TieredStore(memory=MemoryStore()), workers=1, queue_limit=2)
    lane = service.background_lane
    lane.line_budget_ms = 2 * PRIOR_MS["region"]  # two regions may wait, before any is measured
    requests = [ColumnRequest(3, 3, i, 0, "region", "json") for i in range(6)]
    outcomes = await asyncio.gather(
        *(fetch_columns(service, prepare_columns(r)) for r in requests), return_exceptions=True
    )
    await service.close()
    rejected = [outcome for outcome in outcomes if isinstance(outcome, Overloaded)]
    assert len(rejected) == 2  # two admitted, two waited in line, two found the line full
    assert all(outcome.retry_after > 0 for outcome in rejected)
    assert (lane.counters.admitted, lane.counters.waited) == (4, 2)
    assert service.overloaded == 2
