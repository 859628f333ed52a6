"""Biomes: multi-noise climate regions that choose surface materials (and plants), never height.

In the manner of Minecraft 1.18+'s multi-noise biome source: each column has a point in a
six-dimensional parameter space,

====  ===============  ===========================================================
 #    parameter        field
====  ===============  ===========================================================
 0    temperature      ``BiomeConfig.temperature`` fBm of (x, z), about [-0.6, 0.6]
 1    humidity         ``BiomeConfig.humidity`` fBm of (x, z), about [-0.6, 0.6]
 2    continentalness  the height router's C (ocean < -0.1 < coast < 0 < inland)
 3    erosion          the height router's E (low: rugged mountains)
 4    ridges           the ridged peaks field R in [0, 1] (1 on crests)
 5    valley           the river valley in [0, 1] (1 in a channel, ``rivers``)
====  ===============  ===========================================================

and each biome is a box of that space (an interval per parameter). A column takes the
nearest box: the least sum over parameters of the squared distance outside the interval
(0 inside), ties to the earlier biome of ``LOOKUP_ORDER``. Since the terrain height is made
from the same fields but never from the biome, the height is continuous across every border.

Exactness: the six parameters are evaluated on lattice columns every ``BIOME_CELL`` blocks
(aligned to world multiples) and interpolated bilinearly to each
column, x then z, ``a + f * (b - a)``, the upper corner skipped where the fraction is 0 (the
rule of ``density.axis_cells``). Chunks at every level of detail, maps and
:func:`biome_ids` all run the one kernel below on the columns they need, so a column's biome
is the same bits everywhere.

Dithered borders: before the lookup, every parameter gets a jitter of up to
``BiomeConfig.dither`` from a hash of (world seed, x, z); near a border the columns of
either side interleave over a band, instead of meeting on a smooth curve of lattice cells.

Surfaces: the surface rules (``surface``) give grass, dirt, sand, gravel, snow and stone;
a biome maps those to its own (``SURFACE_MAP``): desert sand, badlands red sand, taiga
podzol, swamp mud, snowy tundra snow, savanna dry grass, jungle grass, stony peaks stone,
river and beach sand banks. Ocean, deep ocean, plains and forest keep the rules' materials.
"""

from __future__ import annotations

import functools
import io
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numba
import numpy as np
import numpy.typing as npt

from worldgen import _warmup
from worldgen.errors import InvalidArgumentValue
from worldgen.terrain import materials, params
from worldgen.terrain.config import WorldConfig
from worldgen.terrain.density import (
    Floats,
    Ints,
    Tables,
    axis_cells,
    layer2,
    lerp_slot,
    ridged_layer2,
    river_channel,
)
from worldgen.terrain.ores import apply_ores, block_hash

if TYPE_CHECKING:
    from worldgen.terrain.world import World

PARAMETERS = ("temperature", "humidity", "continentalness", "erosion", "ridges", "valley")
"""The dimensions of the biome parameter space, in the order of ``Biome.box``."""
_P = len(PARAMETERS)

NO_BIOME = 255
"""The biome id of every column of a world without biomes (a first-wave config)."""

_ANY = (-2.0, 2.0)
"""An interval no parameter leaves, jitter included: the parameter does not matter."""


@dataclass(frozen=True)
class Biome:
    """One biome: its stable id (the byte of ``.biomes`` chunks), name and map colour.

    box : (lower, upper) per parameter of ``PARAMETERS``.
    """

    id: int
    name: str
    color: tuple[int, int, int]
    box: tuple[tuple[float, float], ...]

    def to_json(self) -> dict[str, object]:
        """As JSON: ``{"id": 3, "name": "plains", "color": [r, g, b]}``."""
        return {"id": self.id, "name": self.name, "color": list(self.color)}


def _box(
    temperature: tuple[float, float] = _ANY,
    humidity: tuple[float, float] = _ANY,
    continentalness: tuple[float, float] = (0.0, 2.0),
    erosion: tuple[float, float] = _ANY,
    ridges: tuple[float, float] = _ANY,
    valley: tuple[float, float] = _ANY,
) -> tuple[tuple[float, float], ...]:
    """A box; the defaults are "any land column"."""
    return (temperature, humidity, continentalness, erosion, ridges, valley)


