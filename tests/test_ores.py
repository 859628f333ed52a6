"""Ores and deepslate: only in stone, by depth band, seamless, the same at every level."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from worldgen import World
from worldgen.terrain import materials, presets

SEED = 42
ORES = (materials.COAL_ORE, materials.IRON_ORE, materials.COPPER_ORE, materials.GOLD_ORE)
STONE_LIKE = (materials.STONE, materials.DEEPSLATE, *ORES)


@pytest.fixture(scope="module")
def worlds() -> tuple[World, World]:
    config = presets.get("default@2")
    return World(SEED, "default@2"), World.from_config(dataclasses.replace(config, ores=None), SEED)


def _world_y(chunk_y: int, n: int = 32) -> np.ndarray:
    return (chunk_y * n + np.arange(n))[:, None, None]


@pytest.mark.parametrize("cy", [1, 0, -1, -2, -3, -5, -7])
def test_ores_replace_only_stone_within_their_bands(worlds: tuple[World, World], cy: int) -> None:
    ores_world, plain = worlds
    config = ores_world.config.ores
    assert config is not None
    bands = [getattr(config, name) for name in ("coal", "iron", "copper", "gold")]
    for cx, cz in ((0, 0), (3, -2), (-6, 5)):
        chunk, base = ores_world.chunk(cx, cy, cz), plain.chunk(cx, cy, cz)
        np.testing.assert_array_equal(chunk.density, base.density)
        changed = chunk.materials != base.materials
        assert (base.materials[changed] == materials.STONE).all()
        assert np.isin(chunk.materials[changed], STONE_LIKE).all()
        y = np.broadcast_to(_world_y(cy), chunk.materials.shape)
        for ore, band in zip(ORES, bands, strict=True):
            at = chunk.materials == ore
            assert ((y[at] >= band.min_y) & (y[at] < band.max_y)).all()


def test_every_ore_occurs(worlds: tuple[World, World]) -> None:
    world, _ = worlds
    counts = np.zeros(256, dtype=np.int64)
    for cy in (-1, -3, -5):
        for cx in range(-2, 2):
            counts += np.bincount(world.chunk(cx, cy, 3).materials.ravel(), minlength=256)
    stone_like = counts[list(STONE_LIKE)].sum()
    for ore in ORES:
        assert 0 < counts[ore] < 0.05 * stone_like, materials.PALETTE[ore].name


def test_deepslate_below_its_level_with_a_dithered_boundary(worlds: tuple[World, World]) -> None:
    world, _ = worlds
    config = world.config.ores
    assert config is not None
    top, blend = config.deepslate_y, config.deepslate_blend
    chunk = world.chunk(1, top // 32 - 1, 1)  # y from -96 to -64
    y = np.broadcast_to(_world_y(top // 32 - 1), chunk.materials.shape)
    below = y < top - blend
    assert not (chunk.materials[below] == materials.STONE).any()
    assert (chunk.materials[below] == materials.DEEPSLATE).mean() > 0.5
    mixed = (y >= top - blend) & (y < top)
    assert {materials.STONE, materials.DEEPSLATE} <= set(np.unique(chunk.materials[mixed]))
    above = world.chunk(1, top // 32, 1)
    assert not (above.materials == materials.DEEPSLATE).any()


def test_the_bottom_is_deepslate_over_bedrock(worlds: tuple[World, World]) -> None:
    world, _ = worlds
    bottom = world.config.min_y // 32
    chunk = world.chunk(4, bottom, -4)
    floor = world.config.min_y + world.config.surface.bedrock_layers
    below_caves = world.config.caves.min_y
    y = np.broadcast_to(_world_y(bottom), chunk.materials.shape)
    assert (chunk.materials[(y >= floor) & (y < below_caves)] == materials.DEEPSLATE).all()
    assert (chunk.materials[y < floor] == materials.BEDROCK).all()


def test_uniform_rock_gets_deepslate() -> None:
    # Without caves, rock far below the surface is proved uniform and made without noise.
    config = dataclasses.replace(
        presets.get("default@2"), caves=presets.get("flat").caves, name="nocaves"
    )
    world = World.from_config(config, SEED)
    chunk = world.chunk(4, -5, -4)
    assert chunk.uniform is not None
    assert np.isin(chunk.materials, (materials.DEEPSLATE, *ORES)).all()
    assert (chunk.materials == materials.DEEPSLATE).mean() > 0.9
    assert np.isin(chunk.materials, ORES).any()  # ores in proved-uniform rock too


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_halo_matches_the_neighbour(worlds: tuple[World, World], axis: int) -> None:
    world, _ = worlds
    coords = (2, -3, -1)
    step = [0, 0, 0]
    step[(1, 2, 0)[axis]] = 1  # array axes [y, z, x] of chunk coordinates (x, y, z)
    chunk = world.chunk(*coords)
    neighbour = world.chunk(*(c + s for c, s in zip(coords, step, strict=True)))
    n = chunk.size
    # The halo voxel past the max face equals the neighbour's first voxel.
    index = [slice(1, n + 1)] * 3
    index[axis] = slice(n + 1, n + 2)
    halo = chunk.materials_halo[tuple(index)].squeeze(axis)
    np.testing.assert_array_equal(halo, np.take(neighbour.materials, 0, axis=axis))


@pytest.mark.parametrize("lod", [1, 2])
def test_lod_samples_take_the_ores_of_their_points(worlds: tuple[World, World], lod: int) -> None:
    world, _ = worlds
    s = 1 << lod
    coarse = world.chunk(0, -160 // (32 * s), 0, lod=lod)
    n = coarse.size
    # Deep stone: at every LOD sample the LOD-0 voxel of that world point.
    fine = {}
    for j in range(0, n, 4):
        for k in range(0, n, 5):
            for i in range(0, n, 3):
                x, y, z = (coarse.origin[a] + s * d for a, d in enumerate((i, j, k)))
                key = (x // 32, y // 32, z // 32)
                if key not in fine:
                    fine[key] = world.chunk(*key)
                expected = fine[key].materials[y % 32, z % 32, x % 32]
                if expected in STONE_LIKE and coarse.materials[j, k, i] in STONE_LIKE:
                    assert coarse.materials[j, k, i] == expected, (x, y, z)
