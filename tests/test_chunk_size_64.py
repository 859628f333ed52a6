"""Worlds of chunk size 64 over HTTP: quantized and meshopt GLBs, LOD ``.json`` and batch frames
at every level (a LOD chunk counts 2 * N / step half steps along an axis, which must fit uint16:
``gltf.position_step``). The bytes of chunk size 32 are pinned by the goldens
(``tests/test_determinism.py``)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import trimesh
from fastapi.testclient import TestClient
from urls import world_url

from app.main import create_app
from app.settings import Settings
from worldgen import World
from worldgen.formats import gltf
from worldgen.formats.batchstream import read_frames
from worldgen.terrain import presets
from worldgen.terrain.config import WorldConfig
from worldgen.terrain.lod import MAX_LOD

SEED = 42
OPTIONS = {"quantized": "quantize=true", "meshopt": "compression=meshopt"}


def config_64() -> dict[str, Any]:
    """``default@2`` with chunks of 64 blocks on coarse 8 x 8 x 8 cells and without caves:
    within the cost limits (a chunk of 64^3 voxels has eight times the voxels of one of
    32^3, so it must save elsewhere)."""
    data = presets.get("default@2").to_json()
    caves = {**data["caves"], "enabled": False}
    return {
        **data,
        "name": "big-chunks",
        "chunk_size": 64,
        "cell_width": 8,
        "cell_height": 8,
        "caves": caves,
    }


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[TestClient, str]]:
    settings = Settings(cache_dir=tmp_path_factory.mktemp("cache64"), warmup=False)
    with TestClient(create_app(settings)) as client:
        created = client.post("/v1/worlds", json=config_64())
        assert created.status_code == 201, created.text
        yield client, created.json()["id"]


def surface_chunk(lod: int) -> tuple[int, int, int]:
    """A chunk of level ``lod`` near the origin holding solid and air samples."""
    world = World.from_config(WorldConfig.from_json(config_64()), SEED)
    span = 64 << lod
    for cy in range(world.config.max_y // span - 1, world.config.min_y // span - 1, -1):
        density = world.chunk(0, cy, 0, lod=lod).density
        if (density > 0).any() and (density <= 0).any():
            return 0, cy, 0
    raise AssertionError(f"no surface chunk at level {lod}")


def test_the_position_step_fits_every_chunk_size() -> None:
    assert gltf.position_step(16) == gltf.position_step(32) == gltf.POSITION_STEP
    assert gltf.position_step(64) == 2 * gltf.POSITION_STEP
    for n in (16, 32, 64):
        assert 2 * n / gltf.position_step(n) <= np.iinfo(np.uint16).max


@pytest.mark.parametrize("lod", range(MAX_LOD + 1))
@pytest.mark.parametrize("variant", OPTIONS)
def test_lod_glbs_of_chunk_size_64(served: tuple[TestClient, str], lod: int, variant: str) -> None:
    client, world_id = served
    cx, cy, cz = surface_chunk(lod)
    answer = client.get(
        f"{world_url(SEED, world_id)}/lod/{lod}/chunks/{cx}/{cy}/{cz}.glb?{OPTIONS[variant]}"
    )
    assert answer.status_code == 200, answer.text
    assert answer.content[:4] == b"glTF"
    if variant == "quantized":  # trimesh reads KHR_mesh_quantization, not meshopt
        scene = trimesh.load(trimesh.util.wrap_as_stream(answer.content), file_type="glb")
        low, high = scene.bounds
        origin = np.array([cx, cy, cz]) * (64 << lod)
        assert (low >= origin - 1e-6).all()
        assert (high <= origin + (64 << lod) + 1e-6).all()


@pytest.mark.parametrize("lod", range(MAX_LOD + 1))
def test_lod_json_of_chunk_size_64(served: tuple[TestClient, str], lod: int) -> None:
    client, world_id = served
    cx, cy, cz = surface_chunk(lod)
    answer = client.get(f"{world_url(SEED, world_id)}/lod/{lod}/chunks/{cx}/{cy}/{cz}.json")
    assert answer.status_code == 200, answer.text
    sizes = answer.json()["bytes"]
    assert sizes["glb_quantized"] > 0
    assert sizes["glb_meshopt"] > 0


def test_chunk_json_of_chunk_size_64(served: tuple[TestClient, str]) -> None:
    client, world_id = served
    cx, cy, cz = surface_chunk(0)
    answer = client.get(f"{world_url(SEED, world_id)}/chunks/{cx}/{cy}/{cz}.json")
    assert answer.status_code == 200, answer.text


@pytest.mark.parametrize("compression", ["none", "meshopt"])
def test_batch_frames_of_chunk_size_64(served: tuple[TestClient, str], compression: str) -> None:
    client, world_id = served
    for lod in range(MAX_LOD + 1):
        body = {
            "format": "glb",
            "lod": lod,
            "quantize": True,
            "compression": compression,
            "chunks": [list(surface_chunk(lod))],
        }
        response = client.post(f"{world_url(SEED, world_id)}/batch", json=body)
        assert response.status_code == 200
        frame, end = read_frames(iter([response.content]))
        assert frame.header["status"] == 200, (lod, frame.header)
        assert frame.payload[:4] == b"glTF"
        assert end.header["errors"] == 0
