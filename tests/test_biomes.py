"""Biomes: the table, the lookup the chunks use, dithered borders, surfaces, not heights."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from worldgen import World
from worldgen.errors import InvalidArgumentValue
from worldgen.terrain import biomes, materials, presets, topdown

SEED = 42
STONE_LIKE = [materials.STONE, materials.DEEPSLATE, materials.COAL_ORE, materials.IRON_ORE]
STONE_LIKE += [materials.COPPER_ORE, materials.GOLD_ORE]


@pytest.fixture(scope="module")
def world() -> World:
    # Without trees: these tests compare surfaces with and without biomes, and trees take
    # their kind from the biome (tests/test_trees.py covers them).
    return World.from_config(dataclasses.replace(presets.get("default@2"), trees=None), SEED)


def _without_biomes() -> World:
    return World.from_config(
        dataclasses.replace(presets.get("default@2"), biomes=None, trees=None), SEED
    )


def _surface_rules_only() -> World:
    """default@2's density with the surface rules' materials (no biomes, no ores)."""
    config = dataclasses.replace(presets.get("default@2"), biomes=None, ores=None, trees=None)
    return World.from_config(config, SEED)


def test_table_ids_names_and_colours() -> None:
    assert [b.id for b in biomes.BIOMES] == list(range(len(biomes.BIOMES)))
    names = {b.name for b in biomes.BIOMES}
    assert len(names) == len(biomes.BIOMES) >= 10
    required = {"ocean", "deep_ocean", "beach", "plains", "forest", "desert", "savanna"}
    required |= {"taiga", "snowy_tundra", "swamp", "jungle", "stony_peaks", "river"}
    assert required <= names
    assert biomes.BIOMES[3].to_json() == {"id": 3, "name": "plains", "color": [140, 182, 84]}
    assert sorted(biomes.LOOKUP_ORDER) == list(range(len(biomes.BIOMES)))
    assert len({b.color for b in biomes.BIOMES}) == len(biomes.BIOMES)


def test_first_wave_worlds_have_no_biome() -> None:
    ids = biomes.biome_ids(World(SEED, "default@1"), np.arange(5), np.arange(3))
    assert ids.shape == (3, 5)
    assert ids.dtype == np.uint8
    assert (ids == biomes.NO_BIOME).all()


def test_a_large_area_holds_every_biome(world: World) -> None:
    # 8 km square, every 32 blocks.
    grid = np.arange(-4096, 4096, 32)
    ids = biomes.biome_ids(world, grid, grid)
    assert set(np.unique(ids)) == {b.id for b in biomes.BIOMES}


def test_order_and_repeats_do_not_matter(world: World) -> None:
    xs = np.arange(-40, 40, 3)
    zs = np.arange(100, 160, 7)
    ids = biomes.biome_ids(world, xs, zs)
    rng = np.random.default_rng(1)
    px, pz = rng.permutation(xs.size), rng.permutation(zs.size)
    shuffled = biomes.biome_ids(world, np.concatenate([xs[px], xs[:2]]), zs[pz])
    np.testing.assert_array_equal(shuffled[:, : xs.size], ids[pz][:, px])
    np.testing.assert_array_equal(shuffled[:, xs.size :], ids[pz][:, :2])


def test_bad_columns_are_rejected(world: World) -> None:
    with pytest.raises(InvalidArgumentValue):
        biomes.biome_ids(world, np.array([0.5]), np.array([0]))


@pytest.mark.parametrize(("coords", "lod"), [((0, 0, 0), 0), ((3, 0, -2), 0), ((-20, 0, 11), 0)])
def test_chunk_surfaces_are_the_biomes_of_their_columns(
    world: World, coords: tuple[int, int, int], lod: int
) -> None:
    # Same density without biomes or ores: the surface rules' materials, then the biome's.
    plain = _surface_rules_only()
    chunk, base = world.chunk(*coords, lod=lod), plain.chunk(*coords, lod=lod)
    np.testing.assert_array_equal(chunk.density, base.density)
    n, s = chunk.size, chunk.spacing
    ids = biomes.biome_ids(
        world, chunk.origin[0] + s * np.arange(n), chunk.origin[2] + s * np.arange(n)
    )
    _assert_surfaces(chunk.materials, biomes.SURFACE_MAP[ids[None, :, :], base.materials])


def test_lod_chunks_use_the_biomes_of_their_samples(world: World) -> None:
    plain = _surface_rules_only()
    for lod in (1, 3):
        chunk, base = world.chunk(2, 0, -1, lod=lod), plain.chunk(2, 0, -1, lod=lod)
        n, s = chunk.size, chunk.spacing
        ids = biomes.biome_ids(
            world, chunk.origin[0] + s * np.arange(n), chunk.origin[2] + s * np.arange(n)
        )
        _assert_surfaces(chunk.materials, biomes.SURFACE_MAP[ids[None, :, :], base.materials])


def test_biomes_do_not_change_the_density(world: World) -> None:
    no_biomes = _without_biomes()
    for coords in ((0, 0, 0), (5, 1, -3), (-1, -1, -1)):
        np.testing.assert_array_equal(
            world.chunk(*coords).density, no_biomes.chunk(*coords).density
        )


def _assert_surfaces(actual: np.ndarray, expected: np.ndarray) -> None:
    """``actual`` is ``expected`` but where ores or deepslate replaced stone."""
    stone = expected == materials.STONE
    np.testing.assert_array_equal(actual[~stone], expected[~stone])
    assert np.isin(actual[stone], STONE_LIKE).all()


def _isolated_columns(ids: np.ndarray) -> int:
    """Columns whose biome differs from both x neighbours'."""
    middle = ids[:, 1:-1]
    return int(((middle != ids[:, :-2]) & (middle != ids[:, 2:])).sum())


