"""Noise layers that name their family: the default leaves configs (and worlds) as they were;
Perlin layers sample exactly the library's Perlin fBm."""

from __future__ import annotations

import json

import numpy as np
import pytest

from worldgen import World, WorldConfig
from worldgen.errors import InvalidConfig
from worldgen.noise import fractal, opensimplex2s, perlin
from worldgen.terrain import density, params, presets
from worldgen.terrain.config import NoiseLayer

SEED = 42


def test_the_default_family_is_not_written_so_digests_stay() -> None:
    for name in ("default", "islands", "caves", "flat"):
        assert '"family"' not in presets.get(name).canonical_json()
    assert NoiseLayer(frequency=0.01).family == "opensimplex2s"


def test_a_named_family_is_written_and_read_back() -> None:
    config = presets.get("perlin")
    data = json.loads(json.dumps(config.to_json()))
    assert data["height"]["erosion"]["family"] == "perlin"
    assert WorldConfig.from_json(data) == config
    assert config.digest() != presets.get("default").digest()


def test_an_unknown_family_names_the_field() -> None:
    data = presets.get("default").to_json()
    data["caves"]["cheese"]["family"] = "simplex"
    with pytest.raises(InvalidConfig, match="opensimplex2s, perlin") as info:
        WorldConfig.from_json(data)
    assert info.value.parameter == "caves.cheese.family"


def test_perlin_layers_are_the_library_fbm() -> None:
    config = presets.get("perlin")
    packed = params.pack(config, SEED)
    layer = config.height.erosion
    x, z = 1234.5, -987.25
    got = density.layer2(packed.layers, packed.seeds, packed.tables, params.EROSION, x, z)
    expected = fractal.fbm2(
        perlin.noise2,
        int(packed.seeds[params.EROSION]),
        x * layer.frequency,
        z * layer.frequency,
        octaves=layer.octaves,
        lacunarity=layer.lacunarity,
        gain=layer.gain,
    )
    assert got == expected
    cheese = config.caves.cheese
    y = -40.0
    got3 = density.layer3(packed.layers, packed.seeds, packed.tables, params.CHEESE, x, y, z)
    expected3 = fractal.fbm3(
        perlin.noise3,
        int(packed.seeds[params.CHEESE]),
        x * cheese.frequency,
        y * cheese.frequency,
        z * cheese.frequency,
        octaves=cheese.octaves,
        lacunarity=cheese.lacunarity,
        gain=cheese.gain,
    )
    assert got3 == expected3


def test_opensimplex_layers_are_unchanged_library_fbm() -> None:
    config = presets.get("default")
    packed = params.pack(config, SEED)
    layer = config.height.erosion
    assert not packed.tables.any()  # no Perlin layer, no tables
    got = density.layer2(packed.layers, packed.seeds, packed.tables, params.EROSION, 10.5, 3.0)
    expected = fractal.fbm2(
        opensimplex2s.noise2,
        int(packed.seeds[params.EROSION]),
        10.5 * layer.frequency,
        3.0 * layer.frequency,
        octaves=layer.octaves,
        lacunarity=layer.lacunarity,
        gain=layer.gain,
    )
    assert got == expected


def test_a_perlin_world_differs_from_the_default_and_is_deterministic() -> None:
    perlin_chunk = World(SEED, "perlin").chunk(3, 0, -2)
    assert perlin_chunk.digest() != World(SEED, "default").chunk(3, 0, -2).digest()
    assert np.array_equal(World(SEED, "perlin").chunk(3, 0, -2).density, perlin_chunk.density)
