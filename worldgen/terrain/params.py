"""A ``WorldConfig`` and a seed packed into flat arrays for the numba kernels.

Kernels take a handful of read-only arrays instead of the dataclass tree, so one compiled
kernel serves every config. The index constants below name each slot.

Per-field seeds are derived from the world seed with SplitMix64 (Steele, Lea and Flood 2014):
``field_seed = splitmix64(world_seed + FIELD_SALT * (index + 1))`` in wrapping unsigned 64-bit
arithmetic, reinterpreted as signed. Different fields are thus independent, and a client can
reproduce them in any language.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from worldgen.noise import perlin
from worldgen.terrain.config import (
    MAX_OCTAVES,
    MAX_SPLINE_POINTS,
    NOISE_FAMILIES,
    ORE_NAMES,
    NoiseLayer,
    Spline,
    WorldConfig,
)

# Noise layers: rows of ``layers`` (frequency, octaves, lacunarity, gain, family), of ``seeds``
# and of ``tables``.
CONTINENTALNESS = 0
EROSION = 1
RIDGES = 2
HILLS_NOISE = 3
OVERHANG = 4
CHEESE = 5
SPAGHETTI_A = 6
SPAGHETTI_B = 7  # same layer parameters as SPAGHETTI_A, its own seed
# Issue 13 (appended, so the seeds of the layers above are unchanged; off: octaves 0).
TEMPERATURE = 8
HUMIDITY = 9
RIVER = 10
ORE_A = 11
ORE_B = 12  # same layer parameters as ORE_A, its own seed
LAYER_COUNT = 13

FREQUENCY = 0
OCTAVES = 1
LACUNARITY = 2
GAIN = 3
FAMILY = 4

# Family ids in the FAMILY column, by NoiseLayer.family (the position in NOISE_FAMILIES).
OPENSIMPLEX2S = NOISE_FAMILIES.index("opensimplex2s")
PERLIN = NOISE_FAMILIES.index("perlin")
TABLE_ENTRIES = 2 * 256
"""Entries of a doubled permutation table (:func:`worldgen.noise.perlin.permutation_tables`)."""

# Splines: rows of ``splines`` (2, MAX_SPLINE_POINTS) and ``spline_counts``.
CONTINENT = 0
INLAND = 1
MOUNTAINS = 2
RIDGE_SHAPE = 3
HILLS = 4
OVERHANG_AMPLITUDE = 5
RIVER_WIDTH = 6
RIVER_BED = 7
SPLINE_COUNT = 8

# Scalars: slots of ``scalars``.
SEA_LEVEL = 0
DENSITY_LIMIT = 1
OVERHANG_STRETCH = 2
CAVES_ENABLED = 3
CHEESE_THRESHOLD = 4
CHEESE_STRETCH = 5
CHEESE_SHARPNESS = 6
SPAGHETTI_RADIUS = 7
SPAGHETTI_SHARPNESS = 8
CAVE_MIN_Y = 9
LAND_MARGIN = 10
SEA_MARGIN = 11
COAST_BLEND = 12
CAVE_FADE = 13
MIN_Y = 14
DIRT_DEPTH = 15
BEACH_HEIGHT = 16
SNOW_LINE = 17
CLIFF_NORMAL_Y = 18
GRAVEL_DEPTH = 19
BEDROCK_LAYERS = 20
BIOMES_ENABLED = 21
BIOME_DITHER = 22
RIVERS_ENABLED = 23
RIVER_BANK = 24
RIVER_BANK_SLOPE = 25
ORES_ENABLED = 26
DEEPSLATE_Y = 27
DEEPSLATE_BLEND = 28
ORE_BANDS = 29
"""Slots ORE_BANDS + 3 * n + (0, 1, 2): min_y, max_y, threshold of ore n (``ORE_NAMES``)."""
SCALAR_COUNT = ORE_BANDS + 3 * len(ORE_NAMES)

_OFF_LAYER = NoiseLayer(frequency=0.01, octaves=0)
_OFF_SPLINE = Spline(((0.0, 0.0),))

FIELD_SALT = 0x9E3779B97F4A7C15
"""The SplitMix64 increment (2**64 / golden ratio), also used to space the field salts."""

_MASK64 = (1 << 64) - 1


def splitmix64(value: int) -> int:
    """SplitMix64's output function of ``value`` (any int, taken mod 2**64), as a signed int64."""
    z = value & _MASK64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK64
    z ^= z >> 31
    return z - (1 << 64) if z >= 1 << 63 else z


def field_seed(world_seed: int, index: int) -> int:
    """The noise seed of layer ``index`` in a world of ``world_seed`` (signed 64-bit)."""
    return splitmix64(world_seed + FIELD_SALT * (index + 1))


@dataclass(frozen=True)
class PackedWorld:
    """Read-only kernel inputs for one (config, seed).

    layers : (LAYER_COUNT, 5) float64, rows (frequency, octaves, lacunarity, gain, family id)
    seeds : (LAYER_COUNT,) int64
    tables : (LAYER_COUNT, MAX_OCTAVES, 512) int64: a Perlin layer's per-octave permutation
        tables (of seeds ``seed + octave``, what the Perlin kernels take instead of a seed);
        zeros for the other layers
    splines : (SPLINE_COUNT, 2, MAX_SPLINE_POINTS) float64, x row then y row, padded
    spline_counts : (SPLINE_COUNT,) int64
    scalars : (SCALAR_COUNT,) float64
    """

    layers: npt.NDArray[np.float64]
    seeds: npt.NDArray[np.int64]
    tables: npt.NDArray[np.int64]
    splines: npt.NDArray[np.float64]
    spline_counts: npt.NDArray[np.int64]
    scalars: npt.NDArray[np.float64]