OCEAN, DEEP_OCEAN, BEACH, PLAINS, FOREST, DESERT, SAVANNA = 0, 1, 2, 3, 4, 5, 6
TAIGA, SNOWY_TUNDRA, SWAMP, JUNGLE, STONY_PEAKS, RIVER, BADLANDS = 7, 8, 9, 10, 11, 12, 13

BIOMES: tuple[Biome, ...] = (
    # Continentalness bands of the default height router: deep ocean below -0.35 (-30 blocks),
    # ocean to the shelf edge at -0.1, the coast to 0 (heights -3 to +2).
    Biome(OCEAN, "ocean", (30, 60, 160), _box(continentalness=(-0.35, -0.1))),
    Biome(DEEP_OCEAN, "deep_ocean", (18, 34, 110), _box(continentalness=(-2.0, -0.35))),
    Biome(BEACH, "beach", (232, 218, 160), _box(continentalness=(-0.1, 0.0))),
    Biome(PLAINS, "plains", (140, 182, 84), _box(temperature=(-0.15, 0.2), humidity=(-2.0, 0.0))),
    Biome(FOREST, "forest", (44, 120, 44), _box(temperature=(-0.15, 0.2), humidity=(0.0, 2.0))),
    Biome(DESERT, "desert", (236, 206, 120), _box(temperature=(0.35, 2.0), humidity=(-2.0, -0.1))),
    Biome(SAVANNA, "savanna", (186, 170, 80), _box(temperature=(0.2, 0.35), humidity=(-2.0, 0.1))),
    Biome(TAIGA, "taiga", (60, 100, 80), _box(temperature=(-0.35, -0.15))),
    Biome(SNOWY_TUNDRA, "snowy_tundra", (236, 244, 250), _box(temperature=(-2.0, -0.35))),
    Biome(
        SWAMP,
        "swamp",
        (80, 96, 60),
        _box(
            temperature=(-0.1, 0.35),
            humidity=(0.2, 2.0),
            continentalness=(0.0, 0.15),
            erosion=(0.2, 2.0),
        ),
    ),
    Biome(JUNGLE, "jungle", (40, 160, 30), _box(temperature=(0.2, 2.0), humidity=(0.1, 2.0))),
    Biome(
        STONY_PEAKS,
        "stony_peaks",
        (150, 146, 140),
        _box(continentalness=(0.05, 2.0), erosion=(-2.0, -0.2), ridges=(0.72, 2.0)),
    ),
    Biome(RIVER, "river", (60, 110, 220), _box(continentalness=(-0.05, 2.0), valley=(0.5, 2.0))),
    Biome(
        BADLANDS,
        "badlands",
        (200, 100, 40),
        _box(temperature=(0.35, 2.0), humidity=(-0.1, 0.1), erosion=(-2.0, 0.05)),
    ),
)
"""Every biome, indexed by id (ids are stable: a client may hard-code them)."""

LOOKUP_ORDER = (
    RIVER, DEEP_OCEAN, OCEAN, BEACH, STONY_PEAKS, SWAMP, SNOWY_TUNDRA, TAIGA,
    PLAINS, FOREST, SAVANNA, JUNGLE, BADLANDS, DESERT,
)  # fmt: skip
"""Ties (a column inside several boxes, or equally near) go to the earlier biome here: the
narrow, specific boxes (river, coasts, peaks, swamp) before the broad climate ones."""

_SURFACES: dict[int, dict[int, int]] = {
    BEACH: {materials.GRASS: materials.SAND, materials.DIRT: materials.SAND},
    DESERT: {materials.GRASS: materials.SAND, materials.DIRT: materials.SAND},
    BADLANDS: {
        materials.GRASS: materials.RED_SAND,
        materials.DIRT: materials.RED_SAND,
        materials.SAND: materials.RED_SAND,
    },
    SAVANNA: {materials.GRASS: materials.DRY_GRASS},
    TAIGA: {materials.GRASS: materials.PODZOL},
    SNOWY_TUNDRA: {materials.GRASS: materials.SNOW},
    SWAMP: {materials.GRASS: materials.MUD, materials.SAND: materials.MUD},
    JUNGLE: {materials.GRASS: materials.JUNGLE_GRASS},
    STONY_PEAKS: {materials.GRASS: materials.STONE, materials.DIRT: materials.STONE},
    RIVER: {materials.GRASS: materials.SAND},
}
"""Per biome, the surface rules' materials it replaces, and by what."""