def test_borders_are_dithered() -> None:
    config = presets.get("default@2")
    assert config.biomes is not None
    sharp = World.from_config(
        dataclasses.replace(config, biomes=dataclasses.replace(config.biomes, dither=0.0)), SEED
    )
    dithered = World(SEED, "default@2")
    xs, zs = np.arange(-512, 512), np.arange(-512, 512, 8)
    sharp_ids, dithered_ids = biomes.biome_ids(sharp, xs, zs), biomes.biome_ids(dithered, xs, zs)
    # Interpolated parameters give smooth borders: hardly any lone column without dither.
    assert _isolated_columns(dithered_ids) > 20 * max(_isolated_columns(sharp_ids), 1)
    # The dither only moves columns near borders.
    assert (sharp_ids == dithered_ids).mean() > 0.9


def test_surface_map_keeps_what_biomes_do_not_touch() -> None:
    for material in (materials.AIR, materials.WATER, materials.BEDROCK, materials.GRAVEL):
        assert (biomes.SURFACE_MAP[:, material] == material).all()
    assert biomes.SURFACE_MAP[biomes.DESERT, materials.GRASS] == materials.SAND
    assert biomes.SURFACE_MAP[biomes.BADLANDS, materials.GRASS] == materials.RED_SAND
    assert biomes.SURFACE_MAP[biomes.PLAINS, materials.GRASS] == materials.GRASS


def test_colorize_uses_the_table() -> None:
    ids = np.array([[biomes.OCEAN, biomes.NO_BIOME]], dtype=np.uint8)
    np.testing.assert_array_equal(biomes.colorize(ids), [[[30, 60, 160], [0, 0, 0]]])


@pytest.mark.parametrize("seed", [42, -7])
def test_settled_cells_take_the_biome_the_lookup_gives(seed: int) -> None:
    world = World(seed, "default@2")
    grid = np.arange(-3000, 3000, 3, dtype=np.int64)
    for zs in (grid[:300], grid[1000:1300]):
        fast = biomes.biome_grid(world._packed, grid, zs)
        full = biomes.biome_grid(world._packed, grid, zs, shortcut=False)
        np.testing.assert_array_equal(fast, full)


def test_biome_map_png(world: World) -> None:
    import io

    from PIL import Image

    png = biomes.render_map(world, 0, 0, 64, 16)
    with Image.open(io.BytesIO(png)) as image:
        pixels = np.asarray(image.convert("RGB"))
    xs = topdown.sample_blocks(0, 64, 16, world.config.cell_width)
    np.testing.assert_array_equal(pixels, biomes.colorize(biomes.biome_ids(world, xs, xs)))
    assert biomes.render_map(world, 0, 0, 64, 16) == png