def _layer_row(layer: NoiseLayer) -> list[float]:
    family = float(NOISE_FAMILIES.index(layer.family))
    return [layer.frequency, float(layer.octaves), layer.lacunarity, layer.gain, family]


def _readonly(array: npt.NDArray[np.generic]) -> npt.NDArray[np.generic]:
    array.setflags(write=False)
    return array


def pack(config: WorldConfig, seed: int) -> PackedWorld:
    """Pack ``config`` and ``seed`` into the arrays the density and surface kernels read."""
    height, caves, surface = config.height, config.caves, config.surface
    biomes, rivers, ores = config.biomes, config.rivers, config.ores
    ore_noise = ores.noise if ores is not None else _OFF_LAYER
    layer_list = [
        height.continentalness,
        height.erosion,
        height.ridges,
        height.hills_noise,
        config.overhangs.noise,
        caves.cheese,
        caves.spaghetti,
        caves.spaghetti,
        biomes.temperature if biomes is not None else _OFF_LAYER,
        biomes.humidity if biomes is not None else _OFF_LAYER,
        rivers.noise if rivers is not None else _OFF_LAYER,
        ore_noise,
        ore_noise,
    ]
    layers = np.array([_layer_row(layer) for layer in layer_list], dtype=np.float64)
    seeds = np.array([field_seed(seed, i) for i in range(LAYER_COUNT)], dtype=np.int64)
    tables = np.zeros((LAYER_COUNT, MAX_OCTAVES, TABLE_ENTRIES), dtype=np.int64)
    for row, layer in enumerate(layer_list):
        if layer.family == "perlin":
            tables[row] = perlin.permutation_tables(int(seeds[row]), MAX_OCTAVES)

    spline_list: list[Spline] = [
        height.continent,
        height.inland,
        height.mountains,
        height.ridge_shape,
        height.hills,
        config.overhangs.amplitude,
        rivers.width if rivers is not None else _OFF_SPLINE,
        rivers.bed if rivers is not None else _OFF_SPLINE,
    ]
    splines = np.zeros((SPLINE_COUNT, 2, MAX_SPLINE_POINTS), dtype=np.float64)
    counts = np.zeros(SPLINE_COUNT, dtype=np.int64)
    for row, spline in enumerate(spline_list):
        counts[row] = len(spline.points)
        for column, (x, y) in enumerate(spline.points):
            splines[row, 0, column] = x
            splines[row, 1, column] = y

    scalars = np.zeros(SCALAR_COUNT, dtype=np.float64)
    scalars[SEA_LEVEL] = config.sea_level
    scalars[DENSITY_LIMIT] = config.density_limit
    scalars[OVERHANG_STRETCH] = config.overhangs.vertical_stretch
    scalars[CAVES_ENABLED] = 1.0 if caves.enabled else 0.0
    scalars[CHEESE_THRESHOLD] = caves.cheese_threshold
    scalars[CHEESE_STRETCH] = caves.cheese_vertical_stretch
    scalars[CHEESE_SHARPNESS] = caves.cheese_sharpness
    scalars[SPAGHETTI_RADIUS] = caves.spaghetti_radius
    scalars[SPAGHETTI_SHARPNESS] = caves.spaghetti_sharpness
    scalars[CAVE_MIN_Y] = caves.min_y
    scalars[LAND_MARGIN] = caves.land_margin
    scalars[SEA_MARGIN] = caves.sea_margin
    scalars[COAST_BLEND] = caves.coast_blend
    scalars[CAVE_FADE] = caves.fade
    scalars[MIN_Y] = config.min_y
    scalars[DIRT_DEPTH] = surface.dirt_depth
    scalars[BEACH_HEIGHT] = surface.beach_height
    scalars[SNOW_LINE] = surface.snow_line
    scalars[CLIFF_NORMAL_Y] = surface.cliff_normal_y
    scalars[GRAVEL_DEPTH] = surface.gravel_depth
    scalars[BEDROCK_LAYERS] = surface.bedrock_layers
    if biomes is not None:
        scalars[BIOMES_ENABLED] = 1.0
        scalars[BIOME_DITHER] = biomes.dither
    if rivers is not None:
        scalars[RIVERS_ENABLED] = 1.0
        scalars[RIVER_BANK] = rivers.bank
        scalars[RIVER_BANK_SLOPE] = rivers.bank_slope
    if ores is not None:
        scalars[ORES_ENABLED] = 1.0
        scalars[DEEPSLATE_Y] = ores.deepslate_y
        scalars[DEEPSLATE_BLEND] = ores.deepslate_blend
        for n, name in enumerate(ORE_NAMES):
            band = getattr(ores, name)
            scalars[ORE_BANDS + 3 * n] = band.min_y
            scalars[ORE_BANDS + 3 * n + 1] = band.max_y
            scalars[ORE_BANDS + 3 * n + 2] = band.threshold
    return PackedWorld(
        layers=_readonly(layers),  # type: ignore[arg-type]
        seeds=_readonly(seeds),  # type: ignore[arg-type]
        tables=_readonly(tables),  # type: ignore[arg-type]
        splines=_readonly(splines),  # type: ignore[arg-type]
        spline_counts=_readonly(counts),  # type: ignore[arg-type]
        scalars=_readonly(scalars),  # type: ignore[arg-type]
    )