def _readonly(array: npt.NDArray[np.generic]) -> npt.NDArray[np.generic]:
    array.setflags(write=False)
    return array


def _surface_map() -> npt.NDArray[np.uint8]:
    table = np.tile(np.arange(256, dtype=np.uint8), (len(BIOMES), 1))
    for biome, changes in _SURFACES.items():
        for old, new in changes.items():
            table[biome, old] = new
    return _readonly(table)  # type: ignore[return-value]


SURFACE_MAP = _surface_map()
"""(len(BIOMES), 256) uint8: ``SURFACE_MAP[biome, material]`` is the material a biome shows
where the surface rules give ``material`` (the identity for the ones it keeps)."""

_BOXES: Floats = np.array([BIOMES[b].box for b in LOOKUP_ORDER], dtype=np.float64)
"""(len(BIOMES), P, 2) float64 boxes in lookup order (read-only)."""
_BOXES.setflags(write=False)
_ORDER: npt.NDArray[np.uint8] = np.array(LOOKUP_ORDER, dtype=np.uint8)
_ORDER.setflags(write=False)

COLOR_TABLE = np.full((256, 3), (255, 0, 255), dtype=np.uint8)
"""(256, 3) uint8 map colour by biome id (read-only); unused ids are magenta, ``NO_BIOME``
black."""
for _biome in BIOMES:
    COLOR_TABLE[_biome.id] = _biome.color
COLOR_TABLE[NO_BIOME] = (0, 0, 0)
COLOR_TABLE.setflags(write=False)

_JITTER_BITS = 10
"""Bits of the column hash per parameter's jitter (6 parameters use 60 of 64)."""
_SETTLE_SLACK = 1e-9
"""Parameter units of slack in :func:`_settled`, against rounding in the interpolation."""
BIOME_CELL = 8
"""Blocks between the lattice columns the biome parameters are evaluated on: climate
varies over hundreds of blocks and the narrowest biome (a river's, some 30 blocks across) is
several cells wide, so twice the density's usual cell costs a quarter of the noise."""


@numba.njit(cache=True, nogil=True)
def _climate(
    layers: Floats,
    seeds: Ints,
    tables: Tables,
    splines: Floats,
    counts: Ints,
    scalars: Floats,
    x: float,
    z: float,
    out: Floats,
) -> None:
    """The six parameters of lattice column (x, z) into ``out`` (P,)."""
    continentalness = layer2(layers, seeds, tables, params.CONTINENTALNESS, x, z)
    out[0] = layer2(layers, seeds, tables, params.TEMPERATURE, x, z)
    out[1] = layer2(layers, seeds, tables, params.HUMIDITY, x, z)
    out[2] = continentalness
    out[3] = layer2(layers, seeds, tables, params.EROSION, x, z)
    out[4] = ridged_layer2(layers, seeds, tables, params.RIDGES, x, z)
    valley = 0.0
    if scalars[params.RIVERS_ENABLED] != 0.0:
        _, valley = river_channel(
            layers, seeds, tables, splines, counts, scalars, x, z, continentalness
        )
    out[5] = valley


@numba.njit(cache=True, nogil=True)
def _nearest(point: Floats, boxes: Floats) -> int:
    """Index (in lookup order) of the box nearest ``point``, ties to the lower index."""
    best = 0
    best_distance = np.inf
    for b in range(boxes.shape[0]):
        distance = 0.0
        for p in range(point.size):
            gap = max(boxes[b, p, 0] - point[p], point[p] - boxes[b, p, 1], 0.0)
            distance += gap * gap
        if distance < best_distance:
            best_distance = distance
            best = b
    return best


