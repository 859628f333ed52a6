"""Block GLBs over HTTP (``?mesh=blocks``): the library's bytes, canonical URLs, clear 422s,
the batch stream and the CLI."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from urls import world_url

from app.main import create_app
from app.settings import Settings
from worldgen import World
from worldgen.formats.batchstream import read_frames
from worldgen.formats.block_glb import chunk_block_mesh
from worldgen.formats.chunk import FORMATS, encode_chunk

CHUNK = f"{world_url()}/chunks/3/0/-7"
LOD_CHUNK = f"{world_url()}/lod/2/chunks/0/0/0"


@pytest.fixture
def client(tmp_path: Path) -> Iterator[TestClient]:
    settings = Settings(cache_dir=tmp_path / "cache", warmup=False)
    with TestClient(create_app(settings)) as client:
        yield client


def library_glb(coords: tuple[int, int, int], lod: int = 0, **options: object) -> bytes:
    world = World(42, preset="default@2")
    chunk = world.chunk(*coords, lod=lod)
    return encode_chunk(world, chunk, FORMATS["glb"], mesh="blocks", **options).data  # type: ignore[arg-type]


def test_a_block_glb_is_the_librarys_bytes_and_cached(client: TestClient) -> None:
    first = client.get(f"{CHUNK}.glb?mesh=blocks")
    assert first.status_code == 200, first.text
    assert first.headers["content-type"] == "model/gltf-binary"
    assert first.headers["cache-control"] == "public, max-age=31536000, immutable"
    assert first.content == library_glb((3, 0, -7))
    again = client.get(f"{CHUNK}.glb?mesh=blocks")
    assert (again.headers["x-cache"], again.headers["etag"]) == ("memory", first.headers["etag"])
    smooth = client.get(f"{CHUNK}.glb")
    assert smooth.headers["etag"] != first.headers["etag"]
    assert smooth.content != first.content


def test_block_glbs_compress_and_come_at_every_level(client: TestClient) -> None:
    meshopt = client.get(f"{CHUNK}.glb?compression=meshopt&mesh=blocks")
    assert meshopt.status_code == 200, meshopt.text
    assert meshopt.content == library_glb((3, 0, -7), quantize=True, compression="meshopt")
    far = client.get(f"{LOD_CHUNK}.glb?mesh=blocks")
    assert far.status_code == 200, far.text
    assert far.content == library_glb((0, 0, 0), lod=2)


@pytest.mark.parametrize(
    ("query", "canonical"),
    [
        ("mesh=blocks&compression=meshopt", "?compression=meshopt&mesh=blocks"),
        ("quantize=true&mesh=blocks", "?mesh=blocks&quantize=true"),
    ],
)
def test_other_spellings_redirect_to_the_canonical_url(
    client: TestClient, query: str, canonical: str
) -> None:
    response = client.get(f"{CHUNK}.glb?{query}", follow_redirects=False)
    assert response.status_code == 308
    assert response.headers["location"] == f"{CHUNK}.glb{canonical}"


@pytest.mark.parametrize(
    ("url", "parameter"),
    [
        (f"{CHUNK}.glb?mesh=cubes", "mesh"),
        (f"{CHUNK}.glb?mesh=smooth", "mesh"),  # a default is left out, as every option's
        (f"{CHUNK}.voxels?mesh=blocks", "mesh"),
        (f"{CHUNK}.glb?instancing=gpu&mesh=blocks", "instancing"),
        (f"{LOD_CHUNK}.glb?faces=-x&mesh=blocks", "faces"),
    ],
)
def test_options_that_do_not_apply_are_422_naming_them(
    client: TestClient, url: str, parameter: str
) -> None:
    response = client.get(url)
    assert response.status_code == 422, response.text
    assert response.headers["content-type"] == "application/problem+json"
    assert parameter in response.text


def test_the_batch_stream_carries_block_glbs(client: TestClient) -> None:
    response = client.post(
        f"{world_url()}/batch",
        json={"chunks": [[3, 0, -7]], "format": "glb", "mesh": "blocks"},
    )
    assert response.status_code == 200, response.text
    frames = [frame for frame in read_frames([response.content]) if not frame.is_end]
    assert [frame.header["status"] for frame in frames] == [200]
    assert frames[0].payload == library_glb((3, 0, -7))


def test_the_cli_writes_block_glbs_and_meshes(tmp_path: Path) -> None:
    output = tmp_path / "chunk.glb"
    command = [sys.executable, "-m", "worldgen.tools.cli", "chunk", "42", "3", "0", "-7"]
    subprocess.run(
        [*command, "--format", "glb", "--mesh", "blocks", "--preset", "default@2", "-o", output],
        check=True,
        timeout=300,
    )
    assert output.read_bytes() == library_glb((3, 0, -7))
    obj = tmp_path / "chunk.obj"
    subprocess.run(
        [*command, "--format", "obj", "--mesh", "blocks", "--preset", "default@2", "-o", obj],
        check=True,
        timeout=300,
    )
    faces = [line for line in obj.read_text().splitlines() if line.startswith("f ")]
    blocks = chunk_block_mesh(World(42, preset="default@2").chunk(3, 0, -7))
    assert len(faces) == blocks.mesh.triangle_count  # one OBJ face a block-mesh triangle
