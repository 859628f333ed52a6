"""Block GLBs over HTTP (``?mesh=blocks``): the library's bytes, canonical URLs, clear 422s,
the batch stream and the CLI."""

from __future__ import annotations

import json
import struct
import subprocess
import sys
import urllib.parse
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from gltf_validator import validate
from urls import world_url

from app.main import create_app
from app.settings import Settings
from app.urls import GENERATOR
from worldgen import World
from worldgen.formats import block_textures
from worldgen.formats.batchstream import read_frames
from worldgen.formats.block_glb import chunk_block_mesh, material_textures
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
        ("mesh=blocks&faces=none", "?mesh=blocks"),  # no skirts: a block GLB's default
        ("mesh=blocks&faces=%2Bx", "?faces=%2Bx&mesh=blocks"),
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
        (f"{CHUNK}.glb?faces=-x", "faces"),  # a smooth LOD-0 chunk has no transitions
        (f"{CHUNK}.voxels?faces=-x", "faces"),
        (f"{LOD_CHUNK}.glb?faces=x&mesh=blocks", "faces"),
    ],
)
def test_options_that_do_not_apply_are_422_naming_them(
    client: TestClient, url: str, parameter: str
) -> None:
    response = client.get(url)
    assert response.status_code == 422, response.text
    assert response.headers["content-type"] == "application/problem+json"
    assert parameter in response.text


@pytest.mark.parametrize(
    ("base", "coords", "lod"), [(CHUNK, (3, 0, -7), 0), (LOD_CHUNK, (0, 0, 0), 2)]
)
def test_skirted_block_glbs_are_the_librarys_bytes(
    client: TestClient, base: str, coords: tuple[int, int, int], lod: int
) -> None:
    plain = client.get(f"{base}.glb?mesh=blocks")
    skirted = client.get(f"{base}.glb?faces=-x%2C%2Bz&mesh=blocks")
    assert skirted.status_code == 200, skirted.text
    assert skirted.content == library_glb(coords, lod=lod, faces=("-x", "+z"))
    assert skirted.content != plain.content
    assert skirted.headers["etag"] != plain.headers["etag"]
    everywhere = client.get(f"{base}.glb?faces=-x%2C%2Bx%2C-y%2C%2By%2C-z%2C%2Bz&mesh=blocks")
    assert everywhere.status_code == 200, everywhere.text  # all six: not the default here
    assert everywhere.headers["etag"] not in (plain.headers["etag"], skirted.headers["etag"])


def test_the_batch_stream_carries_block_glbs(client: TestClient) -> None:
    response = client.post(
        f"{world_url()}/batch",
        json={"chunks": [[3, 0, -7]], "format": "glb", "mesh": "blocks"},
    )
    assert response.status_code == 200, response.text
    frames = [frame for frame in read_frames([response.content]) if not frame.is_end]
    assert [frame.header["status"] for frame in frames] == [200]
    assert frames[0].payload == library_glb((3, 0, -7))


PINNED = ("--preset", "default@2")


def test_the_cli_writes_block_glbs_and_meshes(tmp_path: Path) -> None:
    output = tmp_path / "chunk.glb"
    command = [sys.executable, "-m", "worldgen.tools.cli", "chunk", "42", "3", "0", "-7"]
    subprocess.run(
        [*command, "--format", "glb", "--mesh", "blocks", "--preset", "default@2", "-o", output],
        check=True,
        timeout=300,
    )
    assert output.read_bytes() == library_glb((3, 0, -7))
    embedded = tmp_path / "embedded.glb"
    embedding = ["--format", "glb", "--mesh", "blocks", "--textures", "embedded", *PINNED]
    subprocess.run(
        [*command, *embedding, "-o", embedded],
        check=True,
        timeout=300,
    )
    assert embedded.read_bytes() == library_glb((3, 0, -7), textures="embedded")
    obj = tmp_path / "chunk.obj"
    subprocess.run(
        [*command, "--format", "obj", "--mesh", "blocks", "--preset", "default@2", "-o", obj],
        check=True,
        timeout=300,
    )
    faces = [line for line in obj.read_text().splitlines() if line.startswith("f ")]
    blocks = chunk_block_mesh(World(42, preset="default@2").chunk(3, 0, -7))
    assert len(faces) == blocks.mesh.triangle_count  # one OBJ face a block-mesh triangle


def glb_document(glb: bytes) -> dict[str, Any]:
    (length,) = struct.unpack_from("<I", glb, 12)
    document: dict[str, Any] = json.loads(glb[20 : 20 + length])
    return document