@numba.njit(cache=True, nogil=True)
def _held_row(
    layers: Floats,
    seeds: Ints,
    tables: Tables,
    splines: Floats,
    counts: Ints,
    scalars: Floats,
    lattice_x: Ints,
    lattice_z: Ints,
    slot: int,
    keep: int,
    rows: Floats,
    tags: Ints,
) -> int:
    """Index in ``rows`` (2, lx, P) of lattice z slot ``slot``'s parameters, computing them
    into the row that does not hold slot ``keep`` if neither holds ``slot`` yet."""
    if tags[0] == slot:
        return 0
    if tags[1] == slot:
        return 1
    victim = 1 if tags[0] == keep else 0
    z = float(lattice_z[slot])
    for i in range(lattice_x.size):
        _climate(
            layers, seeds, tables, splines, counts, scalars, float(lattice_x[i]), z,
            rows[victim, i],
        )  # fmt: skip
    tags[victim] = slot
    return victim


@numba.njit(cache=True, nogil=True)
def _settled(rows: Floats, held: tuple[int, int], il: int, boxes: Floats, dither: float) -> int:
    """Box (lookup index) every column of lattice cell ``il`` of the held rows takes, or -1.

    A column's point is an interpolation of its cell's corners (within their range, up to
    rounding) plus a jitter smaller than ``dither`` per parameter. Boxes are convex, so if
    every corner lies inside box b by more than the dither, every column's point does
    (distance 0); if every earlier box is separated from all corners by more than the dither
    on one side of one parameter, every column's point is outside it (distance > 0). Then
    the nearest box, ties to the earliest, is b for every column of the cell.
    """
    lx = rows.shape[1]
    margin = dither + _SETTLE_SLACK
    for b in range(boxes.shape[0]):
        inside = True
        separated = False
        for p in range(_P):
            low, high = np.inf, -np.inf
            for end in range(2):
                for di in range(2):
                    v = rows[held[end], min(il + di, lx - 1), p]
                    low = min(low, v)
                    high = max(high, v)
            if low < boxes[b, p, 0] + margin or high > boxes[b, p, 1] - margin:
                inside = False
            if high < boxes[b, p, 0] - margin or low > boxes[b, p, 1] + margin:
                separated = True
        if inside:
            return b
        if not separated:
            return -1
    return -1


@numba.njit(cache=True, nogil=True)
def biome_kernel(
    layers: Floats,
    seeds: Ints,
    tables: Tables,
    splines: Floats,
    counts: Ints,
    scalars: Floats,
    xs: Ints,
    zs: Ints,
    cell: int,
    boxes: Floats,
    order: npt.NDArray[np.uint8],
    shortcut: bool = True,
) -> npt.NDArray[np.uint8]:
    """Biome ids (len(zs), len(xs)) uint8 of the columns (xs[i], zs[k]), both ascending.

    The lattice parameters are computed a lattice row at a time (two rows held), so maps of
    any extent need memory for two rows only. ``shortcut`` takes the biome of a settled cell
    (:func:`_settled`) without the per-column lookup; the ids are the same either way (the
    tests compare both).
    """
    lattice_x, x_lower, x_upper, fxs = axis_cells(xs, cell)
    lattice_z, z_lower, z_upper, fzs = axis_cells(zs, cell)
    nx, nz, lx = xs.size, zs.size, lattice_x.size
    rows = np.zeros((2, lx, _P), dtype=np.float64)
    tags = np.full(2, -1, dtype=np.int64)  # the lattice z slot each held row is of
    along_x = np.zeros((2, _P), dtype=np.float64)
    point = np.zeros(_P, dtype=np.float64)
    out = np.empty((nz, nx), dtype=np.uint8)  # every element written below
    dither = scalars[params.BIOME_DITHER]
    hash_seed = seeds[params.TEMPERATURE]
    scale = 2.0 / (1 << _JITTER_BITS)
    mask = (1 << _JITTER_BITS) - 1
    cell_keys = np.full(lx, -1, dtype=np.int64)  # the row key each cell entry is of
    cell_boxes = np.full(lx, -1, dtype=np.int64)
    for k in range(nz):
        upper_slot = z_upper[k]
        lower_row = _held_row(
            layers, seeds, tables, splines, counts, scalars, lattice_x, lattice_z,
            z_lower[k], upper_slot, rows, tags,
        )  # fmt: skip
        upper_row = lower_row
        if upper_slot >= 0:
            upper_row = _held_row(
                layers, seeds, tables, splines, counts, scalars, lattice_x, lattice_z,
                upper_slot, z_lower[k], rows, tags,
            )  # fmt: skip
        held = (lower_row, upper_row)
        z_block = zs[k]
        # Cells of this lattice row whose biome the dither cannot change (see _settled).
        key = 2 * z_lower[k] + (1 if upper_slot >= 0 else 0)
        for i in range(nx):
            il = x_lower[i]
            if shortcut:
                if cell_keys[il] != key:
                    cell_keys[il] = key
                    cell_boxes[il] = _settled(rows, held, il, boxes, dither)
                if cell_boxes[il] >= 0:
                    out[k, i] = order[cell_boxes[il]]
                    continue
            for end in range(2):
                row = rows[held[end]]
                for p in range(_P):
                    up = x_upper[i]
                    along_x[end, p] = lerp_slot(row[x_lower[i], p], up, row[max(up, 0), p], fxs[i])
            h = block_hash(hash_seed, xs[i], 0, z_block)
            for p in range(_P):
                value = lerp_slot(along_x[0, p], z_upper[k], along_x[1, p], fzs[k])
                jitter = (((h >> (_JITTER_BITS * p)) & mask) + 0.5) * scale - 1.0
                point[p] = value + dither * jitter
            out[k, i] = order[_nearest(point, boxes)]
    return out


