"""The column index and height tiles: which chunks of a chunk column hold terrain, and its top.

A **chunk column** (k, cx, cz) is the stack of LOD-k chunks (cx, cy, cz) for every cy of the
world; with N the chunk size and s = 2^k the spacing, it covers the blocks
[cx * N * s, (cx + 1) * N * s) in x, likewise in z.

The column index
----------------
:func:`column_index` answers two inclusive cy ranges of a chunk column:

- ``surface``: the chunks the **top surface** may pass through: the terrain surface before
  caves carve it (hills, mountains, overhangs) and the sea's water surface;
- ``any_surface``: every chunk that may have **any** triangle, caves included (it contains
  ``surface``; caves only extend it downwards: above the terrain's top all is air).

Both are **conservative**: a listed chunk may turn out empty, a chunk with triangles (terrain,
water, or a transition part) is never left out of ``any_surface``, nor one crossed by the
terrain's top surface out of ``surface``. One exception to ``surface`` (not to
``any_surface``): where a cave opens to the sky, the opening's walls and floor continue down
into cave chunks that only ``any_surface`` lists. Chunks above ``surface`` are sky, chunks
below ``any_surface`` solid rock; a client skips both.

How it is proved, with no 3D noise at all (the reasoning of ``World._generate``'s uniform
chunks, made per chunk instead of per world):

1. Every sample of a chunk, its transition samples at s/2 on the six faces included, lies in
   the closed box [origin, origin + N*s]^3 and interpolates lattice points inside it (the box's
   edges are lattice points: N*s is a multiple of the lattice cells). So the chunk's samples are
   bounded by the lattice points of its box: the lattice columns X = ox + i*step with
   ``step = max(cell_width, s // 2)`` (at coarse levels the samples *are* lattice columns, so
   only those count; finer, every lattice column of the box does) and every lattice level in
   [oy, oy + N*s].
2. At a lattice point the terrain density is ``clamp(h - Y + A * n)`` with the overhang fBm n
   in [-1, 1] (h height, A >= 0 overhang amplitude of the column), so it lies in
   [h - A - Y, h + A - Y] clamped; the final density is at most the terrain density, and at
   least ``min(terrain, lowest cave term)``, the lowest cave term being
   ``min((cheese_threshold - 1) * cheese_sharpness, -spaghetti_radius * spaghetti_sharpness)
   + max(Y - ceiling, 0) * fade``, and only at Y >= ``caves.min_y``.
3. A chunk all of whose lattice bounds are <= 0 has only air samples (each
   ``a + f * (b - a)`` step of two values <= 0 rounds to <= 0), so no triangle; one all of
   whose lower bounds are >= ``MARGIN`` has only solid samples. Every other chunk is listed.
4. Water: the sea's surface lies in the chunk holding level ``sea_level - 1``; it is listed
   when the terrain may be open there (its lower bound at the level above is <= 0).

The bounds use the column fields (``density.column_grid``) at the same world points as the
chunks, so they hold bit for bit. Cost: (N*s/step + 1)^2 column evaluations per chunk column
(at most 65^2 for N = 32), a few ms; :func:`column_index` takes them from the world's
column cache at levels >= 1 (``World.lod_column_fields``: the column's chunks then compute
none), :func:`column_region` answers ``REGION_COLUMNS`` x ``REGION_COLUMNS`` chunk columns
from one shared grid of its own.

Height tiles
------------
:func:`height_tile` gives, for the N x N columns x = ox + i*s, z = oz + j*s of a chunk column
([z][x]), the y of the top solid voxel, its material and the water depth above it, exactly as
the LOD-0 chunks have them (:func:`worldgen.terrain.topdown.top_surface`).
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import math
import os

import numpy as np
import numpy.typing as npt

from worldgen.errors import ChunkOutOfBounds, InvalidArgumentType, LevelOutOfRange
from worldgen.terrain import density as density_field
from worldgen.terrain.config import WORLD_XZ_LIMIT
from worldgen.terrain.lod import MAX_LOD
from worldgen.terrain.topdown import top_surface
from worldgen.terrain.world import World

REGION_COLUMNS = 16
"""Chunk columns per side of a region (:func:`column_region`): 256 columns in one answer."""
MARGIN = 1e-6
"""Blocks of density slack in every proof, against rounding at the bound itself (the lattice
density is computed in float64 from the same fields; its rounding error is ~1e-13 blocks)."""

BAND_ROWS = 128
"""Rows of column fields one thread computes at a time in a region (a chunk column's own
grid, at most 65 rows, takes one band: no thread is started for it)."""

Ints = npt.NDArray[np.int64]


@dataclasses.dataclass(frozen=True)
class ColumnIndex:
    """The conservative cy ranges of chunk column (lod, cx, cz); see the module docstring.

    surface : (cy_min, cy_max) inclusive: the chunks the top surface may pass through.
    any_surface : (cy_min, cy_max) inclusive: every chunk that may have triangles.
    """

    lod: int
    cx: int
    cz: int
    surface: tuple[int, int]
    any_surface: tuple[int, int]


@dataclasses.dataclass(frozen=True)
class ColumnRegion:
    """The index of ``REGION_COLUMNS`` x ``REGION_COLUMNS`` chunk columns at level ``lod``.

    Region (rx, rz) holds the chunk columns cx = rx * REGION_COLUMNS + i,
    cz = rz * REGION_COLUMNS + j. Each array is (REGION_COLUMNS, REGION_COLUMNS) int64,
    indexed [j, i] ([z][x]): entry [j, i] is :func:`column_index` of that column.
    """

    lod: int
    rx: int
    rz: int
    surface_min: Ints
    surface_max: Ints
    any_min: Ints
    any_max: Ints

    def column(self, i: int, j: int) -> ColumnIndex:
        """The index of the region's column (i, j) (x, z offsets in [0, REGION_COLUMNS))."""
        return ColumnIndex(
            lod=self.lod,
            cx=self.rx * REGION_COLUMNS + i,
            cz=self.rz * REGION_COLUMNS + j,
            surface=(int(self.surface_min[j, i]), int(self.surface_max[j, i])),
            any_surface=(int(self.any_min[j, i]), int(self.any_max[j, i])),
        )


