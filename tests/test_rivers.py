"""Rivers: valleys carved into the column fields, water to sea level, wider toward the sea."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from worldgen import World
from worldgen.terrain import density, materials, presets, topdown
from worldgen.terrain.density import layer2

SEED = 42


def _columns(world: World, xs: np.ndarray, zs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(nz, nx) surface height and overhang amplitude of the columns, as the chunks use."""
    p = world._packed
    height, amplitude, _ = density.sparse_column_grid(
        p.layers, p.seeds, p.tables, p.splines, p.spline_counts, p.scalars, xs, zs
    )
    return height, amplitude


def _channel(world: World, xs: np.ndarray, zs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(nz, nx) distance outside the channel and continentalness of the columns."""
    p = world._packed
    distance = np.zeros((zs.size, xs.size))
    continentalness = np.zeros((zs.size, xs.size))
    for k, z in enumerate(zs):
        for i, x in enumerate(xs):
            c = layer2(p.layers, p.seeds, p.tables, 0, float(x), float(z))
            distance[k, i], _ = density.river_channel(
                p.layers, p.seeds, p.tables, p.splines, p.spline_counts, p.scalars,
                float(x), float(z), c,
            )  # fmt: skip
            continentalness[k, i] = c
    return distance, continentalness


@pytest.fixture(scope="module")
def worlds() -> tuple[World, World]:
    config = presets.get("default@2")
    return World(SEED, "default@2"), World.from_config(
        dataclasses.replace(config, rivers=None), SEED
    )


GRID = np.arange(-2048, 2048, 16, dtype=np.int64)


def test_rivers_only_lower_the_surface(worlds: tuple[World, World]) -> None:
    rivers, dry = worlds
    carved, amplitude = _columns(rivers, GRID, GRID)
    height, dry_amplitude = _columns(dry, GRID, GRID)
    assert (carved <= height).all()
    assert (amplitude <= dry_amplitude).all()
    lowered = carved < height - 1.0
    assert 0.01 < lowered.mean() < 0.2  # rivers are lines, not the whole land


def test_channels_hold_water_to_sea_level(worlds: tuple[World, World]) -> None:
    rivers, dry = worlds
    xs = zs = np.arange(-2048, 2048, 8, dtype=np.int64)
    distance, continentalness = _channel(rivers, xs, zs)
    height, _ = _columns(dry, xs, zs)
    carved, amplitude = _columns(rivers, xs, zs)
    sea = rivers.config.sea_level
    # Inland channel columns (land well above the sea without the river).
    inland = (distance == 0.0) & (height > sea + 6) & (continentalness > 0.0)
    inland &= continentalness < 0.15
    assert inland.sum() > 20
    assert (carved[inland] < sea - 2).all()
    assert (amplitude[inland] == 0.0).all()  # no overhang over the water
    k, i = np.argwhere(inland)[0]
    surface = topdown.top_surface(rivers, xs[i : i + 1], zs[k : k + 1])
    assert surface.water_depth[0, 0] > 1


def test_a_river_chunk_holds_open_water_above_the_bed(worlds: tuple[World, World]) -> None:
    rivers, dry = worlds
    xs = zs = np.arange(-1024, 1024, 8, dtype=np.int64)
    distance, continentalness = _channel(rivers, xs, zs)
    height, _ = _columns(dry, xs, zs)
    k, i = np.argwhere((distance == 0) & (height > 8) & (continentalness > 0.0))[0]
    x, z = int(xs[i]), int(zs[k])
    chunk = rivers.chunk(x // 32, -1, z // 32)
    column = chunk.materials[:, z % 32, x % 32]
    assert column[-1] == materials.WATER  # y = -1, just below sea level
    land = dry.chunk(x // 32, -1, z // 32).materials[:, z % 32, x % 32]
    assert land[-1] != materials.WATER


def test_channels_widen_toward_the_coast(worlds: tuple[World, World]) -> None:
    rivers, _ = worlds
    xs = zs = np.arange(-4096, 4096, 12, dtype=np.int64)
    distance, continentalness = _channel(rivers, xs, zs)
    share = []
    for low, high in ((-0.05, 0.05), (0.05, 0.15), (0.15, 0.25)):
        band = (continentalness >= low) & (continentalness < high)
        share.append(float((distance[band] == 0).mean()))
    assert share[0] > share[1] > share[2]
    # Beyond the last width point there is no channel: the source is a dry valley.
    assert not ((distance == 0) & (continentalness > 0.33)).any()