@pytest.mark.parametrize(
    ("path", "query"),
    [
        ("/chunks/3/0/-7", "mesh=blocks"),
        ("/chunks/3/0/-7", "compression=meshopt&mesh=blocks"),
        ("/lod/2/chunks/0/0/0", "mesh=blocks"),
    ],
)
def test_referenced_textures_resolve_to_the_texture_route(
    client: TestClient, tmp_path: Path, path: str, query: str
) -> None:
    # The GLB and every image it references, fetched as a client resolves the URIs against
    # the chunk's URL, laid out as the URLs are: the validator reads them from there.
    url = f"{world_url()}{path}.glb?{query}"
    glb = client.get(url)
    assert glb.status_code == 200, glb.text
    local = tmp_path / url.split("?")[0].lstrip("/")
    local.parent.mkdir(parents=True)
    local.write_bytes(glb.content)
    images = glb_document(glb.content)["images"]
    assert len(images) >= 2
    for image in images:
        target = urllib.parse.urljoin(f"http://testserver{url}", image["uri"])
        assert urllib.parse.urlsplit(target).path.startswith(f"/v1/g/{GENERATOR}/textures/")
        answer = client.get(target)
        assert (answer.status_code, answer.headers["content-type"]) == (200, "image/png")
        file = tmp_path / urllib.parse.urlsplit(target).path.lstrip("/")
        file.parent.mkdir(parents=True, exist_ok=True)
        file.write_bytes(answer.content)
    (report,) = validate([local], external=True)
    problems = [m for m in report["messages"] if m["severity"] in ("error", "warning")]
    assert (report["errors"], report["warnings"], problems) == (0, 0, [])
    read = [r for r in report["info"]["resources"] if r["pointer"].startswith("/images/")]
    assert len(read) == len(images)
    assert all((r["storage"], r["image"]["width"]) == ("external", 16) for r in read)


def test_embedded_textures_are_the_routes_bytes(client: TestClient) -> None:
    answer = client.get(f"{CHUNK}.glb?compression=meshopt&mesh=blocks&textures=embedded")
    assert answer.status_code == 200, answer.text
    assert answer.content == library_glb(
        (3, 0, -7), quantize=True, compression="meshopt", textures="embedded"
    )
    document = glb_document(answer.content)
    (json_length,) = struct.unpack_from("<I", answer.content, 12)
    binary = answer.content[20 + json_length + 8 :]
    names = {m["name"] for m in document["materials"]}
    for material in document["materials"]:
        texture = document["textures"][
            material["pbrMetallicRoughness"]["baseColorTexture"]["index"]
        ]
        view = document["bufferViews"][document["images"][texture["source"]]["bufferView"]]
        assert view["buffer"] == 0
        png = binary[view.get("byteOffset", 0) : view.get("byteOffset", 0) + view["byteLength"]]
        image = material_textures()[material["name"]]
        assert png == client.get(f"/v1/g/{GENERATOR}/textures/{image}.png").content
    assert "stone" in names


def test_a_texture_is_immutable_and_revalidates(client: TestClient) -> None:
    url = f"/v1/g/{GENERATOR}/textures/grass_side.png"
    first = client.get(url)
    assert first.status_code == 200, first.text
    assert first.headers["cache-control"] == "public, max-age=31536000, immutable"
    assert first.content == block_textures.texture_png("grass_side")
    again = client.get(url, headers={"If-None-Match": first.headers["etag"]})
    assert (again.status_code, again.content) == (304, b"")
    head = client.head(url)
    assert (head.status_code, head.content) == (200, b"")
    assert head.headers["content-length"] == str(len(first.content))
    assert (
        client.get(f"/v1/g/{GENERATOR}/textures/dirt.png").headers["etag"]
        != (first.headers["etag"])
    )
    info = client.get("/v1/info").json()
    assert info["textures"] == list(block_textures.texture_names())
    assert info["templates"]["texture"] == f"/v1/g/{GENERATOR}/textures/{{name}}.png"


@pytest.mark.parametrize(
    ("url", "status", "problem"),
    [
        (f"/v1/g/{GENERATOR}/textures/grass.png", 404, "unknown-texture"),
        (f"/v1/g/{GENERATOR}/textures/stone.png?size=32", 422, "invalid-argument-value"),
        (f"/v1/g/{GENERATOR + 1}/textures/stone.png", 404, "unknown-generator"),
        (f"{CHUNK}.glb?textures=embedded", 422, "invalid-argument-value"),
        (f"{CHUNK}.glb?mesh=blocks&textures=referenced", 422, "invalid-parameter"),
        (f"{CHUNK}.glb?mesh=blocks&textures=png", 422, "invalid-parameter"),
        (f"{CHUNK}.voxels?textures=embedded", 422, "invalid-argument-value"),
    ],
)
def test_bad_texture_requests_are_problems(
    client: TestClient, url: str, status: int, problem: str
) -> None:
    answer = client.get(url, follow_redirects=False)
    assert answer.status_code == status, answer.text
    assert answer.headers["content-type"] == "application/problem+json"
    assert answer.json()["type"].endswith(problem)


def test_embedded_is_spelt_after_the_other_options(client: TestClient) -> None:
    answer = client.get(f"{CHUNK}.glb?textures=embedded&mesh=blocks", follow_redirects=False)
    assert answer.status_code == 308
    assert answer.headers["location"] == f"{CHUNK}.glb?mesh=blocks&textures=embedded"