@dataclasses.dataclass(frozen=True)
class HeightTile:
    """The top of the N x N columns of chunk column (lod, cx, cz), ``spacing`` blocks apart.

    Column [j, i] is block (origin[0] + i * spacing, origin[1] + j * spacing).

    height : (N, N) int32, [z][x], y of the top solid voxel (``min_y - 1`` if none).
    material : (N, N) uint8, its palette id (``worldgen.terrain.materials``; air if none).
    water_depth : (N, N) uint16, depth of the water surface above it: ``sea_level - 1 -
        height`` where the voxel just below sea level is water, else 0 (dry land, or a roof
        over the water). That counts the water voxels above the top, and also the rare pocket
        of dry cave air the caves leave right on a sea floor.
    """

    lod: int
    cx: int
    cz: int
    spacing: int
    origin: tuple[int, int]
    height: npt.NDArray[np.int32]
    material: npt.NDArray[np.uint8]
    water_depth: npt.NDArray[np.uint16]


def check_column(world: World, lod: object, cx: object, cz: object) -> tuple[int, int, int]:
    """Validate a chunk column; return (lod, cx, cz) as ints.

    The bounds are the chunks' (``World.check_chunk``): ``InvalidArgumentType`` for
    non-integers, ``LevelOutOfRange`` for lod outside [0, MAX_LOD], ``ChunkOutOfBounds``
    naming the bound of cx or cz at that level.
    """
    if isinstance(lod, bool | np.bool_) or not isinstance(lod, int | np.integer):
        raise InvalidArgumentType(
            f"level of detail lod must be an int in [0, {MAX_LOD}], got "
            f"{type(lod).__name__} {lod!r}",
            parameter="lod",
        )
    if not 0 <= lod <= MAX_LOD:
        raise LevelOutOfRange(
            f"level of detail lod={lod} is out of range: lod must be in [0, {MAX_LOD}]",
            parameter="lod",
        )
    level = int(lod)
    low_cy = world.config.min_y // (world.chunk_size << level)  # inside the world
    x, _, z = world.check_chunk(cx, low_cy, cz, level)
    return level, x, z


