"""Top-down maps: the surface kernel against generated chunks, the picture, the limits."""

from __future__ import annotations

import io

import numpy as np
import pytest
from fresh_process import in_fresh_process, sha256
from PIL import Image

from worldgen import World
from worldgen.errors import InvalidArgumentType, InvalidArgumentValue
from worldgen.terrain import materials
from worldgen.terrain.topdown import (
    MAX_EXTENT,
    MAX_SCALE,
    MAX_SIZE,
    check_map_args,
    render_map,
    sample_blocks,
    top_surface,
)


def chunk_column_top(world: World, cx: int, cz: int) -> tuple[np.ndarray, np.ndarray]:
    """(32, 32) [z, x] top solid voxel y and its material, from the generated chunks."""
    n = world.chunk_size
    height = np.full((n, n), world.config.min_y - 1, dtype=np.int64)
    material = np.zeros((n, n), dtype=np.uint8)
    for cy in range(world.config.min_y // n, world.config.max_y // n):
        chunk = world.chunk(cx, cy, cz)
        solid = chunk.density[:-1, :-1, :-1] > 0
        for j in range(n):
            height = np.where(solid[j], cy * n + j, height)
            material = np.where(solid[j], chunk.materials[j], material)
    return height, material


@pytest.mark.parametrize(
    ("preset", "seed", "cx", "cz"),
    [
        ("default", 42, 0, 0),  # coast: sand, grass, shallow sea
        ("default", 42, -20, 11),  # sea floor under 30 blocks of water
        ("default", 42, 100, -3),  # hills with cliffs
        ("islands", 7, 2, -5),
        ("caves", 3, -4, 9),
        ("default@2", 42, 0, 0),  # biomes, rivers, ores: the same top voxels
        ("default@2", 42, -63, 40),  # a river channel
        ("default@2", 42, 100, -3),
        ("default@2", 7, 2, -5),
    ],
)
def test_surface_matches_the_chunks(preset: str, seed: int, cx: int, cz: int) -> None:
    world = World(seed, preset)
    n = world.chunk_size
    xs = cx * n + np.arange(n)
    zs = cz * n + np.arange(n)
    surface = top_surface(world, xs, zs)
    height, material = chunk_column_top(world, cx, cz)
    np.testing.assert_array_equal(surface.height, height)
    np.testing.assert_array_equal(surface.material, material)


def test_flat_preset_is_grass_at_zero() -> None:
    # The flat preset's documented surface: grass at y = 0 everywhere.
    surface = top_surface(World(1, "flat"), np.arange(-50, 50, 7), np.arange(-50, 50, 9))
    assert (surface.height == 0).all()
    assert (surface.material == materials.GRASS).all()
    assert (surface.water_depth == 0).all()


def test_water_depth_counts_the_water_voxels() -> None:
    world = World(42, "default")
    xs = -20 * 32 + np.arange(32)
    zs = 11 * 32 + np.arange(32)
    surface = top_surface(world, xs, zs)
    sea_level = world.config.sea_level
    assert (surface.height < sea_level - 1).all()  # this column lies under the sea
    np.testing.assert_array_equal(surface.water_depth, sea_level - 1 - surface.height)


def test_tiling_and_threads_do_not_change_the_result() -> None:
    world = World(5, "default")
    xs, zs = np.arange(-300, 300, 3), np.arange(-150, 150, 2)
    one = top_surface(world, xs, zs, threads=1)
    many = top_surface(world, xs, zs, threads=4)
    np.testing.assert_array_equal(one.height, many.height)
    np.testing.assert_array_equal(one.material, many.material)


def test_map_png_shows_land_and_water() -> None:
    world = World(42, "default")
    png = render_map(world, 0, 0, 256, 4)
    image = Image.open(io.BytesIO(png))
    assert image.format == "PNG"
    assert image.size == (256, 256)
    assert image.mode == "RGB"
    pixels = np.asarray(image).reshape(-1, 3).astype(np.int64)
    assert len(np.unique(pixels, axis=0)) > 50  # shaded, not flat colours
    surface = top_surface(world, sample_blocks(0, 256, 4, 4), sample_blocks(0, 256, 4, 4))
    water = surface.water_depth > 0
    assert 0.05 < water.mean() < 0.95
    blue = pixels[:, 2] > pixels[:, 0] + 40
    deep = surface.water_depth >= 8  # shallows show the sea floor through the water
    assert blue.reshape(256, 256)[deep].mean() > 0.95
    assert blue.reshape(256, 256)[~water].mean() < 0.1


def test_map_bytes_are_the_same_in_a_fresh_process() -> None:
    png = render_map(World(9, "islands"), 100, -40, 64, 2)
    child = in_fresh_process(
        "from worldgen import World\n"
        "from worldgen.terrain.topdown import render_map\n"
        'print(sha256(render_map(World(9, "islands"), 100, -40, 64, 2)))\n'
    )
    assert child == sha256(png)


def test_sample_blocks_centre_the_map() -> None:
    np.testing.assert_array_equal(sample_blocks(10, 4, 1, 4), [8, 9, 10, 11])
    # Coarse pixels snap to the middle of their lattice cell.
    np.testing.assert_array_equal(sample_blocks(0, 2, 8, 4), [-2, 6])


@pytest.mark.parametrize(
    ("args", "error", "parameter"),
    [
        ((0, 0, 0, 1), InvalidArgumentValue, "size"),
        ((0, 0, MAX_SIZE + 1, 1), InvalidArgumentValue, "size"),
        ((0, 0, 16, 0), InvalidArgumentValue, "scale"),
        ((0, 0, 16, MAX_SCALE + 1), InvalidArgumentValue, "scale"),
        ((0, 0, MAX_SIZE, MAX_EXTENT // MAX_SIZE + 1), InvalidArgumentValue, "scale"),
        ((2**25, 0, 16, 1), InvalidArgumentValue, "x"),
        ((0, -(2**25), 16, 1), InvalidArgumentValue, "z"),
        ((0.5, 0, 16, 1), InvalidArgumentType, "x"),
        ((0, 0, True, 1), InvalidArgumentType, "size"),
    ],
)
def test_map_limits(args: tuple[object, ...], error: type[Exception], parameter: str) -> None:
    with pytest.raises(error) as caught:
        check_map_args(*args)
    assert caught.value.parameter == parameter  # type: ignore[attr-defined]