def enabled(config: WorldConfig) -> bool:
    """Whether worlds of ``config`` have biomes."""
    return config.biomes is not None


def _sorted_unique(values: npt.ArrayLike, name: str) -> tuple[Ints, Ints]:
    array = np.asarray(values)
    if array.ndim != 1 or not np.issubdtype(array.dtype, np.integer):
        raise InvalidArgumentValue(f"{name} must be a 1D array of ints", parameter=name)
    unique, inverse = np.unique(array.astype(np.int64), return_inverse=True)
    return unique, inverse.astype(np.int64)


def biome_grid(
    packed: params.PackedWorld, xs: Ints, zs: Ints, *, shortcut: bool = True
) -> npt.NDArray[np.uint8]:
    """:func:`biome_ids` on a world's packed parameters and ascending int64 columns."""
    return biome_kernel(
        packed.layers,
        packed.seeds,
        packed.tables,
        packed.splines,
        packed.spline_counts,
        packed.scalars,
        xs,
        zs,
        BIOME_CELL,
        _BOXES,
        _ORDER,
        shortcut,
    )


def biome_ids(world: World, xs: npt.ArrayLike, zs: npt.ArrayLike) -> npt.NDArray[np.uint8]:
    """Biome id of every column (xs[i], zs[k]): a (len(zs), len(xs)) uint8 array [z, x].

    xs, zs : 1D int arrays of block coordinates, in any order (repeats allowed). The ids are
    exactly those the chunks' surfaces use (``BIOMES``); every column of a world without
    biomes is ``NO_BIOME``.
    """
    x_unique, x_inverse = _sorted_unique(xs, "xs")
    z_unique, z_inverse = _sorted_unique(zs, "zs")
    if not enabled(world.config):
        return np.full((z_inverse.size, x_inverse.size), NO_BIOME, dtype=np.uint8)
    grid = biome_grid(world._packed, x_unique, z_unique)
    return np.ascontiguousarray(grid[z_inverse][:, x_inverse])


@numba.njit(cache=True, nogil=True)
def _biome_points(
    layers: Floats,
    seeds: Ints,
    tables: Tables,
    splines: Floats,
    counts: Ints,
    scalars: Floats,
    xs: Ints,
    zs: Ints,
    cell: int,
    boxes: Floats,
    order: npt.NDArray[np.uint8],
) -> npt.NDArray[np.uint8]:
    """(n,) biome ids of the columns (xs[p], zs[p]): the kernel on each column alone."""
    out = np.empty(xs.size, dtype=np.uint8)  # every element written below
    for p in range(xs.size):
        out[p] = biome_kernel(
            layers, seeds, tables, splines, counts, scalars, xs[p : p + 1], zs[p : p + 1],
            cell, boxes, order,
        )[0, 0]  # fmt: skip
    return out