def check_region(world: World, lod: object, rx: object, rz: object) -> tuple[int, int, int]:
    """Validate region (rx, rz) at ``lod``; return (lod, rx, rz) as ints.

    Raises ``InvalidArgumentType`` for non-integers, ``LevelOutOfRange`` for a bad level and
    ``ChunkOutOfBounds`` naming the bound of rx or rz at that level.
    """
    level, _, _ = check_column(world, lod, 0, 0)
    values = []
    for name, value in (("rx", rx), ("rz", rz)):
        if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
            raise InvalidArgumentType(
                f"region coordinate {name} must be an int, got {type(value).__name__} {value!r}",
                parameter=name,
            )
        span = world.chunk_size << level
        limit = WORLD_XZ_LIMIT // span // REGION_COLUMNS
        if not -limit <= value < limit:
            raise ChunkOutOfBounds(
                f"region {name}={value} lies outside the world: a region is "
                f"{REGION_COLUMNS} x {REGION_COLUMNS} chunk columns of {span} blocks at lod "
                f"{level}, so {name} must be in [{-limit}, {limit - 1}]",
                parameter=name,
            )
        values.append(int(value))
    return level, values[0], values[1]


def column_index(world: World, lod: object, cx: object, cz: object) -> ColumnIndex:
    """The conservative cy ranges of chunk column (lod, cx, cz) (module docstring).

    Raises the errors of :func:`check_column`.
    """
    level, x, z = check_column(world, lod, cx, cz)
    ranges = _ranges(world, level, x, z, 1)
    return ColumnIndex(
        lod=level,
        cx=x,
        cz=z,
        surface=(int(ranges[0][0, 0]), int(ranges[1][0, 0])),
        any_surface=(int(ranges[2][0, 0]), int(ranges[3][0, 0])),
    )


def column_region(world: World, lod: object, rx: object, rz: object) -> ColumnRegion:
    """The index of the ``REGION_COLUMNS``^2 chunk columns of region (rx, rz) at ``lod``.

    Equal, column by column, to :func:`column_index`; one grid of column fields serves all.
    Raises the errors of :func:`check_region`.
    """
    level, x, z = check_region(world, lod, rx, rz)
    surface_min, surface_max, any_min, any_max = _ranges(
        world, level, x * REGION_COLUMNS, z * REGION_COLUMNS, REGION_COLUMNS
    )
    return ColumnRegion(level, x, z, surface_min, surface_max, any_min, any_max)


def _block_extremes(
    grid: npt.NDArray[np.float64], count: int, per: int, *, lowest: bool
) -> npt.NDArray[np.float64]:
    """(count, count) min or max of ``grid`` over each block of (per + 1)^2 points, blocks
    sharing their edge rows and columns ([z][x], block (j, i) = rows j*per .. j*per + per)."""
    reduce = np.minimum if lowest else np.maximum
    # Along x: each block's columns are i*per .. i*per + per inclusive.
    starts = np.arange(count) * per
    along_x = reduce.reduceat(grid, starts, axis=1)[:, :count]
    along_x = reduce(along_x, grid[:, starts + per])
    along_z = reduce.reduceat(along_x, starts, axis=0)[:count]
    out: npt.NDArray[np.float64] = reduce(along_z, along_x[starts + per])
    return out


def _column_fields(
    world: World, x0: int, z0: int, side: int, step: int
) -> tuple[npt.NDArray[np.float64], ...]:
    """Height, overhang amplitude and cave ceiling, each (side, side) float64 [z][x], of the
    columns x0 + i*step, z0 + j*step: ``density.column_grid`` in bands of ``BAND_ROWS`` rows
    on ``os.cpu_count()`` threads (the kernel releases the GIL; each column is computed on
    its own, so the bands change no bit)."""
    packed = world._packed

    def band(start: int) -> tuple[npt.NDArray[np.float64], ...]:
        rows = min(BAND_ROWS, side - start)
        return density_field.column_grid(
            packed.layers,
            packed.seeds,
            packed.tables,
            packed.splines,
            packed.spline_counts,
            packed.scalars,
            x0,
            z0 + start * step,
            side,
            rows,
            step,
        )

    starts = range(0, side, BAND_ROWS)
    if len(starts) == 1:
        return band(0)
    with concurrent.futures.ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        bands = list(pool.map(band, starts))
    return tuple(np.concatenate([part[field] for part in bands]) for field in range(3))


