"""Top-down maps: the surface of a world seen from above, as a PNG, without generating chunks.

Per pixel column the kernel finds the top solid voxel exactly as the chunks have it: it
evaluates the same coarse lattice (``column_fields`` and ``lattice_density`` of
:mod:`worldgen.terrain.density`) at the same world points and interpolates it with the same
operations in the same order, so a voxel is solid on the map exactly where it is solid in
the chunk. Only the lattice points a scan touches are evaluated, each once per tile: the scan
starts at the highest lattice level whose terrain can be positive (``height + amplitude``,
since the overhang noise is in [-1, 1]) and walks down to the first solid voxel, a lattice
cell at a time: a cell whose eight final corners are all <= 0 has no solid voxel, so its
voxels are not interpolated one by one.

The top voxel's material is the chunk's: the surface rules of
:mod:`worldgen.terrain.surface` applied to that voxel (its depth below open air is 0, or it is
stone under cave air; its steepness comes from the same six neighbouring densities). Water
is drawn where the voxel just below sea level is open air above the floor, tinted by depth.

Orientation: x grows to the right (east), z grows downwards (south); pixel (row, col)
samples the column at its centre, block (x0 + col * scale + scale // 2, z0 + row * scale +
scale // 2) with ``x0 = x - size * scale // 2`` (likewise z0), so the map is centred on
(x, z); see :func:`sample_blocks` for the snap to lattice cells at coarse scales.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import functools
import io
import math
import os
from collections.abc import Callable
from typing import Any, cast

import numba
import numpy as np
import numpy.typing as npt
from numba.extending import intrinsic

from worldgen import _warmup
from worldgen.errors import InvalidArgumentType, InvalidArgumentValue
from worldgen.terrain import World, biomes, materials, params
from worldgen.terrain.config import WORLD_XZ_LIMIT
from worldgen.terrain.density import column_fields, lattice_density
from worldgen.terrain.surface import surface_material

MAX_SIZE = 1024
"""Largest map side in pixels: 1 Mpx, about 6 s of work on 2 cores at scale 1."""
MAX_SCALE = 64
"""Most blocks per pixel: beyond that a pixel skips whole hills and the picture is noise."""
MAX_EXTENT = 16384
"""Most blocks a map may span (size * scale): bounds the work of one request (coarse scales
cost a noise evaluation per pixel, ~17 us: 1024 px at scale 16 is ~10 s on 2 cores)."""

TILE = 128
"""Pixels per side of a tile: one thread's unit of work, with its own lattice cache."""
_RING = 4
"""Lattice z rows a tile keeps: a pixel row needs at most 3 consecutive ones (z - 1 .. z + 1)."""
_TERRAIN, _FINAL = 0, 1
"""Slots of the two densities (terrain, final) in the lattice cache."""
_LEVEL_MARGIN = 1
"""Extra lattice levels scanned above the bound, against rounding at the bound itself."""
_DENSE_AXIS = 64
"""Lattice spans (in lattice columns) below which an axis holds every index in its range:
cheaper than sorting out the ones used (scattered points of a chunk's surroundings span ~12)."""
_SKIP_MARGIN = 1e-6
"""Blocks of slack in the per-corner bound of a cell's scan, against rounding at the bound."""

LIGHT_AZIMUTH_DEGREES = 315.0
"""Hillshade light from the north-west (upper left), the cartographic convention."""
LIGHT_ALTITUDE_DEGREES = 45.0
"""Hillshade light elevation: relief reads well without black shadows."""
AMBIENT = 0.35
"""Least brightness of a face turned away from the light, so colours stay readable."""
WATER_CLARITY_BLOCKS = 12.0
"""Depth at which water hides ~63 % of the floor (exp(-1)), so shallows show the sea floor."""
WATER_MIN_OPACITY = 0.45
"""Even the shallowest water is clearly water."""


@dataclasses.dataclass(frozen=True)
class Surface:
    """The top of a grid of columns.

    height : (nz, nx) int64, y of the top solid voxel (``min_y - 1`` if the column has none).
    material : (nz, nx) uint8, its material id (air where there is none).
    water_depth : (nz, nx) int64, water voxels between it and sea level (0: dry).
    """

    height: npt.NDArray[np.int64]
    material: npt.NDArray[np.uint8]
    water_depth: npt.NDArray[np.int64]