def biome_ids_at(world: World, xs: npt.ArrayLike, zs: npt.ArrayLike) -> npt.NDArray[np.uint8]:
    """Biome id of each column (xs[p], zs[p]) of scattered points: (n,) uint8.

    The same ids as :func:`biome_ids` (each column's own lattice corners), without the cost
    of the grid of every x by every z; ``NO_BIOME`` without biomes.
    """
    x_points = np.asarray(xs, dtype=np.int64).ravel()
    z_points = np.asarray(zs, dtype=np.int64).ravel()
    if not enabled(world.config):
        return np.full(x_points.size, NO_BIOME, dtype=np.uint8)
    packed = world._packed
    return _biome_points(
        packed.layers,
        packed.seeds,
        packed.tables,
        packed.splines,
        packed.spline_counts,
        packed.scalars,
        x_points,
        z_points,
        world.config.cell_width,
        _BOXES,
        _ORDER,
    )


def decorate_points(
    world: World,
    xs: npt.NDArray[np.int64],
    zs: npt.NDArray[np.int64],
    height: npt.NDArray[np.int64],
    material: npt.NDArray[np.uint8],
) -> npt.NDArray[np.uint8]:
    """:func:`decorate_top` for scattered columns: all arguments (n,), the result (n,) uint8."""
    config = world.config
    if config.biomes is None and config.ores is None:
        return material
    out = np.array(material, dtype=np.uint8)
    if config.biomes is not None:
        out = np.ascontiguousarray(SURFACE_MAP[biome_ids_at(world, xs, zs), out])
    if config.ores is not None:
        packed = world._packed
        _ores_at_points(
            out,
            np.ascontiguousarray(xs, dtype=np.int64),
            np.ascontiguousarray(height, dtype=np.int64),
            np.ascontiguousarray(zs, dtype=np.int64),
            packed.layers,
            packed.seeds,
            packed.tables,
            packed.scalars,
        )
    return out


