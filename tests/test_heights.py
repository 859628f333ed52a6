"""Height tiles: against the voxels of LOD-0 chunks, their byte layouts, and over HTTP."""

from __future__ import annotations

import io
import struct
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import pytest
from fastapi import FastAPI
from fresh_process import in_fresh_process, sha256
from PIL import Image
from urls import world_url

from app.main import create_app
from app.settings import Settings
from worldgen import World
from worldgen.errors import InvalidArgumentValue, UnknownFormat
from worldgen.formats.heights import (
    NPY_DTYPE,
    PNG_HEIGHT_OFFSET,
    decode_bin,
    encode_bin,
    encode_heights,
    encode_npy,
    encode_png,
)
from worldgen.terrain import materials
from worldgen.terrain.columns import HeightTile, height_tile
from worldgen.tools.servers import AppThread


def lod0_top(world: World, cx: int, cz: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N, N) [z, x] top solid voxel y, its material and the depth of the water surface above
    it (0 where the voxel under sea level is not water), from the voxels of the LOD-0 chunks
    of chunk column (cx, cz)."""
    n = world.chunk_size
    sea_top = world.config.sea_level - 1
    height = np.full((n, n), world.config.min_y - 1, dtype=np.int64)
    material = np.zeros((n, n), dtype=np.uint8)
    sea = np.zeros((n, n), dtype=bool)
    for cy in range(world.config.min_y // n, world.config.max_y // n):
        chunk = world.chunk(cx, cy, cz)
        solid = chunk.density[:-1, :-1, :-1] > 0
        for j in range(n):
            height = np.where(solid[j], cy * n + j, height)
            material = np.where(solid[j], chunk.materials[j], material)
            if cy * n + j == sea_top:
                sea = chunk.materials[j] == materials.WATER
    return height, material, np.where(sea, sea_top - height, 0)


@pytest.mark.parametrize(
    ("preset", "seed", "lod", "cx", "cz"),
    [
        ("default", 42, 0, 0, 0),  # coast
        ("default", 42, 0, -20, 11),  # sea floor under water
        ("caves", 3, 0, -4, 9),
        ("islands", 7, 2, -1, 1),  # LOD 2: every 4th column of 4 x 4 LOD-0 columns
        ("default", 42, 3, -1, 0),
    ],
)
def test_tile_equals_the_lod0_voxels(preset: str, seed: int, lod: int, cx: int, cz: int) -> None:
    # The tile's first LOD-0 chunk column (the one holding column [0][0]) checked voxel by voxel.
    world = World(seed, preset)
    tile = height_tile(world, lod, cx, cz)
    n = world.chunk_size
    s = 1 << lod
    assert tile.origin == (cx * n * s, cz * n * s)
    height, material, water = lod0_top(world, cx * s, cz * s)
    per = n // s  # tile columns inside one LOD-0 chunk column
    np.testing.assert_array_equal(tile.height[:per, :per], height[::s, ::s])
    np.testing.assert_array_equal(tile.material[:per, :per], material[::s, ::s])
    np.testing.assert_array_equal(tile.water_depth[:per, :per], water[::s, ::s])
    assert tile.height.dtype == np.int32
    assert tile.water_depth.dtype == np.uint16


def test_sea_floor_tile_has_water() -> None:
    tile = height_tile(World(42, "default"), 0, -20, 11)
    assert (tile.water_depth > 0).all()
    np.testing.assert_array_equal(tile.water_depth, -1 - tile.height)  # sea level 0


def small_tile() -> HeightTile:
    return HeightTile(
        lod=2,
        cx=-1,
        cz=3,
        spacing=4,
        origin=(-128 * 1, 384),
        height=np.array([[5, -3], [70000, -1]], dtype=np.int32),
        material=np.array([[1, 2], [3, 9]], dtype=np.uint8),
        water_depth=np.array([[0, 2], [0, 65535]], dtype=np.uint16),
    )


def test_bin_layout_worked_example() -> None:
    data = encode_bin(small_tile())
    assert data[:16] == bytes.fromhex("57474854 01 02 0200 80ffffff 80010000".replace(" ", ""))
    assert len(data) == 16 + 7 * 4
    assert struct.unpack_from("<4i", data, 16) == (5, -3, 70000, -1)
    assert struct.unpack_from("<4H", data, 32) == (0, 2, 0, 65535)
    assert data[40:] == bytes([1, 2, 3, 9])


def test_bin_round_trips_a_real_tile() -> None:
    tile = height_tile(World(5, "default"), 1, -3, 2)
    back = decode_bin(encode_bin(tile))
    assert (back.lod, back.cx, back.cz, back.origin) == (1, -3, 2, (-192, 128))
    np.testing.assert_array_equal(back.height, tile.height)
    np.testing.assert_array_equal(back.material, tile.material)
    np.testing.assert_array_equal(back.water_depth, tile.water_depth)


@pytest.mark.parametrize(
    "data", [b"", b"WGHT", b"XGHT" + bytes(12 + 7 * 4), encode_bin(small_tile())[:-1]]
)
def test_bin_decoder_rejects_what_is_no_tile(data: bytes) -> None:
    with pytest.raises(InvalidArgumentValue):
        decode_bin(data)


def test_npy_is_a_structured_array() -> None:
    tile = small_tile()
    records = np.load(io.BytesIO(encode_npy(tile)), allow_pickle=False)
    assert records.dtype == NPY_DTYPE
    assert records.dtype.itemsize == 7
    np.testing.assert_array_equal(records["height"], tile.height)
    np.testing.assert_array_equal(records["water_depth"], tile.water_depth)
    np.testing.assert_array_equal(records["material"], tile.material)


def test_png_is_16_bit_height_plus_offset() -> None:
    tile = height_tile(World(42, "default"), 0, 0, 0)
    image = Image.open(io.BytesIO(encode_png(tile)))
    assert image.size == (32, 32)
    assert image.mode.startswith("I")  # 16-bit grayscale, read as I;16 or I
    np.testing.assert_array_equal(
        np.asarray(image, dtype=np.int64) - PNG_HEIGHT_OFFSET, tile.height
    )


def test_bytes_are_the_same_in_a_fresh_process() -> None:
    formats = ["bin", "npy", "png"]
    tile = height_tile(World(9, "islands"), 2, 1, -1)
    child = in_fresh_process(
        "import sys\n"
        "from worldgen import World\n"
        "from worldgen.formats.heights import encode_heights\n"
        "from worldgen.terrain.columns import height_tile\n"
        'tile = height_tile(World(9, "islands"), 2, 1, -1)\n'
        "print(*(sha256(encode_heights(tile, fmt)) for fmt in sys.argv[1:]))\n",
        *formats,
    )
    assert child.split() == [sha256(encode_heights(tile, fmt)) for fmt in formats]


def test_unknown_format() -> None:
    with pytest.raises(UnknownFormat):
        encode_heights(small_tile(), "tiff")


# --- HTTP ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[AppThread]:
    yield from column_server(tmp_path_factory.mktemp("heights-cache"))


def column_server(cache_dir: Path) -> Iterator[AppThread]:
    """The service with the column routes, in a thread of the test (no warm-up)."""

    def make_app(port: int) -> FastAPI:
        return create_app(Settings(cache_dir=cache_dir, port=port, warmup=False))

    with AppThread(make_app) as running:
        yield running


def test_http_tile_etag_304_and_formats(server: AppThread) -> None:
    url = f"{server.url}{world_url(42)}/lod/2/heights/-1/0.bin"
    with httpx.Client() as client:
        first = client.get(url)
        assert first.status_code == 200, first.text
        assert first.headers["content-type"] == "application/octet-stream"
        assert first.headers["cache-control"] == "public, max-age=31536000, immutable"
        assert first.headers["x-cache"] == "miss"
        assert first.content == encode_bin(height_tile(World(42, "default"), 2, -1, 0))
        etag = first.headers["etag"]
        again = client.get(url, headers={"If-None-Match": etag})
        assert again.status_code == 304
        assert again.headers["etag"] == etag
        assert client.get(url).headers["x-cache"] == "memory"
        head = client.head(url)
        assert head.status_code == 200
        assert head.content == b""
        assert head.headers["content-length"] == first.headers["content-length"]
        npy = client.get(url.replace(".bin", ".npy"))
        assert npy.headers["content-type"] == "application/x-npy"
        png = client.get(url.replace(".bin", ".png").replace("default@2", "islands@1"))
        assert png.headers["content-type"] == "image/png"
        assert png.content == encode_png(height_tile(World(42, "islands"), 2, -1, 0))
        assert len({etag, npy.headers["etag"], png.headers["etag"]}) == 3


@pytest.mark.parametrize(
    ("path", "status", "parameter"),
    [
        (f"{world_url(42)}/lod/7/heights/0/0.bin", 422, "lod"),
        (f"{world_url(42)}/lod/12/heights/0/0.bin", 422, "lod"),
        (f"{world_url(42)}/lod/x/heights/0/0.bin", 422, "lod"),
        (f"{world_url(42)}/lod/6/heights/16384/0.bin", 422, "cx"),
        (f"{world_url(42)}/lod/0/heights/0/-1048577.bin", 422, "cz"),
        (f"{world_url(42)}/lod/1/heights/0/0.tiff", 404, "format"),
        (f"{world_url(42, 'nope')}/lod/1/heights/0/0.bin", 404, "preset"),
    ],
)
def test_http_tile_problems(server: AppThread, path: str, status: int, parameter: str) -> None:
    response = httpx.get(server.url + path)
    assert response.status_code == status, response.text
    assert response.headers["content-type"] == "application/problem+json"
    assert response.json().get("parameter") == parameter


def test_http_tile_redirects_non_canonical_integers(server: AppThread) -> None:
    response = httpx.get(f"{server.url}/v1/worlds/42/lod/1/heights/+3/05.png?preset=caves")
    assert response.status_code == 308
    assert response.headers["location"] == f"{world_url(42, 'caves@1')}/lod/1/heights/3/5.png"


def test_http_tiles_are_compressed_as_accepted(server: AppThread) -> None:
    url = f"{server.url}{world_url(42)}/lod/0/heights/3/-3"
    tile = height_tile(World(42, "default"), 0, 3, -3)
    with httpx.Client() as client:
        plain = client.get(url + ".bin", headers={"Accept-Encoding": "identity"})
        gzipped = client.get(url + ".bin", headers={"Accept-Encoding": "gzip"})
        png = client.get(url + ".png", headers={"Accept-Encoding": "gzip"})
    assert "content-encoding" not in plain.headers
    assert gzipped.headers["content-encoding"] == "gzip"
    assert gzipped.headers["vary"] == "Accept-Encoding"
    assert int(gzipped.headers["content-length"]) < len(plain.content)
    assert gzipped.content == plain.content == encode_bin(tile)  # httpx decodes the gzip
    assert gzipped.headers["etag"] != plain.headers["etag"]
    assert "content-encoding" not in png.headers  # its pixels are deflated already