def _check_int(name: str, value: object, low: int, high: int) -> int:
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise InvalidArgumentType(
            f"{name} must be an int, got {type(value).__name__} {value!r}", parameter=name
        )
    if not low <= int(value) <= high:
        raise InvalidArgumentValue(f"{name}={value} must be in [{low}, {high}]", parameter=name)
    return int(value)


def check_map_args(
    x: object, z: object, size: object, scale: object = 1
) -> tuple[int, int, int, int]:
    """Validate a map request; return (x, z, size, scale) as ints.

    Raises ``InvalidArgumentType`` for non-integers and ``InvalidArgumentValue`` naming the
    bound: size in [1, MAX_SIZE], scale in [1, MAX_SCALE], size * scale <= MAX_EXTENT, and
    every sampled block inside the world (|x|, |z| < 2^25).
    """
    size = _check_int("size", size, 1, MAX_SIZE)
    scale = _check_int("scale", scale, 1, MAX_SCALE)
    if size * scale > MAX_EXTENT:
        raise InvalidArgumentValue(
            f"size * scale = {size * scale} blocks exceeds {MAX_EXTENT}: lower the size or the "
            "scale",
            parameter="scale",
        )
    half = size * scale // 2
    # The kernel also reads one block beyond each sampled one (the steepness of the top).
    bound = WORLD_XZ_LIMIT - size * scale - 2
    x = _check_int("x", x, -bound + half, bound - half)
    z = _check_int("z", z, -bound + half, bound - half)
    return x, z, size, scale