def colorize(ids: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    """(..., 3) uint8 RGB map colours of biome ids (``COLOR_TABLE``)."""
    return COLOR_TABLE[ids]


# --- the content pass: biome surfaces, then ores -----------------------------------------


@numba.njit(cache=True, nogil=True)
def _resurface(
    ids: npt.NDArray[np.uint8], biome: npt.NDArray[np.uint8], surface_map: npt.NDArray[np.uint8]
) -> None:
    """``ids[j, k, i] = surface_map[biome[k, i], ids[j, k, i]]`` in place ((ny, nz, nx))."""
    ny, nz, nx = ids.shape
    for j in range(ny):
        for k in range(nz):
            for i in range(nx):
                ids[j, k, i] = surface_map[biome[k, i], ids[j, k, i]]


def _axis(start: int, count: int, spacing: int) -> Ints:
    return start + spacing * np.arange(count, dtype=np.int64)


def decorate(
    packed: params.PackedWorld,
    config: WorldConfig,
    ids: npt.NDArray[np.uint8],
    voxel_origin: tuple[int, int, int],
    spacing: int,
) -> npt.NDArray[np.uint8]:
    """The materials ``ids`` (ny, nz, nx) uint8 [y, z, x] of the surface rules, with the
    config's biome surfaces and ores applied; ``ids`` itself where it has neither.

    voxel_origin : world (x, y, z) of voxel [0, 0, 0]; voxels lie ``spacing`` blocks apart.
    A new array is returned (``ids`` is not changed) when anything applies.
    """
    if config.biomes is None and config.ores is None:
        return ids
    ny, nz, nx = ids.shape
    xs = _axis(voxel_origin[0], nx, spacing)
    zs = _axis(voxel_origin[2], nz, spacing)
    out = np.array(ids, dtype=np.uint8, order="C")
    if config.biomes is not None:
        _resurface(out, biome_grid(packed, xs, zs), SURFACE_MAP)
    if config.ores is not None:
        ys = _axis(voxel_origin[1], ny, spacing)
        apply_ores(out, xs, ys, zs, packed.layers, packed.seeds, packed.tables, packed.scalars)
    return out


@numba.njit(cache=True, nogil=True)
def _ores_at_points(
    material: npt.NDArray[np.uint8],
    xs: Ints,
    ys: Ints,
    zs: Ints,
    layers: Floats,
    seeds: Ints,
    tables: Tables,
    scalars: Floats,
) -> None:
    """:func:`ores.apply_ores` on single voxels (xs[n], ys[n], zs[n]), in place."""
    voxel = np.zeros((1, 1, 1), dtype=np.uint8)
    for n in range(material.size):
        if material[n] != materials.STONE:
            continue
        voxel[0, 0, 0] = material[n]
        apply_ores(
            voxel, xs[n : n + 1], ys[n : n + 1], zs[n : n + 1], layers, seeds, tables, scalars
        )
        material[n] = voxel[0, 0, 0]


def decorate_top(
    world: World,
    xs: npt.ArrayLike,
    zs: npt.ArrayLike,
    height: npt.NDArray[np.int64],
    material: npt.NDArray[np.uint8],
) -> npt.NDArray[np.uint8]:
    """The top voxels' materials as the chunks have them, from the surface rules' ``material``.

    xs, zs : the columns (1D ints); height, material : (len(zs), len(xs)) the top solid voxel's
    y and its surface-rule material (``topdown.top_surface``). Returns a new (nz, nx) uint8
    array with the biome surfaces and ores applied (``material`` itself for a world with
    neither).
    """
    config = world.config
    if config.biomes is None and config.ores is None:
        return material
    out = np.array(material, dtype=np.uint8, order="C")
    if config.biomes is not None:
        out = SURFACE_MAP[biome_ids(world, xs, zs), out]
    if config.ores is not None:
        x_grid, z_grid = np.meshgrid(np.asarray(xs, dtype=np.int64), np.asarray(zs, dtype=np.int64))
        flat = np.ascontiguousarray(out.ravel())
        packed = world._packed
        _ores_at_points(
            flat,
            np.ascontiguousarray(x_grid.ravel()),
            np.ascontiguousarray(height.ravel().astype(np.int64)),
            np.ascontiguousarray(z_grid.ravel()),
            packed.layers,
            packed.seeds,
            packed.tables,
            packed.scalars,
        )
        out = flat.reshape(out.shape)
    return out


def render_map(world: World, x: int, z: int, size: int, scale: int = 1) -> bytes:
    """A ``size`` x ``size`` PNG of the biomes of ``world`` (``COLOR_TABLE``), centred on (x, z).

    The same pixels, orientation and limits as ``topdown.render_map`` (what ``worldgen map
    --biomes`` and a biome tile mode draw); each pixel the biome of its column, exactly.
    """
    from PIL import Image  # Pillow is only needed for pictures

    # topdown imports this module (for the top voxels' biome surfaces): import it here.
    from worldgen.terrain import topdown

    x, z, size, scale = topdown.check_map_args(x, z, size, scale)
    cell = world.config.cell_width
    ids = biome_ids(
        world,
        topdown.sample_blocks(x, size, scale, cell),
        topdown.sample_blocks(z, size, scale, cell),
    )
    buffer = io.BytesIO()
    Image.fromarray(colorize(ids), mode="RGB").save(buffer, format="PNG")
    return buffer.getvalue()


@functools.cache
def _warm_content() -> None:
    # world.py imports this module: import it here.
    from worldgen.terrain.world import World

    world = World(0, "default@2")
    world.chunk(0, 0, 0)
    world.chunk(0, -4, 0)  # ores and deepslate
    world.chunk(0, 0, 0, lod=1)
    columns = np.arange(2, dtype=np.int64)
    height = np.zeros((2, 2), dtype=np.int64)
    decorate_top(world, columns, columns, height, np.full((2, 2), materials.STONE, np.uint8))


_warmup.register(_warm_content)