def _ranges(world: World, lod: int, cx0: int, cz0: int, count: int) -> tuple[Ints, ...]:
    """surface_min, surface_max, any_min, any_max: (count, count) int64 [z][x] of the chunk
    columns cx0 + i, cz0 + j at level ``lod`` (the proof of the module docstring)."""
    config = world.config
    span = world.chunk_size << lod
    step = max(config.cell_width, (1 << lod) // 2)
    per = span // step  # lattice columns per chunk column, minus one
    side = count * per + 1
    if count == 1 and lod >= 1:
        # One chunk column: its lattice columns are a subset of those its chunks sample, so
        # they come from (and stay in) the world's column cache, and the chunks a client
        # fetches next compute none of them (World.lod_column_fields).
        xs = cx0 * span + step * np.arange(side, dtype=np.int64)
        zs = cz0 * span + step * np.arange(side, dtype=np.int64)
        heights, amplitudes, ceilings = world.lod_column_fields(lod, cx0, cz0, xs, zs)
    else:
        heights, amplitudes, ceilings = _column_fields(world, cx0 * span, cz0 * span, side, step)
    amplitudes = np.maximum(amplitudes, 0.0)
    upper = _block_extremes(heights + amplitudes, count, per, lowest=False)
    lower = _block_extremes(heights - amplitudes, count, per, lowest=True)
    low_world = config.min_y // span
    high_world = -(-config.max_y // span) - 1

    # Not all air: the lowest level oy = cy * span lies below h + A somewhere.
    top = np.ceil((upper + MARGIN) / span).astype(np.int64) - 1
    # Not all solid: the highest level (cy + 1) * span reaches h - A somewhere.
    bottom = np.ceil((lower - MARGIN) / span).astype(np.int64) - 1
    # The sea's surface, in the chunk of level sea_level - 1, where the terrain may be open.
    sea_top = config.sea_level - 1
    water_chunk = sea_top // span
    wet = lower - MARGIN <= sea_top + config.cell_height
    top = np.where(wet, np.maximum(top, water_chunk), top)
    surface_min = np.clip(bottom, low_world, high_world)
    surface_max = np.clip(top, low_world, high_world)

    any_min = surface_min
    caves = config.caves
    lowest = min(
        (caves.cheese_threshold - 1.0) * caves.cheese_sharpness,
        -caves.spaghetti_radius * caves.spaghetti_sharpness,
    )
    if caves.enabled and lowest < MARGIN:
        # Caves may carve at levels Y in [min_y, ceiling + (MARGIN - lowest) / fade] (one
        # block more against rounding of the lift), and only below the terrain's top: the
        # chunks above surface_max are air whatever the caves do (final <= terrain).
        ceiling = _block_extremes(ceilings, count, per, lowest=False)
        reach = ceiling + (MARGIN - lowest) / caves.fade + 1.0
        carved = reach >= caves.min_y
        cave_low = max(math.ceil(caves.min_y / span) - 1, low_world)
        any_min = np.where(carved, np.minimum(any_min, cave_low), any_min)
    return surface_min, surface_max, any_min, surface_max


def height_tile(world: World, lod: object, cx: object, cz: object) -> HeightTile:
    """The top of the N x N columns of chunk column (lod, cx, cz) (see :class:`HeightTile`).

    Exactly what the LOD-0 chunks hold at those columns. Raises the errors of
    :func:`check_column`.
    """
    level, x, z = check_column(world, lod, cx, cz)
    n = world.chunk_size
    spacing = 1 << level
    origin = (x * n * spacing, z * n * spacing)
    steps = np.arange(n, dtype=np.int64) * spacing
    surface = top_surface(world, origin[0] + steps, origin[1] + steps, threads=1)
    return HeightTile(
        lod=level,
        cx=x,
        cz=z,
        spacing=spacing,
        origin=origin,
        height=surface.height.astype(np.int32),
        material=surface.material,
        water_depth=surface.water_depth.astype(np.uint16),
    )