def sample_blocks(center: int, size: int, scale: int, cell: int) -> npt.NDArray[np.int64]:
    """(size,) int64 world coordinates the pixels of one axis sample (see the module doc).

    The centre of pixel p, ``center - size * scale // 2 + p * scale + scale // 2``; when a
    pixel spans at least one lattice cell (``scale >= cell``) it snaps to the middle of its
    cell (less than half a pixel away), where the column and its neighbours x +- 1, z +- 1
    share one cell and so need the fewest lattice points.
    """
    start = center - size * scale // 2
    blocks = start + np.arange(size, dtype=np.int64) * scale + scale // 2
    if scale >= cell:
        blocks = (blocks // cell) * cell + cell // 2
    return blocks


# --- the kernel ---------------------------------------------------------------------------

Floats = npt.NDArray[np.float64]
Ints = npt.NDArray[np.int64]
Packed = tuple[Floats, Ints, Floats, Ints, Floats, Ints]
"""A world's packed parameters: layers, seeds, splines, spline counts, scalars, permutation
tables (``params``)."""
Cache = tuple[Floats, Ints, Floats, Ints, Ints]
"""columns, column_tags, values, value_tags (see :func:`_column`), starts: (RING, mx, 2) int64,
per lattice cell column the top voxel of its first cell that can be solid and the z slot it
was found for (see :func:`_top_of_column`)."""
Geometry = tuple[int, int, int]
"""cell (blocks between lattice columns), cell_y (between lattice levels), level0 (the
lowest lattice level held)."""


@numba.njit(cache=True, nogil=True, inline="always")
def _column(
    packed: Packed, lat_x: Ints, lat_z: Ints, xs: int, zs: int, cell: int, cache: Cache
) -> int:
    """Ring row of lattice column slots (xs, zs), its fields (height, amplitude, ceiling) cached.

    ``cache`` is (columns, column_tags, values, value_tags): columns (RING, mx, 3) float64,
    values (levels, RING, mx, 2) float64 (level-major, so the columns of one pixel row
    at one level lie side by side); a tag holds the z slot its entry was computed for.
    """
    columns, column_tags = cache[0], cache[1]
    ring = zs % _RING
    if column_tags[ring, xs] != zs:
        layers, seeds, splines, counts, scalars, tables = packed
        x = float(lat_x[xs] * cell)
        z = float(lat_z[zs] * cell)
        h, a, c = column_fields(layers, seeds, tables, splines, counts, scalars, x, z)
        columns[ring, xs, 0] = h
        columns[ring, xs, 1] = a
        columns[ring, xs, 2] = c
        column_tags[ring, xs] = zs
    return ring


@numba.njit(cache=True, nogil=True, inline="always")
def _fill_lattice(
    packed: Packed,
    lat_x: Ints,
    lat_z: Ints,
    xs: int,
    zs: int,
    level: int,
    geometry: Geometry,
    cache: Cache,
) -> None:
    """Evaluate lattice point (xs, zs, level) into the cache (the slow path of ``_lattice``)."""
    cell, cell_y, level0 = geometry
    columns, values, value_tags = cache[0], cache[2], cache[3]
    ring = _column(packed, lat_x, lat_z, xs, zs, cell, cache)
    t, d = lattice_density(
        packed[0],
        packed[1],
        packed[5],
        packed[4],
        float(lat_x[xs] * cell),
        float((level + level0) * cell_y),
        float(lat_z[zs] * cell),
        columns[ring, xs, 0],
        columns[ring, xs, 1],
        columns[ring, xs, 2],
    )
    values[level, ring, xs, _TERRAIN] = t
    values[level, ring, xs, _FINAL] = d
    value_tags[level, ring, xs] = zs


@numba.njit(cache=True, nogil=True, inline="always")
def _lerp(a: float, b: float, f: float) -> float:
    """``a + f * (b - a)``: the one interpolation step of ``density.interpolate``."""
    return a + f * (b - a)


@numba.njit(cache=True, nogil=True, inline="always")
def _trilinear(
    values: Floats,
    r0: int,
    r1: int,
    xs: int,
    j: int,
    which: int,
    fx: float,
    fz: float,
    fy: float,
) -> float:
    """Density ``which`` of lattice cell (xs, rings r0/r1, level j) at fractions (fx, fz, fy).

    Along x, then z, then y, as ``density.interpolate`` does it.
    """
    low = _lerp(
        _lerp(values[j, r0, xs, which], values[j, r0, xs + 1, which], fx),
        _lerp(values[j, r1, xs, which], values[j, r1, xs + 1, which], fx),
        fz,
    )
    high = _lerp(
        _lerp(values[j + 1, r0, xs, which], values[j + 1, r0, xs + 1, which], fx),
        _lerp(values[j + 1, r1, xs, which], values[j + 1, r1, xs + 1, which], fx),
        fz,
    )
    return _lerp(low, high, fy)


@numba.njit(cache=True, nogil=True, inline="always")
def _point(
    packed: Packed,
    lat_x: Ints,
    lat_z: Ints,
    xs: int,
    fx: float,
    zs: int,
    fz: float,
    y: int,
    geometry: Geometry,
    cache: Cache,
    with_terrain: bool,
) -> tuple[np.float32, np.float32]:
    """float32 (final, terrain) density at integer height y of a column, as a chunk has it
    (terrain 0 unless ``with_terrain``: most reads need only the final density).

    The column lies in lattice cell (xs, zs) (slots) at fractions (fx, fz). The eight corners
    are evaluated into the cache first (the arrays are touched directly here: passing them
    through a helper per corner costs more in reference counting than the lookup itself).
    """
    values, value_tags = cache[2], cache[3]
    cell_y, level0 = geometry[1], geometry[2]
    cy = y // cell_y
    fy = (y - cy * cell_y) / cell_y
    j = cy - level0
    for dk in range(2):
        ring = (zs + dk) % _RING
        for dj in range(2):
            for di in range(2):
                if value_tags[j + dj, ring, xs + di] != zs + dk:
                    _fill_lattice(packed, lat_x, lat_z, xs + di, zs + dk, j + dj, geometry, cache)
    r0 = zs % _RING
    r1 = (zs + 1) % _RING
    final = _trilinear(values, r0, r1, xs, j, _FINAL, fx, fz, fy)
    if not with_terrain:
        return np.float32(final), np.float32(0.0)
    terrain = _trilinear(values, r0, r1, xs, j, _TERRAIN, fx, fz, fy)
    return np.float32(final), np.float32(terrain)


@numba.njit(cache=True, nogil=True, inline="always")
def _cell_can_be_solid(
    packed: Packed,
    lat_x: Ints,
    lat_z: Ints,
    xs: int,
    zs: int,
    j: int,
    geometry: Geometry,
    cache: Cache,
) -> bool:
    """Whether a voxel of lattice cell (xs, zs, level slot j) can be solid: a final corner > 0.

    The corners that can be positive are evaluated into the cache, stopping at the first
    positive one (a corner whose column bound ``height + amplitude`` is below its level cannot
    be; the cell's voxels evaluate the rest if needed). Where all are <= 0 every voxel of the
    cell is too: each ``a + f * (b - a)`` step with a, b <= 0 and f in [0, 1] rounds to at
    most 0 (rounding is monotonic and ``b - a <= -a``), and so does its float32.
    """
    columns, values, value_tags = cache[0], cache[2], cache[3]
    cell_y, level0 = geometry[1], geometry[2]
    for dk in range(2):
        ring = (zs + dk) % _RING
        for dj in range(2):
            y = float((j + dj + level0) * cell_y)
            for di in range(2):
                if value_tags[j + dj, ring, xs + di] != zs + dk:
                    # Unevaluated: skipped where its terrain <= height - y + amplitude <= 0
                    # (the overhang noise is in [-1, 1]; final <= terrain).
                    height = columns[ring, xs + di, 0]
                    amplitude = max(columns[ring, xs + di, 1], 0.0)
                    if height - y + amplitude + _SKIP_MARGIN <= 0.0:
                        continue
                    _fill_lattice(packed, lat_x, lat_z, xs + di, zs + dk, j + dj, geometry, cache)
                if values[j + dj, ring, xs + di, _FINAL] > 0.0:
                    return True
    return False


@numba.njit(cache=True, nogil=True)
def _top_height(
    packed: Packed,
    lat_x: Ints,
    lat_z: Ints,
    xs: int,
    fx: float,
    zs: int,
    fz: float,
    world_y: tuple[int, int],
    geometry: Geometry,
    cache: Cache,
) -> int:
    """y of the top solid voxel of the column in lattice cell (xs, zs) at fractions (fx, fz),
    or ``min_y - 1`` if it has none."""
    min_y, max_y = world_y
    columns, starts = cache[0], cache[4]
    cell_y, level0 = geometry[1], geometry[2]
    here = zs % _RING
    if starts[here, xs, 1] == zs:
        y = int(starts[here, xs, 0])  # another column of this lattice cell found it
    else:
        # Highest lattice level whose terrain can be positive: y < height + amplitude.
        reach = -np.inf
        for dk in range(2):
            for di in range(2):
                ring = _column(packed, lat_x, lat_z, xs + di, zs + dk, geometry[0], cache)
                amplitude = max(columns[ring, xs + di, 1], 0.0)
                reach = max(reach, columns[ring, xs + di, 0] + amplitude)
        top_level = math.floor(reach / cell_y) + _LEVEL_MARGIN
        y = min((top_level + 1) * cell_y - 1, max_y - 1)
        # Down to the first lattice cell with a voxel that can be solid: the same for every
        # column of the cell (whether a cell can be solid depends on its corners only).
        while y >= min_y:
            if _cell_can_be_solid(
                packed, lat_x, lat_z, xs, zs, y // cell_y - level0, geometry, cache
            ):
                break
            y = max((y // cell_y) * cell_y, min_y) - 1
        starts[here, xs, 0] = y
        starts[here, xs, 1] = zs
    while y >= min_y:
        # The voxels from y down to the bottom of its lattice cell, unless none can be solid.
        cell_bottom = max((y // cell_y) * cell_y, min_y)
        if _cell_can_be_solid(packed, lat_x, lat_z, xs, zs, y // cell_y - level0, geometry, cache):
            while y >= cell_bottom:
                density, _ = _point(packed, lat_x, lat_z, xs, fx, zs, fz, y, geometry, cache, False)
                if density > 0.0:
                    return y
                y -= 1
        y = cell_bottom - 1
    return min_y - 1


@numba.njit(cache=True, nogil=True)
def _top_of_column(
    packed: Packed,
    lat_x: Ints,
    lat_z: Ints,
    x_slots: Ints,
    x_fracs: Floats,
    z_slots: Ints,
    z_fracs: Floats,
    world_y: tuple[int, int],
    geometry: Geometry,
    cache: Cache,
) -> tuple[int, int, int]:
    """(height, material, water depth) of one column.

    x_slots, x_fracs, z_slots, z_fracs : (3,) lattice slots and fractions of the column's
    offsets -1, 0, +1 along each axis. world_y : (min_y, max_y).
    """
    min_y = world_y[0]
    scalars = packed[4]
    xs, fx, zs, fz = x_slots[1], x_fracs[1], z_slots[1], z_fracs[1]
    y = _top_height(packed, lat_x, lat_z, xs, fx, zs, fz, world_y, geometry, cache)
    if y < min_y:
        return min_y - 1, materials.AIR, 0
    sea_level = int(scalars[params.SEA_LEVEL])
    water = 0
    if y < sea_level - 1:
        _, terrain = _point(
            packed, lat_x, lat_z, xs, fx, zs, fz, sea_level - 1, geometry, cache, True
        )
        if terrain <= 0.0:
            water = sea_level - 1 - y
    # The surface rules of a voxel whose upper neighbour is not solid (assign_materials).
    if y < scalars[params.MIN_Y] + scalars[params.BEDROCK_LAYERS]:
        return y, materials.BEDROCK, water
    above, terrain_above = _point(
        packed, lat_x, lat_z, xs, fx, zs, fz, y + 1, geometry, cache, True
    )
    if terrain_above > 0.0:
        return y, materials.STONE, water  # under cave air: not open to the sky
    below, _ = _point(packed, lat_x, lat_z, xs, fx, zs, fz, y - 1, geometry, cache, False)
    west, _ = _point(
        packed, lat_x, lat_z, x_slots[0], x_fracs[0], zs, fz, y, geometry, cache, False
    )
    east, _ = _point(
        packed, lat_x, lat_z, x_slots[2], x_fracs[2], zs, fz, y, geometry, cache, False
    )
    north, _ = _point(
        packed, lat_x, lat_z, xs, fx, z_slots[0], z_fracs[0], y, geometry, cache, False
    )
    south, _ = _point(
        packed, lat_x, lat_z, xs, fx, z_slots[2], z_fracs[2], y, geometry, cache, False
    )
    # The outward normal's y as surface._normal_y computes it.
    gx = float(east) - float(west)
    gy = float(above) - float(below)
    gz = float(south) - float(north)
    norm = math.sqrt(gx * gx + gy * gy + gz * gz)
    normal_y = -gy / norm if norm > 0.0 else 1.0
    return y, surface_material(0, float(y), normal_y, scalars), water


def _borrow(typingctx: Any, array: Any) -> tuple[Any, Callable[..., Any]]:
    """``array`` with a null meminfo: a reference to its memory that is not counted.

    numba counts every array reference a kernel binds or passes with an atomic increment and
    decrement (for a null meminfo these are skipped); in the surface kernel those atomics
    cost more than the interpolation itself. Only for arrays the caller keeps alive for the
    whole call (the kernel's arguments).
    """

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        source = context.make_array(signature.args[0])(context, builder, args[0])
        view = context.make_array(signature.return_type)(context, builder)
        for field in ("parent", "nitems", "itemsize", "data", "shape", "strides"):
            setattr(view, field, getattr(source, field))
        view.meminfo = source.meminfo.type(None)  # the null constant of its pointer type
        return view._getvalue()

    return array(array), codegen


_borrowed = cast(Callable[[Any], Any], intrinsic(_borrow))
"""The numba intrinsic of :func:`_borrow`: ``_borrowed(array)`` in a kernel."""


@numba.njit(cache=True, nogil=True)
def _surface_kernel(
    packed: Packed,
    lat_x: Ints,
    lat_z: Ints,
    x_slots: Ints,
    x_fracs: Floats,
    z_slots: Ints,
    z_fracs: Floats,
    world_y: tuple[int, int],
    geometry: Geometry,
    cache: Cache,
) -> tuple[Ints, npt.NDArray[np.uint8], Ints]:
    """Top of every column of a tile; slots and fractions are (3, n) for offsets -1, 0, +1.

    Returns height (nz, nx) int64, material (nz, nx) uint8, water depth (nz, nx) int64.
    """
    # Uncounted views of the arguments, which the caller holds for the whole call.
    packed = (
        _borrowed(packed[0]), _borrowed(packed[1]), _borrowed(packed[2]),
        _borrowed(packed[3]), _borrowed(packed[4]), _borrowed(packed[5]),
    )  # fmt: skip
    cache = (
        _borrowed(cache[0]), _borrowed(cache[1]), _borrowed(cache[2]), _borrowed(cache[3]),
        _borrowed(cache[4]),
    )  # fmt: skip
    lat_x, lat_z = _borrowed(lat_x), _borrowed(lat_z)
    x_slots, x_fracs = _borrowed(x_slots), _borrowed(x_fracs)
    z_slots, z_fracs = _borrowed(z_slots), _borrowed(z_fracs)
    nz = z_slots.shape[1]
    nx = x_slots.shape[1]
    height = np.zeros((nz, nx), dtype=np.int64)
    material = np.zeros((nz, nx), dtype=np.uint8)
    water = np.zeros((nz, nx), dtype=np.int64)
    for k in range(nz):
        for i in range(nx):
            h, m, w = _top_of_column(
                packed, lat_x, lat_z, x_slots[:, i], x_fracs[:, i], z_slots[:, k],
                z_fracs[:, k], world_y, geometry, cache,
            )  # fmt: skip
            height[k, i] = h
            material[k, i] = m
            water[k, i] = w
    return height, material, water


# --- tiles --------------------------------------------------------------------------------


def _axis(
    blocks: npt.NDArray[np.int64], cell: int
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """Lattice indices an axis needs, and per block offset (-1, 0, +1) its slot and fraction.

    Returns lattice (m,) int64 sorted indices; slots (3, n) int64 into it; fractions (3, n)
    float64, computed as ``density._axis_cells`` does: ``(p - c * cell) / cell``.
    """
    points = blocks[None, :] + np.arange(-1, 2, dtype=np.int64)[:, None]
    cells = points // cell
    low, high = (int(cells.min()), int(cells.max())) if cells.size else (0, -1)
    if high - low < _DENSE_AXIS:
        # Every index from the lowest to the highest (+ 1): no sort, slots by subtraction;
        # unused slots cost nothing (the cache fills on demand).
        lattice = np.arange(low, high + 2, dtype=np.int64)
        slots = cells - low
    else:
        lattice = np.unique(np.concatenate([cells.ravel(), cells.ravel() + 1]))
        slots = np.searchsorted(lattice, cells).astype(np.int64)
    fractions = (points - cells * cell) / cell
    return lattice, slots, fractions


KernelInputs = tuple[
    Packed, Ints, Ints, Ints, Floats, Ints, Floats, tuple[int, int], Geometry, Cache
]
"""The surface kernels' leading arguments, in order."""


def _kernel_inputs(
    world: World, xs: npt.NDArray[np.int64], zs: npt.NDArray[np.int64]
) -> KernelInputs:
    """The surface kernels' arguments for columns at blocks ``xs`` and ``zs`` (1D int64)."""
    config = world.config
    packed = world._packed
    cell, cell_y = config.cell_width, config.cell_height
    lat_x, x_slots, x_fracs = _axis(xs, cell)
    lat_z, z_slots, z_fracs = _axis(zs, cell)
    # Lattice levels from below min_y - 1 (the lowest point read) to above max_y + 1.
    level0 = (config.min_y - 1) // cell_y - 1
    levels = (config.max_y + 1) // cell_y + _LEVEL_MARGIN + 3 - level0
    mx = lat_x.size
    # An entry is read only once its tag says it holds the slot asked for, which is after
    # the kernel wrote it: the value arrays need no zeros (they cost more than the tags).
    cache = (
        np.empty((_RING, mx, 3), dtype=np.float64),
        np.full((_RING, mx), -1, dtype=np.int64),
        np.empty((levels, _RING, mx, 2), dtype=np.float64),
        np.full((levels, _RING, mx), -1, dtype=np.int64),
        np.full((_RING, mx, 2), -1, dtype=np.int64),
    )
    arrays = (
        packed.layers,
        packed.seeds,
        packed.splines,
        packed.spline_counts,
        packed.scalars,
        packed.tables,
    )
    return (
        arrays,
        lat_x,
        lat_z,
        x_slots,
        x_fracs,
        z_slots,
        z_fracs,
        (config.min_y, config.max_y),
        (cell, cell_y, level0),
        cache,
    )


def _tile_surface(world: World, xs: npt.NDArray[np.int64], zs: npt.NDArray[np.int64]) -> Surface:
    height, material, water = _surface_kernel(*_kernel_inputs(world, xs, zs))
    return Surface(height=height, material=material, water_depth=water)


@numba.njit(cache=True, nogil=True)
def _points_kernel(
    packed: Packed,
    lat_x: Ints,
    lat_z: Ints,
    x_slots: Ints,
    x_fracs: Floats,
    z_slots: Ints,
    z_fracs: Floats,
    world_y: tuple[int, int],
    geometry: Geometry,
    cache: Cache,
    full: npt.NDArray[np.bool_],
) -> tuple[Ints, npt.NDArray[np.uint8], Ints]:
    """Top of the columns (x_p, z_p); slots and fractions are (3, n) for offsets -1, 0, +1.

    Returns height, material, water depth, each (n,); only the height where ``full[p]`` is
    False (material air, water 0). The cache is shared (its tags make any order correct;
    points sorted by z reuse the most).
    """
    packed = (
        _borrowed(packed[0]), _borrowed(packed[1]), _borrowed(packed[2]),
        _borrowed(packed[3]), _borrowed(packed[4]), _borrowed(packed[5]),
    )  # fmt: skip
    cache = (
        _borrowed(cache[0]), _borrowed(cache[1]), _borrowed(cache[2]),
        _borrowed(cache[3]), _borrowed(cache[4]),
    )  # fmt: skip
    n = x_slots.shape[1]
    height = np.zeros(n, dtype=np.int64)
    material = np.zeros(n, dtype=np.uint8)
    water = np.zeros(n, dtype=np.int64)
    for p in range(n):
        if not full[p]:
            height[p] = _top_height(
                packed, lat_x, lat_z, x_slots[1, p], x_fracs[1, p], z_slots[1, p],
                z_fracs[1, p], world_y, geometry, cache,
            )  # fmt: skip
            continue
        h, m, w = _top_of_column(
            packed, lat_x, lat_z, x_slots[:, p], x_fracs[:, p], z_slots[:, p],
            z_fracs[:, p], world_y, geometry, cache,
        )  # fmt: skip
        height[p] = h
        material[p] = m
        water[p] = w
    return height, material, water


def top_surface_at(
    world: World,
    xs: npt.ArrayLike,
    zs: npt.ArrayLike,
    *,
    decorated: bool = True,
    heights_from: int | None = None,
) -> Surface:
    """The top of the columns (xs[p], zs[p]): scattered points rather than a grid.

    xs, zs : (n,) int arrays of blocks. Returns a :class:`Surface` whose arrays are (n,),
    each entry exactly :func:`top_surface`'s for that column. One thread.
    ``decorated=False`` leaves the materials as the surface rules give them, before biome
    surfaces and ores (``biomes.decorate_points``): for callers that decorate the few
    columns whose material they need. ``heights_from=m``: the points from index m on get
    only their height (material air, water depth 0), sharing the lattice the first m
    evaluate (a slope's neighbours).
    """
    x_blocks = np.asarray(xs, dtype=np.int64).ravel()
    z_blocks = np.asarray(zs, dtype=np.int64).ravel()
    if x_blocks.shape != z_blocks.shape:
        raise InvalidArgumentValue("xs and zs must have the same length", parameter="zs")
    if not x_blocks.size:
        empty = np.zeros(0, dtype=np.int64)
        return Surface(height=empty, material=np.zeros(0, dtype=np.uint8), water_depth=empty)
    order = np.argsort(z_blocks, kind="stable")  # z-sorted points share the lattice ring most
    full = order < (x_blocks.size if heights_from is None else heights_from)
    height, material, water = _points_kernel(
        *_kernel_inputs(world, x_blocks[order], z_blocks[order]), full
    )
    unsorted = np.empty_like(order)  # every entry written: order is a permutation
    unsorted[order] = np.arange(order.size)
    height, material, water = height[unsorted], material[unsorted], water[unsorted]
    if decorated:
        material = biomes.decorate_points(world, x_blocks, z_blocks, height, material)
        if heights_from is not None:
            material[heights_from:] = materials.AIR
    return Surface(height=height, material=material, water_depth=water)


def top_surface(
    world: World, xs: npt.ArrayLike, zs: npt.ArrayLike, *, threads: int | None = None
) -> Surface:
    """The top of the columns (x, z) for x in ``xs``, z in ``zs`` (1D int arrays, z ascending).

    Tiles of ``TILE`` x ``TILE`` columns run in ``threads`` threads (default: one per core);
    the kernel releases the GIL. On one thread the whole grid is one tile (no lattice column
    is evaluated twice at tile edges: ~5 % of a map tile). The result does not depend on the
    tiling.
    """
    x_blocks = np.asarray(xs, dtype=np.int64)
    z_blocks = np.asarray(zs, dtype=np.int64)
    if np.any(np.diff(z_blocks) < 0):
        raise InvalidArgumentValue("zs must be ascending", parameter="zs")
    nz, nx = z_blocks.size, x_blocks.size
    workers = threads or os.cpu_count() or 1
    if workers == 1:
        whole = _tile_surface(world, x_blocks, z_blocks)
        height, material, water = whole.height, whole.material, whole.water_depth
    else:
        height = np.zeros((nz, nx), dtype=np.int64)
        material = np.zeros((nz, nx), dtype=np.uint8)
        water = np.zeros((nz, nx), dtype=np.int64)

        def run(tile: tuple[int, int]) -> None:
            k, i = tile
            part = _tile_surface(world, x_blocks[i : i + TILE], z_blocks[k : k + TILE])
            height[k : k + TILE, i : i + TILE] = part.height
            material[k : k + TILE, i : i + TILE] = part.material
            water[k : k + TILE, i : i + TILE] = part.water_depth

        tiles = [(k, i) for k in range(0, nz, TILE) for i in range(0, nx, TILE)]
        with concurrent.futures.ThreadPoolExecutor(max_workers=workers) as pool:
            list(pool.map(run, tiles))
    # Issue 13 (F): the top voxel's biome surface and ore, as the chunks apply them.
    material = biomes.decorate_top(world, x_blocks, z_blocks, height, material)
    return Surface(height=height, material=material, water_depth=water)


# --- pictures -----------------------------------------------------------------------------


def _hillshade(height: npt.NDArray[np.int64], scale: int) -> npt.NDArray[np.float64]:
    """(nz, nx) brightness in [AMBIENT, 1] of the height field, pixels ``scale`` blocks apart."""
    surface = height.astype(np.float64)
    dz, dx = np.gradient(surface, float(scale)) if min(surface.shape) > 1 else (0.0, 0.0)
    azimuth = math.radians(LIGHT_AZIMUTH_DEGREES)
    altitude = math.radians(LIGHT_ALTITUDE_DEGREES)
    # Unit light vector (x east, z south, y up) and the surface normal (-dx, 1, -dz).
    light = (
        math.sin(azimuth) * math.cos(altitude),
        math.sin(altitude),
        -math.cos(azimuth) * math.cos(altitude),
    )
    normal_len = np.sqrt(dx * dx + dz * dz + 1.0)
    lit = (-dx * light[0] + light[1] - dz * light[2]) / normal_len
    return np.asarray(AMBIENT + (1.0 - AMBIENT) * np.clip(lit, 0.0, 1.0), dtype=np.float64)


def colorize(surface: Surface, scale: int) -> npt.NDArray[np.uint8]:
    """(nz, nx, 3) uint8 RGB picture of ``surface``: shaded materials under tinted water."""
    shade = _hillshade(surface.height, scale)
    ground = materials.COLOR_TABLE[surface.material].astype(np.float64) * shade[..., None]
    depth = surface.water_depth.astype(np.float64)
    opacity = np.where(
        depth > 0,
        np.maximum(WATER_MIN_OPACITY, 1.0 - np.exp(-depth / WATER_CLARITY_BLOCKS)),
        0.0,
    )[..., None]
    water = materials.COLOR_TABLE[materials.WATER].astype(np.float64)
    pixels: npt.NDArray[np.float64] = ground * (1.0 - opacity) + water * opacity
    return np.clip(np.rint(pixels), 0, 255).astype(np.uint8)


def render_map(world: World, x: int, z: int, size: int, scale: int = 1) -> bytes:
    """A ``size`` x ``size`` PNG of ``world`` seen from above, centred on block (x, z).

    Each pixel is ``scale`` blocks; see the module docstring for orientation and sampling.
    The bytes are deterministic. Raises the errors of :func:`check_map_args`.
    """
    from PIL import Image  # Pillow is only needed for pictures

    x, z, size, scale = check_map_args(x, z, size, scale)
    cell = world.config.cell_width
    surface = top_surface(
        world, sample_blocks(x, size, scale, cell), sample_blocks(z, size, scale, cell)
    )
    buffer = io.BytesIO()
    Image.fromarray(colorize(surface, scale), mode="RGB").save(buffer, format="PNG")
    return buffer.getvalue()


@functools.cache
def _warm_map() -> None:
    top_surface(World(0, "default"), np.arange(2, dtype=np.int64), np.arange(2, dtype=np.int64))


_warmup.register(_warm_map)
